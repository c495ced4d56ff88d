"""The conformance suite's report: renders every scene of scenes/conformance/suite.json with
our path tracer (the command line, at the scene's resolution or the entry's), compares it
with Mitsuba 3's reference (tools/conformance/references.py), and writes
docs/conformance.md (the table: per-channel mean ratio, relMSE, the two renders' noise,
our warnings) and docs/conformance.png (a strip per scene: ours | Mitsuba 3 | relative
difference in false colour, blue = ours darker, red = brighter, full at ±20%).

    $MITSUBA_PYTHON tools/conformance/report.py [--spp 1024] [--bin target/release/manylights]

Only numpy and Mitsuba's Bitmap (for EXR and PNG) are used from Python."""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")
ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))


def rel(x, r):
    return float(np.mean((x - r) ** 2 / (r ** 2 + 1e-2)))


def read(path):
    return np.array(mi.Bitmap(path), dtype=np.float64)[..., :3]


def render(binary, entry, spp, seed, out):
    cmd = [binary, "render", os.path.join(ROOT, entry["scene"]), "--integrator", "path",
           "--spp", str(spp), "--seed", str(seed), "--sampler", "independent", "-q", "-o", out]
    if "resolution" in entry:
        cmd += ["--res", "%dx%d" % tuple(entry["resolution"])]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{entry['name']}: {p.stderr.strip()}")
    return [l for l in p.stderr.splitlines() if "warning" in l.lower()]


def tonemap(x):
    x = np.clip(x, 0, None)
    x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.clip(x, 0, 1)


def diff_colour(ours, ref):
    d = (ours.mean(-1) - ref.mean(-1)) / np.maximum(ref.mean(-1), 1e-2)
    t = np.clip(d / 0.2, -1, 1)[..., None]
    red, blue, white = np.array([1.0, 0.1, 0.1]), np.array([0.1, 0.3, 1.0]), np.ones(3)
    return np.where(t > 0, white * (1 - t) + red * t, white * (1 + t) - blue * t)


NOTES = """
## What the suite found, and what it does not cover yet

Found and fixed when the suite was first run (each had been inside the 1-2% the Cornell-box
anchors allow):
- **An emitting Mitsuba shape without a `bsdf` reflected light** (diffuse 0.5); Mitsuba
  makes it black. Every area-lit scene was 0.7% too bright, its 4th bounce 26%.
- **A PLY or OBJ mesh without normals was flat-shaded**; Mitsuba smooths it with
  angle-weighted vertex normals (the bunny's silhouette and shading differed).
- **Environment maps**: Mitsuba puts the first row at the zenith and the last at the nadir
  (v·(h − 1)), not at texel centres; and a sample that rounded onto a pole had a density
  its direction did not, which made one NaN sample in 2.5 million.
- `mask`, `normalmap`, `bumpmap` (Mitsuba 3's frame: ∂p/∂u and ∂p/∂v displaced along the
  shading normal by the height's exact bilinear gradient), `blendbsdf` and 0.6's
  `roughdiffuse` had fallen back to their nested BSDF with a warning.

Known differences:
- `normalmap` is 0.5-0.6% brighter: Mitsuba drops light directions below the unperturbed
  shading normal (a light-leak guard); we evaluate in the perturbed frame only, as pbrt-v4
  and Cycles do.
- Mitsuba 3.9.1's `checkerboard` read as a float (an opacity, a roughness) swaps its two
  colours (its `eval_1` against its `eval`, checked directly); the mask scene uses a bitmap.

pbrt-v4: the Veach-style MIS scene (conductor plates of GGX alpha 0.01-0.25 with
`remaproughness` false, three spherical lights, `maxdepth` 3) is written twice, in pbrt-v4
and in Mitsuba 3; our pbrt-v4 render is within 0.3% of Mitsuba's render of the twin. The
public pbrt-v4 version of Veach's scene (Bitterli's, not in the repository) was checked the
same way once by hand: means within 0.4%, the plates sharp and dark as in the reference, so
the issue's "40-60% too bright" is not reproduced any more.

Not covered yet (issue 31): `roughdiffuse` is not in Mitsuba 3, so it is checked against
Oren-Nayar's equations instead (`material::tests`); `principled` still falls back; pbrt-v4's `coateddiffuse` and `coatedconductor` (pbrt's stochastic layered BSDF, which
Mitsuba has no twin of) and a smooth glass object in pbrt-v4 are not in the suite, nor glTF
assets against Blender Cycles; the larger public scenes (Bitterli's interiors) are not
fetched.
"""


