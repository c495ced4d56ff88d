"""Prints Mitsuba 3's BSDF values (eval = f·cos) for fixed direction pairs, to pin our
models to Mitsuba's exactly. Run with a Python that has `mitsuba==3.9.1`:
    python tools/mitsuba_bsdf_values.py
The numbers are pasted into crates/manylights/src/material/mitsuba_values.rs."""
import math
import mitsuba as mi

mi.set_variant("scalar_rgb")

BSDFS = {
    "roughplastic_ggx_015": {"type": "roughplastic", "distribution": "ggx", "alpha": 0.15,
                              "int_ior": 1.5, "ext_ior": 1.0,
                              "diffuse_reflectance": {"type": "rgb", "value": [0.885809, 0.698859, 0.666422]},
                              "nonlinear": False},
    "roughplastic_beckmann_04_nl": {"type": "roughplastic", "distribution": "beckmann", "alpha": 0.4,
                                     "int_ior": 1.5, "ext_ior": 1.0,
                                     "diffuse_reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]},
                                     "nonlinear": True},
    "roughconductor_al_01": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.1,
                             "eta": {"type": "rgb", "value": [1.6575, 0.880405, 0.521244]},
                             "k": {"type": "rgb", "value": [9.22381, 6.2695, 4.837]}},
    "plastic": {"type": "plastic", "int_ior": 1.5, "ext_ior": 1.0,
                "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.3, 0.9]}},
    "roughdielectric_ggx_03": {"type": "roughdielectric", "distribution": "ggx", "alpha": 0.3,
                               "int_ior": 1.5, "ext_ior": 1.0},
}

def d(theta_deg, phi_deg):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]

PAIRS = [((0, 0), (0, 0)), ((30, 0), (30, 180)), ((60, 10), (45, 200)), ((80, 0), (20, 90)),
         ((10, 0), (75, 180)), ((45, 0), (150, 180)), ((20, 30), (170, 220))]

for name, desc in BSDFS.items():
    b = mi.load_dict(desc)
    print(f"// {name}")
    for (a, c) in PAIRS:
        wo, wi = d(*a), d(*c)   # wo: towards viewer (Mitsuba si.wi); wi: towards light
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(wo)
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        si.n = mi.Normal3f(0, 0, 1)
        ctx = mi.BSDFContext()
        v = b.eval(ctx, si, mi.Vector3f(wi))
        p = b.pdf(ctx, si, mi.Vector3f(wi))
        print(f"(({a[0]}.0, {a[1]}.0), ({c[0]}.0, {c[1]}.0), [{v[0]:.7e}, {v[1]:.7e}, {v[2]:.7e}], {p:.7e}),")
