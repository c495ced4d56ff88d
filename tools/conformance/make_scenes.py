"""Writes the conformance suite's feature scenes (scenes/conformance/*.xml) and their
textures: one small Mitsuba 3 scene per material, emitter and shape type the Mitsuba loader
maps, each the same stage (a floor, a back wall, an object, a light) with one feature
changed, so that a difference from Mitsuba 3's image points at that feature.

    python3 tools/conformance/make_scenes.py      (numpy only; no Mitsuba needed)

The manifest scenes/conformance/suite.json lists every scene of the suite, these and the
public ones, with what each covers; tools/conformance/references.py renders Mitsuba 3's
references of them and tools/conformance/report.py compares ours against those."""
import json
import math
import os
import struct
import zlib

import numpy as np

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
OUT = os.path.join(ROOT, "scenes", "conformance")
W, H = 80, 60

STAGE = """<scene version="3.0.0">
    <!-- conformance suite: {name} ({what}); written by tools/conformance/make_scenes.py -->
    <integrator type="path">
        <integer name="max_depth" value="{depth}"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1.3, 4" target="0, 0.45, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="{w}"/>
            <integer name="height" value="{h}"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="grey">
        <rgb name="reflectance" value="0.55, 0.55, 0.55"/>
    </bsdf>
    <bsdf type="diffuse" id="warm">
        <rgb name="reflectance" value="0.7, 0.45, 0.3"/>
    </bsdf>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="{floor}"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <translate z="-1.5"/>
        </transform>
        <ref id="warm"/>
    </shape>
{light}
{object}
</scene>
"""

AREA = """    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.6"/>
            <rotate x="1" angle="90"/>
            <translate x="0.6" y="2.6" z="0.8"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="18, 16, 13"/>
        </emitter>
    </shape>"""

SPHERE = """    <shape type="sphere">
        <point name="center" value="0, 0.5, 0"/>
        <float name="radius" value="0.5"/>
        {bsdf}
    </shape>"""

# a grey sphere for the light and shape scenes
GREY_SPHERE = SPHERE.format(bsdf='<ref id="grey"/>')


def bsdf_sphere(body):
    return SPHERE.format(bsdf=body)