def main():
    args = sys.argv[1:]
    spp = int(args[args.index("--spp") + 1]) if "--spp" in args else 1024
    binary = args[args.index("--bin") + 1] if "--bin" in args else os.path.join(
        ROOT, "target", "release", "manylights")
    suite = json.load(open(os.path.join(ROOT, "scenes", "conformance", "suite.json")))
    refs = json.load(open(os.path.join(ROOT, "scenes", "conformance", "ref", "refs.json")))
    rows, strips = [], []
    tmp = tempfile.mkdtemp()
    for e in suite["scenes"]:
        ref = read(os.path.join(ROOT, e["reference"]))
        a, b = os.path.join(tmp, "a.exr"), os.path.join(tmp, "b.exr")
        warn = render(binary, e, spp // 2, 1, a)
        render(binary, e, spp // 2, 2, b)
        ia, ib = read(a), read(b)
        ours = 0.5 * (ia + ib)
        our_noise = rel(ia, ib) / 4
        ref_noise = refs[os.path.basename(e["reference"])]["noise_rel_mse"]
        ratio = ours.reshape(-1, 3).mean(0) / ref.reshape(-1, 3).mean(0)
        err = rel(ours, ref)
        ok = np.abs(ratio - 1).max() <= 0.02 and err <= 2 * (our_noise + ref_noise)
        rows.append((e, ratio, err, our_noise, ref_noise, len(warn), ok))
        print(f"{e['name']:<26} {ratio.round(3)} relMSE {err:.2e} noise {our_noise:.1e}+{ref_noise:.1e}"
              f" {'ok' if ok else 'DIFFERS'}", flush=True)
        h = 60
        scale = lambda im: im[np.linspace(0, im.shape[0] - 1, h).astype(int)][
            :, np.linspace(0, im.shape[1] - 1, int(im.shape[1] * h / im.shape[0])).astype(int)]
        strip = np.concatenate([tonemap(scale(ours)), tonemap(scale(ref)), scale(diff_colour(ours, ref))], 1)
        strips.append(strip)
    width = max(s.shape[1] for s in strips)
    pad = lambda s: np.pad(s, ((0, 2), (0, width - s.shape[1]), (0, 0)), constant_values=1)
    sheet = np.concatenate([pad(s) for s in strips], 0)
    os.makedirs(os.path.join(ROOT, "docs"), exist_ok=True)
    mi.Bitmap((sheet * 255).astype(np.uint8), mi.Bitmap.PixelFormat.RGB).write(
        os.path.join(ROOT, "docs", "conformance.png"))
    with open(os.path.join(ROOT, "docs", "conformance.md"), "w") as f:
        f.write("# Conformance suite: our path tracer against Mitsuba 3\n\n")
        f.write("Written by `tools/conformance/report.py` (our path tracer, %d spp in two halves of "
                "independent seeds; Mitsuba 3.9.1 `llvm_ad_rgb` references of `tools/conformance/"
                "references.py`). The target: every mean within 2%% per channel, and relMSE within 2x "
                "of the two renders' own noise. The test `crates/manylights/tests/conformance.rs` "
                "checks the same at 256 spp.\n\n" % spp)
        f.write("| scene | covers | mean ratio R, G, B | relMSE | noise ours + Mitsuba | warnings | |\n")
        f.write("|---|---|---|---|---|---|---|\n")
        for e, ratio, err, on, rn, w, ok in rows:
            f.write(f"| {e['name']} | {e['what']} | {ratio[0]:.3f}, {ratio[1]:.3f}, {ratio[2]:.3f} | "
                    f"{err:.2e} | {on:.1e} + {rn:.1e} | {w} | {'ok' if ok else '**differs**'} |\n")
        f.write("\n![ours | Mitsuba 3 | difference](conformance.png)\n\n"
                "Each strip: ours, Mitsuba 3's, and the relative difference of their means "
                "(white equal, red ours brighter, blue darker, full colour at 20%).\n")
        f.write(NOTES)


if __name__ == "__main__":
    main()
