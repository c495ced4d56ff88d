"""Writes crates/manylights/data/hosek_wilkie_rgb.bin, the Hošek–Wilkie sky and sun tables the
`sunsky` emitter evaluates, from the copy of the model's datasets that Mitsuba 3 ships (pip
`mitsuba==3.9.1`, mitsuba/data/sunsky/: Hošek & Wilkie's 2012 sky fit in RGB and their 2013
solar radiance, 3-clause BSD, see crates/manylights/data/HOSEK_WILKIE_LICENSE).

    python tools/sunsky/make_dataset.py [PATH/TO/mitsuba/data/sunsky]

Layout (little-endian f32, row-major, no header; sizes are checked when the crate builds):
  sky_params  [turbidity 10][albedo 2][control point 6][channel 3][parameter 9]   (A..I of the model)
  sky_radiance[turbidity 10][albedo 2][control point 6][channel 3]
  sun_irradiance_rgb [turbidity 10][elevation 30: 2°, 5°, …, 89°][channel 3]
The sun table is the spectral solar irradiance at 11 wavelengths (320–720 nm) reduced to linear
sRGB with the CIE 1931 2° matching functions at those wavelengths (their mean, then the
XYZ→Rec.709 matrix) and Mitsuba's scale to its RGB units (467.069280386 / 106.7502593994), so
that a sun of solid angle Ω has radiance E/Ω per channel, as Mitsuba 3's RGB variants have it.
"""
import os
import struct
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = os.path.join(ROOT, "crates", "manylights", "data", "hosek_wilkie_rgb.bin")

# CIE 1931 2° colour matching functions at 320, 360, …, 720 nm (the CIE table; zero below 360).
CMF = np.array([
    [0.0, 0.0, 0.0], [0.0001299, 3.917e-06, 0.0006061], [0.01431, 0.000396, 0.06785],
    [0.34828, 0.023, 1.74706], [0.09564, 0.13902, 0.81295], [0.06327, 0.71, 0.07825],
    [0.5945, 0.995, 0.0039], [1.0622, 0.631, 0.0008], [0.4479, 0.175, 2e-05],
    [0.04677, 0.017, 0.0], [0.00289933, 0.001047, 0.0]])
XYZ_TO_SRGB = np.array([[3.240479, -1.537150, -0.498535],
                        [-0.969256, 1.875991, 0.041556],
                        [0.055648, -0.204043, 1.057311]])
RGB_SUN_SCALE = 467.069280386 / 106.7502593994140625


def read_tensor_file(path):
    """Mitsuba's TensorFile: magic, version u16, field count u32, then per field its name
    (u16 length + bytes), rank u16, dtype u8 (10 f32, 11 f64), offset u64 and shape u64s."""
    b = open(path, "rb").read()
    assert b[:12] == b"tensor_file\0", path
    o = 12
    _, n = struct.unpack_from("<HI", b, o)
    o += 6
    out = {}
    for _ in range(n):
        (length,) = struct.unpack_from("<H", b, o)
        o += 2
        name = b[o:o + length].decode()
        o += length
        rank, dtype, offset = struct.unpack_from("<HBQ", b, o)
        o += 11
        shape = struct.unpack_from("<" + "Q" * rank, b, o)
        o += 8 * rank
        dt = {10: "<f4", 11: "<f8"}[dtype]
        out[name] = np.frombuffer(b, dt, int(np.prod(shape)), offset).reshape(shape)
    return out


def main():
    if len(sys.argv) > 1:
        src = sys.argv[1]
    else:
        import mitsuba
        src = os.path.join(os.path.dirname(mitsuba.__file__), "data", "sunsky")
    sky = read_tensor_file(os.path.join(src, "sunsky_datasets.bin"))
    sampling = read_tensor_file(os.path.join(src, "sampling_data.bin"))
    params = sky["sky_params_rgb"]
    radiance = sky["sky_rad_rgb"]
    assert params.shape == (10, 2, 6, 3, 9) and radiance.shape == (10, 2, 6, 3)
    sun = sampling["sun_irradiance"]
    assert sun.shape == (10, 30, 11)
    xyz = np.einsum("tew,wc->tec", sun.astype(np.float64), CMF) / CMF.shape[0]
    sun_rgb = np.einsum("rc,tec->ter", XYZ_TO_SRGB, xyz) * RGB_SUN_SCALE
    blob = b"".join(a.astype("<f4").tobytes() for a in (params, radiance, sun_rgb))
    with open(OUT + ".tmp", "wb") as f:
        f.write(blob)
    os.replace(OUT + ".tmp", OUT)
    print(f"wrote {OUT} ({len(blob)} bytes)")


if __name__ == "__main__":
    main()