def write_png(path, rgb8):
    """A minimal 8-bit RGB PNG writer (no imaging library needed)."""
    h, w, _ = rgb8.shape
    raw = b"".join(b"\x00" + rgb8[y].astype(np.uint8).tobytes() for y in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def textures():
    os.makedirs(os.path.join(OUT, "tex"), exist_ok=True)
    n = 128
    y, x = np.mgrid[0:n, 0:n] / n
    # height field: bumps on a grid (8×8 cells), smooth so that its gradient is well defined
    height = 0.5 + 0.5 * np.sin(2 * math.pi * 8 * x) * np.sin(2 * math.pi * 8 * y)
    write_png(os.path.join(OUT, "tex", "bumps.png"), np.repeat((height * 255)[..., None], 3, 2))
    # the matching tangent-space normal map (x along u, y along n × ∂p/∂u), stored raw
    k = 0.6
    gx = k * np.cos(2 * math.pi * 8 * x) * np.sin(2 * math.pi * 8 * y)
    gy = k * np.sin(2 * math.pi * 8 * x) * np.cos(2 * math.pi * 8 * y)
    nrm = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    write_png(os.path.join(OUT, "tex", "bumps_normal.png"), np.round((nrm * 0.5 + 0.5) * 255))
    # an opacity cut-out (grey, raw): round holes on a 4 × 3 grid, and a solid band
    holes = ((((x * 4) % 1 - 0.5) ** 2 + ((y * 3) % 1 - 0.5) ** 2) > 0.3 ** 2).astype(float)
    holes[:, : n // 8] = 1.0
    write_png(os.path.join(OUT, "tex", "holes.png"), np.repeat((holes * 255)[..., None], 3, 2))
    # a colour pattern (sRGB): stripes and a gradient
    col = np.stack([0.2 + 0.7 * x, 0.3 + 0.5 * (np.floor(y * 6) % 2), 0.8 - 0.6 * x], -1)
    write_png(os.path.join(OUT, "tex", "pattern.png"), np.round(col * 255))
    # a tiny environment map (lat-long, Radiance RGBE): a sky gradient and a bright patch
    eh, ew = 32, 64
    v, u = (np.mgrid[0:eh, 0:ew] + 0.5) / np.array([eh, ew])[:, None, None]
    env = np.stack([0.3 + 0.5 * (1 - v), 0.4 + 0.4 * (1 - v), 0.6 + 0.6 * (1 - v)], -1)
    patch = np.exp(-(((u - 0.3) / 0.05) ** 2 + ((v - 0.3) / 0.06) ** 2))
    env += patch[..., None] * np.array([40.0, 30.0, 18.0])
    write_rgbe(os.path.join(OUT, "tex", "sky.hdr"), env)


def write_rgbe(path, rgb):
    """Radiance RGBE, flat (not run-length encoded) scanlines."""
    h, w, _ = rgb.shape
    m = rgb.max(-1)
    e = np.where(m > 1e-32, np.floor(np.log2(np.maximum(m, 1e-32))) + 1, -128)
    scale = np.where(m > 1e-32, 256.0 / np.exp2(e), 0)
    px = np.concatenate([np.clip(rgb * scale[..., None], 0, 255), (e + 128)[..., None]], -1)
    with open(path, "wb") as f:
        f.write(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n" % (h, w))
        f.write(px.astype(np.uint8).tobytes())


def scenes():
    c = {}
    mat = lambda body: (AREA, bsdf_sphere(body))
    c["diffuse"] = ("diffuse sphere", mat('<bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.8"/></bsdf>'))
    c["conductor"] = ("smooth gold conductor", mat('<bsdf type="conductor"><string name="material" value="Au"/></bsdf>'))
    c["roughconductor"] = ("GGX copper, alpha 0.2", mat(
        '<bsdf type="roughconductor"><string name="material" value="Cu"/>'
        '<string name="distribution" value="ggx"/><float name="alpha" value="0.2"/></bsdf>'))
    c["roughconductor_aniso"] = ("anisotropic Beckmann aluminium", mat(
        '<bsdf type="roughconductor"><string name="material" value="Al"/>'
        '<string name="distribution" value="beckmann"/>'
        '<float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.3"/></bsdf>'))
    c["plastic"] = ("smooth plastic", mat(
        '<bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1, 0.3, 0.7"/></bsdf>'))
    c["roughplastic"] = ("GGX rough plastic, alpha 0.15", mat(
        '<bsdf type="roughplastic"><string name="distribution" value="ggx"/>'
        '<float name="alpha" value="0.15"/><rgb name="diffuse_reflectance" value="0.7, 0.2, 0.1"/></bsdf>'))
    c["dielectric"] = ("smooth glass sphere", mat('<bsdf type="dielectric"/>'))
    c["roughdielectric"] = ("GGX rough glass, alpha 0.2", mat(
        '<bsdf type="roughdielectric"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/></bsdf>'))
    c["thindielectric"] = ("thin glass pane", (AREA, """    <shape type="rectangle">
        <transform name="to_world"><scale x="0.7" y="0.5"/><rotate y="1" angle="30"/><translate y="0.5" z="0.3"/></transform>
        <bsdf type="thindielectric"/>
    </shape>"""))
    c["twosided"] = ("two-sided diffuse card seen from its back", (AREA, """    <shape type="rectangle">
        <transform name="to_world"><scale x="0.6" y="0.45"/><rotate y="1" angle="200"/><translate y="0.5"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.3"/></bsdf></bsdf>
    </shape>"""))
    c["bitmap"] = ("sRGB bitmap texture on a sphere", mat(
        '<bsdf type="diffuse"><texture name="reflectance" type="bitmap">'
        '<string name="filename" value="tex/pattern.png"/></texture></bsdf>'))
    c["checkerboard"] = ("checkerboard texture with a uv transform", mat(
        '<bsdf type="diffuse"><texture name="reflectance" type="checkerboard">'
        '<rgb name="color0" value="0.1, 0.1, 0.6"/><rgb name="color1" value="0.8, 0.8, 0.2"/>'
        '<transform name="to_uv"><scale x="6" y="3"/></transform></texture></bsdf>'))
    # (a bitmap, not a checkerboard: Mitsuba 3.9.1's checkerboard swaps its two colours
    # when read as a float, as an opacity is)
    mask_card = """    <shape type="rectangle">
        <transform name="to_world"><scale x="0.7" y="0.5"/><rotate y="1" angle="20"/><translate y="0.5" z="0.2"/></transform>
        <bsdf type="mask">
{opacity}
            <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.7, 0.3"/></bsdf></bsdf>
        </bsdf>
    </shape>"""
    c["mask"] = ("mask: bitmap opacity cut-out card", (AREA, mask_card.format(opacity="""            <texture name="opacity" type="bitmap">
                <boolean name="raw" value="true"/><string name="filename" value="tex/holes.png"/>
            </texture>""")))
    c["mask_half"] = ("mask: constant opacity 0.4", (AREA, mask_card.format(
        opacity='            <float name="opacity" value="0.4"/>')))
    bump_card = """    <shape type="rectangle">
        <transform name="to_world"><scale x="0.9" y="0.6"/><rotate x="1" angle="-35"/><translate y="0.5"/></transform>
        {bsdf}
    </shape>"""
    c["normalmap"] = ("normalmap on a tilted card", (AREA, bump_card.format(bsdf=
        '<bsdf type="normalmap"><texture name="normalmap" type="bitmap">'
        '<boolean name="raw" value="true"/><string name="filename" value="tex/bumps_normal.png"/></texture>'
        '<bsdf type="roughplastic"><float name="alpha" value="0.2"/>'
        '<rgb name="diffuse_reflectance" value="0.6, 0.6, 0.6"/></bsdf></bsdf>')))
    c["bumpmap"] = ("bumpmap on a tilted card", (AREA, bump_card.format(bsdf=
        '<bsdf type="bumpmap"><texture type="bitmap">'
        '<boolean name="raw" value="true"/><string name="filename" value="tex/bumps.png"/></texture>'
        '<float name="scale" value="0.004"/>'
        '<bsdf type="roughplastic"><float name="alpha" value="0.2"/>'
        '<rgb name="diffuse_reflectance" value="0.6, 0.6, 0.6"/></bsdf></bsdf>')))
    c["blendbsdf"] = ("blendbsdf: diffuse and rough copper, weighted by a bitmap", mat(
        '<bsdf type="blendbsdf"><texture name="weight" type="bitmap"><boolean name="raw" value="true"/>'
        '<string name="filename" value="tex/holes.png"/></texture>'
        '<bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.4, 0.8"/></bsdf>'
        '<bsdf type="roughconductor"><string name="material" value="Cu"/><float name="alpha" value="0.15"/></bsdf>'
        '</bsdf>'))
    c["blendbsdf_glass"] = ("blendbsdf of smooth glass and diffuse (a delta part), weight 0.3", mat(
        '<bsdf type="blendbsdf"><float name="weight" value="0.3"/>'
        '<bsdf type="dielectric"/><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.2"/></bsdf>'
        '</bsdf>'))
    # emitters
    c["point"] = ("point light", ("""    <emitter type="point">
        <point name="position" value="0.8, 2.2, 1.2"/>
        <rgb name="intensity" value="6, 5, 4"/>
    </emitter>""", GREY_SPHERE))
    c["spot"] = ("spot light", ("""    <emitter type="spot">
        <transform name="to_world"><lookat origin="1, 2.5, 1.5" target="0, 0.3, 0"/></transform>
        <rgb name="intensity" value="20, 18, 15"/>
        <float name="cutoff_angle" value="25"/>
        <float name="beam_width" value="15"/>
    </emitter>""", GREY_SPHERE))
    c["directional"] = ("directional light", ("""    <emitter type="directional">
        <vector name="direction" value="-0.4, -1, -0.5"/>
        <rgb name="irradiance" value="2.5, 2.3, 2"/>
    </emitter>""", GREY_SPHERE))
    c["constant"] = ("constant environment", ("""    <emitter type="constant">
        <rgb name="radiance" value="0.8, 0.9, 1.0"/>
    </emitter>""", GREY_SPHERE))
    c["envmap"] = ("lat-long environment map", ("""    <emitter type="envmap">
        <string name="filename" value="tex/sky.hdr"/>
        <transform name="to_world"><rotate y="1" angle="40"/></transform>
    </emitter>""", GREY_SPHERE))
    c["sphere_emitter"] = ("spherical area light (analytic)", ("""    <shape type="sphere">
        <point name="center" value="0.9, 1.8, 0.6"/>
        <float name="radius" value="0.2"/>
        <emitter type="area"><rgb name="radiance" value="30, 26, 20"/></emitter>
    </shape>""", GREY_SPHERE))
    c["disk_emitter"] = ("disk area light", ("""    <shape type="disk">
        <transform name="to_world"><scale value="0.4"/><rotate x="1" angle="90"/><translate x="-0.5" y="2.4" z="0.6"/></transform>
        <emitter type="area"><rgb name="radiance" value="20, 18, 14"/></emitter>
    </shape>""", GREY_SPHERE))
    c["cylinder_emitter"] = ("tube lamp (cylinder area light)", ("""    <shape type="cylinder">
        <point name="p0" value="-0.8, 1.6, 0.4"/>
        <point name="p1" value="0.8, 1.6, 0.4"/>
        <float name="radius" value="0.05"/>
        <emitter type="area"><rgb name="radiance" value="40, 36, 30"/></emitter>
    </shape>""", GREY_SPHERE))
    # shapes
    c["cube_ply"] = ("cube and PLY mesh", (AREA, """    <shape type="cube">
        <transform name="to_world"><scale value="0.3"/><rotate y="1" angle="30"/><translate x="-0.7" y="0.3"/></transform>
        <ref id="grey"/>
    </shape>
    <shape type="ply">
        <string name="filename" value="bunny.ply"/>
        <transform name="to_world"><scale value="5"/><translate x="0.4" y="-0.17"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.6, 0.4"/></bsdf>
    </shape>"""))
    c["obj_mesh"] = ("OBJ mesh with normals (smooth-shaded)", (AREA, """    <shape type="obj">
        <string name="filename" value="torus.obj"/>
        <transform name="to_world"><scale value="0.45"/><rotate x="1" angle="60"/><translate y="0.5"/></transform>
        <bsdf type="roughplastic"><float name="alpha" value="0.1"/><rgb name="diffuse_reflectance" value="0.3, 0.6, 0.3"/></bsdf>
    </shape>"""))
    return c


def torus_obj(path, R=1.0, r=0.35, nu=48, nv=24):
    lines = []
    for i in range(nu):
        for j in range(nv):
            u, v = 2 * math.pi * i / nu, 2 * math.pi * j / nv
            cx, cz = math.cos(u), math.sin(u)
            p = ((R + r * math.cos(v)) * cx, r * math.sin(v), (R + r * math.cos(v)) * cz)
            n = (math.cos(v) * cx, math.sin(v), math.cos(v) * cz)
            lines.append("v %.6f %.6f %.6f" % p)
            lines.append("vn %.6f %.6f %.6f" % n)
    idx = lambda i, j: (i % nu) * nv + (j % nv) + 1
    for i in range(nu):
        for j in range(nv):
            a, b, c_, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            lines.append(f"f {a}//{a} {d}//{d} {c_}//{c_} {b}//{b}")
    with open(path, "w") as f:
        f.write("# torus for the conformance suite (tools/conformance/make_scenes.py)\n")
        f.write("\n".join(lines) + "\n")


# A Veach-style multiple-importance test written twice, in pbrt-v4 and in Mitsuba 3 (our
# own layout after Veach's thesis, fig. 9.2): four copper-like plates of GGX roughness
# 0.01-0.25 (pbrt's "remaproughness" false: the roughness is alpha), three spherical lights
# from large and dim to small and bright, pbrt's maxdepth 3 (Mitsuba's max_depth 4).
PLATES = [(0.3, 4.1, -50, 0.01), (3.0, 2.7, -22, 0.05), (7.1, 1.8, -11, 0.1), (10.7, 1.2, -7, 0.25)]
MIS_LIGHTS = [(1.0, -2.8, 7.6), (0.5, 0.0, 30.4), (0.15, 2.7, 338.0)]
ETA, K = "0.200438 0.924033 1.102212", "3.912949 2.452848 2.142188"
CUBE_P = " ".join("%d %d %d" % (x, y, z) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1))
CUBE_I = "0 2 1 1 2 3 4 5 6 5 7 6 0 1 4 1 5 4 2 6 3 3 6 7 0 4 2 2 4 6 1 3 5 3 7 5"


def veach_mis():
    w, h = 96, 54
    pbrt = [f"# conformance suite: a Veach-style MIS test, pbrt-v4 twin of veach_mis.xml",
            'Integrator "path" "integer maxdepth" [ 3 ]',
            'Sampler "independent" "integer pixelsamples" [ 64 ]',
            'PixelFilter "box"',
            f'Film "rgb" "string filename" [ "veach_mis.exr" ] "integer xresolution" [ {w} ] "integer yresolution" [ {h} ]',
            "Scale -1 1 1", "LookAt 28.3 3.5 0  0 3.5 0  0 1 0",
            'Camera "perspective" "float fov" [ 20 ]', "WorldBegin",
            'Material "diffuse" "rgb reflectance" [ 0.5 0.5 0.5 ]',
            'Shape "bilinearmesh" "point3 P" [ -5 0 24  15 0 24  -5 0 -24  15 0 -24 ]',
            'Shape "bilinearmesh" "point3 P" [ -5 20 -24  -5 20 24  -5 0 -24  -5 0 24 ]']
    xml = ['<scene version="3.0.0">',
           "    <!-- conformance suite: a Veach-style MIS test, Mitsuba 3 twin of pbrt/veach_mis.pbrt -->",
           '    <integrator type="path"><integer name="max_depth" value="4"/></integrator>',
           '    <sensor type="perspective"><float name="fov" value="20"/><string name="fov_axis" value="smaller"/>',
           '        <transform name="to_world"><lookat origin="28.3, 3.5, 0" target="0, 3.5, 0" up="0, 1, 0"/></transform>',
           f'        <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/><rfilter type="box"/></film>',
           "    </sensor>",
           '    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.5"/></bsdf>',
           '    <shape type="rectangle"><transform name="to_world"><scale x="10" y="24"/><rotate x="1" angle="-90"/><translate x="5"/></transform><ref id="grey"/></shape>',
           '    <shape type="rectangle"><transform name="to_world"><scale x="24" y="10"/><rotate y="1" angle="90"/><translate x="-5" y="10"/></transform><ref id="grey"/></shape>']
    for cx, cy, tilt, r in PLATES:
        pbrt += ["AttributeBegin", f"Translate {cx} {cy} 0", f"Rotate {tilt} 0 0 1", "Scale 1.05 0.15 4",
                 f'Material "conductor" "float roughness" [ {r} ] "bool remaproughness" false "rgb eta" [ {ETA} ] "rgb k" [ {K} ]',
                 f'Shape "trianglemesh" "point3 P" [ {CUBE_P} ] "integer indices" [ {CUBE_I} ]', "AttributeEnd"]
        xml += [f'    <shape type="cube"><transform name="to_world"><scale x="1.05" y="0.15" z="4"/><rotate z="1" angle="{tilt}"/><translate x="{cx}" y="{cy}"/></transform>',
                f'        <bsdf type="twosided"><bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="{r}"/>'
                f'<rgb name="eta" value="{ETA.replace(" ", ", ")}"/><rgb name="k" value="{K.replace(" ", ", ")}"/></bsdf></bsdf></shape>']
    for rad, z, L in MIS_LIGHTS:
        pbrt += ["AttributeBegin", f'AreaLightSource "diffuse" "rgb L" [ {L} {L} {L} ]',
                 'Material "diffuse" "rgb reflectance" [ 0 0 0 ]', f"Translate 0 6.5 {z}",
                 f'Shape "sphere" "float radius" [ {rad} ]', "AttributeEnd"]
        xml.append(f'    <shape type="sphere"><point name="center" value="0, 6.5, {z}"/><float name="radius" value="{rad}"/>'
                   f'<emitter type="area"><rgb name="radiance" value="{L}"/></emitter></shape>')
    xml.append("</scene>")
    os.makedirs(os.path.join(OUT, "pbrt"), exist_ok=True)
    with open(os.path.join(OUT, "pbrt", "veach_mis.pbrt"), "w") as f:
        f.write("\n".join(pbrt) + "\n")
    with open(os.path.join(OUT, "veach_mis.xml"), "w") as f:
        f.write("\n".join(xml) + "\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    textures()
    torus_obj(os.path.join(OUT, "torus.obj"))
    bunny = os.path.join(ROOT, "scenes", "conformance", "bunny.ply")
    if not os.path.exists(bunny):
        raise SystemExit("scenes/conformance/bunny.ply (the Stanford bunny, res4) is missing")
    veach_mis()
    entries = [{"name": "veach_mis", "scene": "scenes/conformance/veach_mis.xml",
                "what": "Veach-style MIS plates (GGX alpha 0.01-0.25) and sphere lights, Mitsuba 3 twin",
                "format": "mitsuba3", "reference": "scenes/conformance/ref/veach_mis.exr"},
               {"name": "veach_mis_pbrt", "scene": "scenes/conformance/pbrt/veach_mis.pbrt",
                "what": "the same in pbrt-v4 (conductor, remaproughness false, maxdepth 3)",
                "format": "pbrt-v4", "reference": "scenes/conformance/ref/veach_mis.exr"}]
    for name, (what, (light, obj)) in scenes().items():
        depth = 12 if "dielectric" in name else 6
        xml = STAGE.format(name=name, what=what, depth=depth, w=W, h=H, light=light,
                           object=obj, floor="grey")
        with open(os.path.join(OUT, name + ".xml"), "w") as f:
            f.write(xml)
        entries.append({"name": name, "scene": f"scenes/conformance/{name}.xml", "what": what,
                        "format": "mitsuba3", "reference": f"scenes/conformance/ref/{name}.exr"})
    print(f"wrote {len(entries)} feature scenes to {OUT}")
    return entries


if __name__ == "__main__":
    entries = main()
    public = [
        {"name": "bitterli_cornell_mitsuba", "scene": "scenes/bitterli-cornell/scene_v3.xml",
         "what": "Bitterli's Cornell box, Mitsuba 3 XML (public)", "format": "mitsuba3",
         "reference": "scenes/conformance/ref/bitterli_cornell.exr", "resolution": [64, 64]},
        {"name": "bitterli_cornell_pbrt", "scene": "scenes/bitterli-cornell/scene-v4.pbrt",
         "what": "the same box in pbrt-v4 format, against Mitsuba 3's render of the XML",
         "format": "pbrt-v4", "reference": "scenes/conformance/ref/bitterli_cornell.exr",
         "resolution": [64, 64]},
    ]
    with open(os.path.join(OUT, "suite.json"), "w") as f:
        json.dump({"scenes": entries + public}, f, indent=1)
