"""Renders a `manylights export` directory with Blender Cycles (the pip package `bpy`, CPU),
for the benchmark report (tools/report/report.py) — the Cycles counterpart of
tools/bench/mitsuba_time.py.

usage: cycles_render.py EXPORT_DIR OUT.exr --spp N [--light-tree on|off] [--repeats R]
                        [--seed S] [--threads T]

Builds the Blender scene from EXPORT_DIR/scene.json and its PLY meshes (camera, film, materials,
emitters, depth as `manylights export` wrote them; see docs/cycles.md for how each maps), renders
REPEATS times at N spp and writes the last image as a float32 EXR. Prints one line of JSON,
prefixed "CYCLES-RESULT ": {"renderer", "light_tree", "spp", "times": [...], "setup": [...],
"build", "threads", "notes": [...]} — "times" are wall seconds of path tracing alone, from
Cycles' first "Sample 0/N" status to the end of the render call (scene sync, BVH and light
tree building are "setup"; Blender's start and our scene building, "build", are not counted),
as tools/bench/mitsuba_time.py times Mitsuba's render call after loading.
"""
import argparse
import json
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix, Vector

NOTES = []


def note(msg):
    if msg not in NOTES:
        NOTES.append(msg)


# --------------------------------------------------------------------------- meshes

PLY_TYPES = {"float": "<f4", "uint": "<u4", "int": "<i4", "uchar": "u1"}


def read_ply(path):
    """The binary little-endian PLYs `manylights export` writes: (positions, normals, uvs,
    triangles) as numpy arrays (normals / uvs None when absent)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode("ascii").splitlines()
    nv = nf = 0
    props = []
    for line in head:
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            nv = int(w[2])
        elif w[:2] == ["element", "face"]:
            nf = int(w[2])
        elif w[0] == "property" and w[1] != "list":
            props.append((w[2], PLY_TYPES[w[1]]))
    vdt = np.dtype(props)
    verts = np.frombuffer(data, dtype=vdt, count=nv, offset=end)
    fdt = np.dtype([("n", "u1"), ("i", "<u4", (3,))])
    faces = np.frombuffer(data, dtype=fdt, count=nf, offset=end + nv * vdt.itemsize)
    if nf and not np.all(faces["n"] == 3):
        raise SystemExit(f"{path}: only triangles are expected")
    names = vdt.names
    pos = np.stack([verts["x"], verts["y"], verts["z"]], axis=1).astype(np.float32)
    nrm = np.stack([verts["nx"], verts["ny"], verts["nz"]], axis=1) if "nx" in names else None
    uv = np.stack([verts["u"], verts["v"]], axis=1) if "u" in names else None
    return pos, nrm, uv, faces["i"].astype(np.int64)


def make_mesh(name, pos, nrm, uv, tris):
    me = bpy.data.meshes.new(name)
    nv, nt = len(pos), len(tris)
    me.vertices.add(nv)
    me.vertices.foreach_set("co", pos.ravel())
    me.loops.add(3 * nt)
    me.loops.foreach_set("vertex_index", tris.ravel().astype(np.int32))
    me.polygons.add(nt)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * nt, 3, dtype=np.int32))
    me.update(calc_edges=True)
    me.validate(verbose=False)
    if uv is not None:
        layer = me.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", uv[tris.ravel()].astype(np.float32).ravel())
    if nrm is not None:
        me.shade_smooth()
        n = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        me.normals_split_custom_set_from_vertices([tuple(v) for v in n.tolist()])
    else:
        me.shade_flat()
    return me


# --------------------------------------------------------------------------- shaders

class Nodes:
    def __init__(self, tree):
        self.t = tree
        self.uv = None

    def new(self, kind, **props):
        n = self.t.nodes.new(kind)
        for k, v in props.items():
            setattr(n, k, v)
        return n

    def link(self, out, inp):
        self.t.links.new(out, inp)

    def math(self, op, a, b=None):
        n = self.new("ShaderNodeMath", operation=op)
        for k, x in enumerate((a, b)):
            if x is None:
                continue
            if isinstance(x, (int, float)):
                n.inputs[k].default_value = float(x)
            else:
                self.link(x, n.inputs[k])
        return n.outputs[0]

    def uv_affine(self, to_uv, flip_v):
        """Our (u, v) → to_uv (2×3 rows) → optionally v ↦ 1 − v (Blender images: v = 0 is the
        bottom row; ours: row 0 at v = 0). Returns the two scalar sockets."""
        if self.uv is None:
            self.uv = self.new("ShaderNodeUVMap", uv_map="UVMap").outputs["UV"]
        out = []
        for row, flip in ((to_uv[0], False), (to_uv[1], flip_v)):
            s = -1.0 if flip else 1.0
            d = self.new("ShaderNodeVectorMath", operation="DOT_PRODUCT")
            self.link(self.uv, d.inputs[0])
            d.inputs[1].default_value = (s * row[0], s * row[1], 0.0)
            out.append(self.math("ADD", d.outputs["Value"], (1.0 - row[2]) if flip else row[2]))
        return out

    def texture(self, tex, images):
        """A colour input: ('value', (r, g, b)) for constants, ('socket', socket) otherwise."""
        if "rgb" in tex:
            return ("value", tuple(tex["rgb"]))
        if "bitmap" in tex:
            u, v = self.uv_affine(tex["to_uv"], flip_v=True)
            c = self.new("ShaderNodeCombineXYZ")
            self.link(u, c.inputs[0])
            self.link(v, c.inputs[1])
            img = images(tex["bitmap"])
            t = self.new("ShaderNodeTexImage", image=img,
                         interpolation="Closest" if tex["filter"] == "nearest" else "Linear",
                         extension={"repeat": "REPEAT", "clamp": "EXTEND", "mirror": "MIRROR"}[tex["wrap"]])
            self.link(c.outputs[0], t.inputs["Vector"])
            sc = tex["scale"]
            if sc == [1.0, 1.0, 1.0]:
                return ("socket", t.outputs["Color"])
            m = self.new("ShaderNodeVectorMath", operation="MULTIPLY")
            self.link(t.outputs["Color"], m.inputs[0])
            m.inputs[1].default_value = tuple(sc)
            return ("socket", m.outputs["Vector"])
        if "checkerboard" in tex:
            cb = tex["checkerboard"]
            u, v = self.uv_affine(cb["to_uv"], flip_v=False)
            gx = self.math("GREATER_THAN", self.math("FRACT", u), 0.5)
            gy = self.math("GREATER_THAN", self.math("FRACT", v), 0.5)
            diff = self.math("ABSOLUTE", self.math("SUBTRACT", gx, gy))
            mix = self.new("ShaderNodeMix", data_type="RGBA")
            self.link(diff, mix.inputs["Factor"])
            mix.inputs[6].default_value = tuple(cb["color0"]) + (1.0,)  # A
            mix.inputs[7].default_value = tuple(cb["color1"]) + (1.0,)  # B
            return ("socket", mix.outputs[2])
        raise SystemExit(f"unknown texture {tex}")

    def set_input(self, sock, tex, images):
        kind, v = self.texture(tex, images)
        if kind == "value":
            sock.default_value = v + (1.0,) if len(sock.default_value) == 4 else v
        else:
            self.link(v, sock)


def scalar(tex, what):
    """A constant scalar from a texture (roughness); textured ones by their mean, noted."""
    if "rgb" in tex:
        return float(tex["rgb"][0])
    note(f"textured {what} approximated by its mean")
    return float(tex["mean"][0])


def roughness(alpha):
    # Cycles' Roughness r is α = r² (GGX and Beckmann), Mitsuba's alpha is α itself
    return math.sqrt(max(alpha, 0.0))


def distribution(name):
    return {"ggx": "GGX", "beckmann": "BECKMANN"}[name]


def plastic_node(N, m, images):
    """Mitsuba's (rough)plastic, f = specular + ρ' / (π η²) · T(cos_i) · T(cos_o) · cos_i with
    ρ' = ρ / (1 − R_int) (ρ / (1 − ρ R_int) when nonlinear) and T its transmittance table:
    the specular lobe is a Principled BSDF with a black base (GGX dielectric reflection, the
    same microfacet model), the base a Lambertian whose colour follows T(cos_o) through a
    curve of the exported table. Cycles' shaders see the view direction only, so T(cos_i)
    becomes its cosine-weighted mean — the one approximation (a few percent where light
    arrives at grazing angles)."""
    rough = m["type"] == "roughplastic"
    eta, rint, table = m["eta"], m["internal_reflectance"], m["external_transmittance"]
    mus = np.linspace(0.0, 1.0, len(table))
    t = np.array(table, dtype=float)
    tbar = float(np.sum(0.5 * (t[1:] * mus[1:] + t[:-1] * mus[:-1]) * np.diff(mus)) * 2.0)
    note("(rough)plastic: Mitsuba's model rebuilt from its tables, with the incident-side "
         f"transmittance replaced by its mean ({tbar:.3f})")
    spec = N.new("ShaderNodeBsdfPrincipled")
    spec.distribution = "GGX"
    if rough and m["distribution"] != "ggx":
        note("beckmann roughplastic approximated with GGX")
    spec.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    spec.inputs["Metallic"].default_value = 0.0
    spec.inputs["Roughness"].default_value = roughness(m["alpha"]) if rough else 0.0
    spec.inputs["IOR"].default_value = eta
    if "Specular IOR Level" in spec.inputs:
        spec.inputs["Specular IOR Level"].default_value = 0.5  # F0 from the IOR, unscaled
    if m["specular_reflectance"].get("rgb") != [1.0, 1.0, 1.0]:
        note("plastic specular_reflectance ≠ 1 ignored")
    # T(cos_o): cos_o = N · I (I points to the viewer)
    geo = N.new("ShaderNodeNewGeometry")
    dot = N.new("ShaderNodeVectorMath", operation="DOT_PRODUCT")
    N.link(geo.outputs["Normal"], dot.inputs[0])
    N.link(geo.outputs["Incoming"], dot.inputs[1])
    fc = N.new("ShaderNodeFloatCurve")
    curve = fc.mapping.curves[0]
    while len(curve.points) < len(table):
        curve.points.new(0.5, 0.5)
    for pt, x, y in zip(curve.points, mus, table):
        pt.location = (float(x), float(y))
        pt.handle_type = "VECTOR"
    fc.mapping.update()
    fc.inputs["Factor"].default_value = 1.0
    N.link(dot.outputs["Value"], fc.inputs["Value"])
    k = tbar / (eta * eta)
    kind, rho = N.texture(m["diffuse_reflectance"], images)
    if kind == "value":
        r = np.array(rho, dtype=float)
        r = r / (1.0 - r * rint) if m["nonlinear"] else r / (1.0 - rint)
        base = tuple(float(x) for x in r * k)
        scale = N.new("ShaderNodeVectorMath", operation="SCALE")
        scale.inputs[0].default_value = base
    else:
        if m["nonlinear"]:
            den = N.new("ShaderNodeVectorMath", operation="MULTIPLY_ADD")
            N.link(rho, den.inputs[0])
            den.inputs[1].default_value = (-rint,) * 3
            den.inputs[2].default_value = (1.0,) * 3
            div = N.new("ShaderNodeVectorMath", operation="DIVIDE")
            N.link(rho, div.inputs[0])
            N.link(den.outputs["Vector"], div.inputs[1])
            rho = div.outputs["Vector"]
            kk = k
        else:
            kk = k / (1.0 - rint)
        mul = N.new("ShaderNodeVectorMath", operation="SCALE")
        N.link(rho, mul.inputs[0])
        mul.inputs["Scale"].default_value = kk
        scale = N.new("ShaderNodeVectorMath", operation="SCALE")
        N.link(mul.outputs["Vector"], scale.inputs[0])
    N.link(fc.outputs["Value"], scale.inputs["Scale"])
    diff = N.new("ShaderNodeBsdfDiffuse")
    diff.inputs["Roughness"].default_value = 0.0
    N.link(scale.outputs["Vector"], diff.inputs["Color"])
    add = N.new("ShaderNodeAddShader")
    N.link(spec.outputs[0], add.inputs[0])
    N.link(diff.outputs[0], add.inputs[1])
    return add.outputs[0]


def bsdf_node(N, m, images):
    """The surface closure of one exported material (without emission)."""
    ty = m["type"]
    if ty == "diffuse":
        b = N.new("ShaderNodeBsdfDiffuse")
        b.inputs["Roughness"].default_value = 0.0  # Lambertian
        N.set_input(b.inputs["Color"], m["reflectance"], images)
        return b.outputs[0]
    if ty == "blendbsdf":
        mix = N.new("ShaderNodeMixShader")
        if "rgb" in m["weight"]:
            mix.inputs["Fac"].default_value = scalar(m["weight"], "weight")
        else:
            N.set_input(mix.inputs["Fac"], m["weight"], images)
        N.link(bsdf_node(N, m["first"], images), mix.inputs[1])
        N.link(bsdf_node(N, m["second"], images), mix.inputs[2])
        return mix.outputs[0]
    if ty == "roughdiffuse":
        # Cycles' Oren-Nayar takes σ; Mitsuba's α is σ·√2 (its own conversion)
        note("roughdiffuse as Cycles' Oren-Nayar diffuse (a different variant of the model)")
        b = N.new("ShaderNodeBsdfDiffuse")
        b.inputs["Roughness"].default_value = scalar(m["alpha"], "alpha") / math.sqrt(2.0)
        N.set_input(b.inputs["Color"], m["reflectance"], images)
        return b.outputs[0]
    if ty in ("conductor", "roughconductor"):
        b = N.new("ShaderNodeBsdfMetallic", fresnel_type="PHYSICAL_CONDUCTOR")
        if ty == "roughconductor":
            au, av = scalar(m["alpha_u"], "alpha"), scalar(m["alpha_v"], "alpha")
            if abs(au - av) > 1e-6:
                note("anisotropic roughconductor approximated as isotropic (geometric mean α)")
            b.distribution = distribution(m["distribution"])
            b.inputs["Roughness"].default_value = roughness(math.sqrt(au * av))
        else:
            b.distribution = "GGX"
            b.inputs["Roughness"].default_value = 0.0
        b.inputs["IOR"].default_value = tuple(m["eta"])
        b.inputs["Extinction"].default_value = tuple(m["k"])
        if m["specular_reflectance"].get("rgb") != [1.0, 1.0, 1.0]:
            note("conductor specular_reflectance ≠ 1 ignored (Cycles' physical conductor has no tint)")
        return b.outputs[0]
    if ty in ("plastic", "roughplastic"):
        return plastic_node(N, m, images)
    if ty in ("dielectric", "roughdielectric"):
        b = N.new("ShaderNodeBsdfGlass")
        b.distribution = "GGX" if ty == "dielectric" else distribution(m["distribution"])
        a = 0.0
        if ty == "roughdielectric":
            au, av = scalar(m["alpha_u"], "alpha"), scalar(m["alpha_v"], "alpha")
            a = math.sqrt(au * av)
        b.inputs["Roughness"].default_value = roughness(a)
        b.inputs["IOR"].default_value = m["eta"]
        N.set_input(b.inputs["Color"], m["specular_transmittance"], images)
        return b.outputs[0]
    if ty == "thindielectric":
        note("thindielectric approximated by a Fresnel mix of a mirror and straight transmission")
        f = N.new("ShaderNodeFresnel")
        f.inputs["IOR"].default_value = m["eta"]
        g = N.new("ShaderNodeBsdfGlossy", distribution="GGX")
        g.inputs["Roughness"].default_value = 0.0
        t = N.new("ShaderNodeBsdfTransparent")
        N.set_input(t.inputs["Color"], m["specular_transmittance"], images)
        mix = N.new("ShaderNodeMixShader")
        N.link(f.outputs[0], mix.inputs[0])
        N.link(t.outputs[0], mix.inputs[1])
        N.link(g.outputs[0], mix.inputs[2])
        return mix.outputs[0]
    if ty == "metallicroughness":
        note("glTF metallic-roughness mapped onto Cycles' Principled BSDF (its own metal/dielectric blend)")
        b = N.new("ShaderNodeBsdfPrincipled")
        N.set_input(b.inputs["Base Color"], m["base_color"], images)
        b.inputs["Metallic"].default_value = scalar(m["metallic"], "metallic")
        b.inputs["Roughness"].default_value = roughness(scalar(m["alpha"], "alpha"))
        b.inputs["IOR"].default_value = m["eta"]
        return b.outputs[0]
    if ty == "null":
        return N.new("ShaderNodeBsdfTransparent").outputs[0]
    raise SystemExit(f"unsupported material type {ty}")


def make_material(name, m, emission, images):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True  # always on (and deprecated) from Blender 5
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    N = Nodes(nt)
    out = N.new("ShaderNodeOutputMaterial", target="CYCLES")
    surf = bsdf_node(N, m, images)
    back = None
    if not m["two_sided"] and m["type"] in ("diffuse", "conductor", "roughconductor", "plastic", "roughplastic"):
        # Mitsuba's one-sided BSDFs are black from behind
        back = N.new("ShaderNodeNewGeometry").outputs["Backfacing"]
        black = N.new("ShaderNodeBsdfDiffuse")
        black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        mix = N.new("ShaderNodeMixShader")
        N.link(back, mix.inputs[0])
        N.link(surf, mix.inputs[1])
        N.link(black.outputs[0], mix.inputs[2])
        surf = mix.outputs[0]
    if emission is not None:
        # Emission of strength 1 and colour c has radiance c: the exported radiance as is.
        # One-sided: mix(backfacing) of (emission + surface) and the surface alone, which keeps
        # the strength a constant Cycles can read for the light tree's emission estimate,
        # and light sampling on the front only
        e = N.new("ShaderNodeEmission")
        N.set_input(e.inputs["Color"], emission["radiance"], images)
        e.inputs["Strength"].default_value = 1.0
        add = N.new("ShaderNodeAddShader")
        N.link(e.outputs[0], add.inputs[0])
        N.link(surf, add.inputs[1])
        if emission["two_sided"]:
            mat.cycles.emission_sampling = "FRONT_BACK"
            surf = add.outputs[0]
        else:
            mat.cycles.emission_sampling = "FRONT"
            if back is None:
                back = N.new("ShaderNodeNewGeometry").outputs["Backfacing"]
            mix = N.new("ShaderNodeMixShader")
            N.link(back, mix.inputs[0])
            N.link(add.outputs[0], mix.inputs[1])
            N.link(surf, mix.inputs[2])
            surf = mix.outputs[0]
    N.link(surf, out.inputs["Surface"])
    return mat


# --------------------------------------------------------------------------- lights, camera

def light_object(name, kind, colour, energy_scale):
    c = np.array(colour, dtype=float)
    peak = float(c.max()) if c.max() > 0 else 1.0
    ld = bpy.data.lights.new(name, type=kind)
    ld.color = tuple(c / peak)
    ld.energy = peak * energy_scale
    ob = bpy.data.objects.new(name, ld)
    bpy.context.scene.collection.objects.link(ob)
    return ob, ld


def add_lights(doc, images):
    world = bpy.data.worlds.new("World")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    nt = world.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    N = Nodes(nt)
    out = N.new("ShaderNodeOutputWorld", target="CYCLES")
    backgrounds = []
    for k, l in enumerate(doc["lights"]):
        ty = l["type"]
        if ty == "point":
            # Blender's point watts P give intensity P / (4π) W/sr (checked: image mean within
            # 0.01% of ours on a test plane)
            ob, ld = light_object(f"point{k}", "POINT", l["intensity"], 4 * math.pi)
            ld.shadow_soft_size = 0.0
            if hasattr(ld, "use_soft_falloff"):
                ld.use_soft_falloff = False
            ob.location = l["position"]
        elif ty == "spot":
            ob, ld = light_object(f"spot{k}", "SPOT", l["intensity"], 4 * math.pi)
            ld.shadow_soft_size = 0.0
            if hasattr(ld, "use_soft_falloff"):
                ld.use_soft_falloff = False
            ld.spot_size = 2 * math.radians(l["cutoff_deg"])
            ld.spot_blend = max(0.0, min(1.0, 1 - l["beam_width_deg"] / max(l["cutoff_deg"], 1e-6)))
            ob.location = l["position"]
            ob.rotation_mode = "QUATERNION"
            ob.rotation_quaternion = Vector(l["direction"]).to_track_quat("-Z", "Y")
            note("spot lights: Cycles' smoothstep falloff approximates Mitsuba's linear one between "
                 "beam_width and cutoff (a few percent brighter)")
        elif ty == "directional":
            # a sun of strength E gives irradiance E on a surface facing it
            ob, ld = light_object(f"sun{k}", "SUN", l["irradiance"], 1.0)
            ld.angle = 0.0
            ob.rotation_mode = "QUATERNION"
            ob.rotation_quaternion = Vector(l["direction"]).to_track_quat("-Z", "Y")
        elif ty == "sun":
            # the sun's disk: Cycles' sun of the same irradiance and angular diameter
            ob, ld = light_object(f"sun{k}", "SUN", l["irradiance"], 1.0)
            ld.angle = math.radians(l["angle_deg"])
            ob.rotation_mode = "QUATERNION"
            ob.rotation_quaternion = Vector(l["direction"]).to_track_quat("-Z", "Y")
        elif ty == "constant":
            bg = N.new("ShaderNodeBackground")
            bg.inputs["Color"].default_value = tuple(l["radiance"]) + (1.0,)
            bg.inputs["Strength"].default_value = 1.0
            backgrounds.append(bg.outputs[0])
        elif ty == "envmap":
            # Blender looks up equirect(d') with d' = (z, x, y) of the map's local direction
            # (Mitsuba's lat-long: u = 0 looks down −z, v = 0 is +y); checked on a rotated test
            # map: relMSE 5e-5 against ours
            m = np.array(l["to_world"], dtype=float)[:3, :3]
            inv = np.linalg.inv(m)
            rows = [inv[2], inv[0], inv[1]]
            tc = N.new("ShaderNodeTexCoord")
            comb = N.new("ShaderNodeCombineXYZ")
            for i, r in enumerate(rows):
                d = N.new("ShaderNodeVectorMath", operation="DOT_PRODUCT")
                N.link(tc.outputs["Generated"], d.inputs[0])
                d.inputs[1].default_value = tuple(float(x) for x in r)
                N.link(d.outputs["Value"], comb.inputs[i])
            env = N.new("ShaderNodeTexEnvironment", image=images(l["file"]), interpolation="Linear")
            N.link(comb.outputs[0], env.inputs["Vector"])
            bg = N.new("ShaderNodeBackground")
            N.link(env.outputs["Color"], bg.inputs["Color"])
            bg.inputs["Strength"].default_value = l["scale"]
            backgrounds.append(bg.outputs[0])
        else:
            raise SystemExit(f"unsupported light type {ty}")
    if not backgrounds:
        bg = N.new("ShaderNodeBackground")
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
        backgrounds.append(bg.outputs[0])
    s = backgrounds[0]
    for b in backgrounds[1:]:
        add = N.new("ShaderNodeAddShader")
        N.link(s, add.inputs[0])
        N.link(b, add.inputs[1])
        s = add.outputs[0]
    N.link(s, out.inputs["Surface"])
    bpy.context.scene.world = world


def add_camera(doc):
    c = doc["camera"]
    w, h = doc["resolution"]
    cd = bpy.data.cameras.new("camera")
    cd.type = "PERSP"
    cd.sensor_fit = "HORIZONTAL"
    cd.sensor_width = 36.0
    cd.lens = cd.sensor_width / (2.0 * c["tan_half"][0])
    cd.shift_x = cd.shift_y = 0.0
    cd.clip_start = c["near_clip"]
    cd.clip_end = c["far_clip"]
    if c["lens_radius"] > 0:
        cd.dof.use_dof = True
        cd.dof.focus_distance = c["focus_distance"]
        # Cycles' aperture radius is (lens in m) / (2 f-stop)
        cd.dof.aperture_fstop = (cd.lens * 1e-3) / (2.0 * c["lens_radius"])
    if abs(c["tan_half"][1] - c["tan_half"][0] * h / w) > 1e-4 * c["tan_half"][0]:
        note("non-square pixels in the exported camera: not reproduced")
    if c["mirrors_handedness"]:
        note("the camera transform mirrors the image: not reproduced")
    # ours: +z forward, +y up, +x to the image's left; Blender's: −z forward, +y up, +x right
    f, u, left = (Vector(c[k]) for k in ("forward", "up", "left"))
    right = -left
    m = Matrix((
        (right.x, u.x, -f.x, c["origin"][0]),
        (right.y, u.y, -f.y, c["origin"][1]),
        (right.z, u.z, -f.z, c["origin"][2]),
        (0, 0, 0, 1),
    ))
    ob = bpy.data.objects.new("camera", cd)
    bpy.context.scene.collection.objects.link(ob)
    ob.matrix_world = m
    bpy.context.scene.camera = ob


# --------------------------------------------------------------------------- settings

def configure(doc, spp, light_tree, threads):
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    w, h = doc["resolution"]
    sc.render.resolution_x, sc.render.resolution_y = w, h
    sc.render.resolution_percentage = 100
    sc.render.pixel_aspect_x = sc.render.pixel_aspect_y = 1.0
    sc.render.film_transparent = False
    # (persistent data would keep the BVH between renders, but with the bpy module its
    # second render returns at once without sampling)
    sc.render.use_persistent_data = False
    sc.render.use_compositing = False
    sc.render.use_sequencer = False
    if threads > 0:
        sc.render.threads_mode = "FIXED"
        sc.render.threads = threads
    else:
        sc.render.threads_mode = "AUTO"
    cy.samples = spp
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.use_light_tree = light_tree
    cy.light_sampling_threshold = 0.0
    cy.use_animated_seed = False
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = 0.0
    cy.blur_glossy = 0.0
    cy.caustics_reflective = True
    cy.caustics_refractive = True
    if hasattr(cy, "use_guiding"):
        cy.use_guiding = False
    cy.film_exposure = 1.0
    # Mitsuba's max_depth counts segments: camera → first hit is 1, direct light there 2;
    # Cycles' bounces count scattering events after the first hit
    md = doc["integrator"]["max_depth"]
    b = 1024 if md < 0 else max(md - 2, 0)
    if md == 1:
        note("max_depth 1 (emitters only) is not reproduced: Cycles renders direct light")
    cy.max_bounces = b
    cy.diffuse_bounces = b
    cy.glossy_bounces = b
    cy.transmission_bounces = b
    cy.volume_bounces = 0
    cy.transparent_max_bounces = max(b, 8)
    f = doc["filter"]
    if f["type"] == "box":
        cy.pixel_filter_type = "BOX"
        cy.filter_width = 2.0 * f["radius"]
    elif f["type"] == "gaussian":
        # Cycles tabulates its Gaussian of width w as exp(-2 (6x/3w)²) over |x| < 1.5 w
        # (scene/film.cpp, filter_table): σ = w / 4 (ours stops at 4σ, Cycles at 6σ)
        cy.pixel_filter_type = "GAUSSIAN"
        cy.filter_width = 4.0 * f["stddev"]
        note("Gaussian pixel filter: Cycles' width set for the same σ")
    else:
        cy.pixel_filter_type = "BLACKMAN_HARRIS"
        cy.filter_width = f["radius"]  # Cycles doubles it: support |x| < width
        note("tent pixel filter approximated by Blackman-Harris of the same support")
    if doc["integrator"].get("hide_emitters"):
        note("hide_emitters not reproduced")
    vs = sc.view_settings
    sc.display_settings.display_device = "sRGB"
    vs.view_transform = "Standard"
    vs.look = "None"
    vs.exposure = 0.0
    vs.gamma = 1.0
    im = sc.render.image_settings
    im.file_format = "OPEN_EXR"
    im.color_mode = "RGB"
    im.color_depth = "32"
    im.exr_codec = "ZIP"


def build_scene(export_dir):
    with open(os.path.join(export_dir, "scene.json")) as f:
        doc = json.load(f)
    if doc.get("format") != "manylights-export 1":
        raise SystemExit(f"{export_dir}: not a manylights export (format {doc.get('format')!r})")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    loaded = {}

    def images(name):
        if name not in loaded:
            img = bpy.data.images.load(os.path.join(export_dir, name))
            img.colorspace_settings.name = "Non-Color"  # the EXRs are linear already
            loaded[name] = img
        return loaded[name]

    mats = {}
    for k, mesh in enumerate(doc["meshes"]):
        em = mesh["emission"]
        key = (mesh["material"], json.dumps(em, sort_keys=True))
        if key not in mats:
            mats[key] = make_material(f"m{len(mats)}", doc["materials"][mesh["material"]], em, images)
        pos, nrm, uv, tris = read_ply(os.path.join(export_dir, mesh["file"]))
        me = make_mesh(f"mesh{k}", pos, nrm, uv, tris)
        me.materials.append(mats[key])
        ob = bpy.data.objects.new(f"mesh{k}", me)
        bpy.context.scene.collection.objects.link(ob)
    add_lights(doc, images)
    add_camera(doc)
    return doc


STATS = []


def on_stats(text, *_):
    STATS.append((time.perf_counter(), text))


def render(seed, spp):
    """(seconds of path tracing, seconds of set-up before it) of one render: path tracing
    starts at Cycles' first "Sample 0/N" status, after scene sync, BVH and light tree."""
    sc = bpy.context.scene
    sc.cycles.seed = seed
    sc.cycles.samples = spp
    STATS.clear()
    t = time.perf_counter()
    r = bpy.ops.render.render(write_still=False)
    t1 = time.perf_counter()
    if "FINISHED" not in r:
        raise SystemExit(f"Cycles render returned {r}")
    start = next((ts for ts, s in STATS if "Sample 0/" in s), None)
    if start is None:
        note("no 'Sample 0/N' status from Cycles: times include scene set-up")
        start = t
    return t1 - start, start - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export_dir")
    ap.add_argument("out")
    ap.add_argument("--spp", type=int, required=True)
    ap.add_argument("--light-tree", choices=["on", "off"], default="on")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0)
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    doc = build_scene(a.export_dir)
    configure(doc, a.spp, a.light_tree == "on", a.threads)
    t_build = time.perf_counter() - t0
    bpy.app.handlers.render_stats.append(on_stats)
    runs = [render(a.seed + k, a.spp) for k in range(a.repeats)]
    times = [r[0] for r in runs]
    res = bpy.data.images["Render Result"]
    res.save_render(filepath=os.path.abspath(a.out), scene=bpy.context.scene)
    if not os.path.exists(a.out):
        raise SystemExit(f"Cycles wrote no image to {a.out}")
    print("CYCLES-RESULT " + json.dumps({
        "renderer": f"Blender {bpy.app.version_string} Cycles CPU",
        "light_tree": a.light_tree == "on",
        "spp": a.spp,
        "times": times,
        "setup": [r[1] for r in runs],
        "build": t_build,
        "threads": bpy.context.scene.render.threads,
        "notes": NOTES,
    }), flush=True)


if __name__ == "__main__":
    main()
