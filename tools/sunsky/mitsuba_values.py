"""Writes Mitsuba 3's `sunsky` values (scalar_rgb) that our sun and sky must reproduce:
crates/manylights/src/light/sunsky/mitsuba_values.rs. Run with a Python that has
`mitsuba==3.9.1`:  python tools/sunsky/mitsuba_values.py"""
import math
import os

import mitsuba as mi

mi.set_variant("scalar_rgb")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = os.path.join(ROOT, "crates", "manylights", "src", "light", "sunsky", "mitsuba_values.rs")


def elev(deg, az_deg=30.0):
    e, a = math.radians(deg), math.radians(az_deg)
    return [math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)]


CASES = [
    ("default_direction", {"sun_direction": [0.3, 0.2, 0.6]}),
    ("clear_low_sun", {"sun_direction": elev(10.0), "turbidity": 1.5, "albedo": 0.1}),
    ("hazy_coloured_ground", {"sun_direction": elev(60.0, -100.0), "turbidity": 7.3,
                              "albedo": {"type": "rgb", "value": [0.2, 0.5, 0.8]}}),
    ("sun_near_horizon", {"sun_direction": elev(1.0, 170.0), "turbidity": 4.0}),
    ("tokyo_default_date", {}),
    ("paris_winter_noon", {"latitude": 48.85, "longitude": 2.35, "timezone": 1.0,
                           "year": 2024, "month": 12, "day": 21, "hour": 12.0, "minute": 30.0}),
    ("big_sun_scaled", {"sun_direction": elev(35.0, 80.0), "sun_aperture": 2.0,
                        "sun_scale": 0.5, "sky_scale": 2.0}),
]

# view directions: zenith, near the horizon, around the sun and away from it
VIEWS = [(89.9, 0.0), (1.2, 0.0), (1.2, 180.0), (5.0, 45.0), (20.0, 120.0), (30.0, -60.0),
         (45.0, 200.0), (60.0, 10.0), (75.0, 300.0), (10.0, 31.0)]


def radiance(em, d):
    si = mi.SurfaceInteraction3f()
    si.wi = -mi.Vector3f(d)
    return list(em.eval(si))


def near_sun(sun, deg):
    """A direction `deg` away from the sun, towards the zenith."""
    n = math.sqrt(sum(x * x for x in sun))
    s = [x / n for x in sun]
    t = [-s[2] * s[0], -s[2] * s[1], 1.0 - s[2] * s[2]]
    m = math.sqrt(sum(x * x for x in t))
    a = math.radians(deg)
    return [s[i] * math.cos(a) + t[i] / m * math.sin(a) for i in range(3)]


def main():
    lines = ["//! Mitsuba 3.9.1's `sunsky` (scalar_rgb), written by `tools/sunsky/mitsuba_values.py`:",
             "//! per case its parameters, the sun direction it used, sky radiance (sun off) at view",
             "//! directions and the sun's radiance at its centre (sky off).",
             "#![allow(clippy::approx_constant, clippy::type_complexity)]", "",
             "pub struct Case {", "    pub name: &'static str,",
             "    pub turbidity: f32,", "    pub albedo: [f32; 3],", "    pub sun_scale: f32,",
             "    pub sky_scale: f32,", "    pub sun_aperture_deg: f32,",
             "    /// (latitude, longitude, timezone, year, month, day, hour, minute) when given",
             "    pub when: Option<(f64, f64, f64, i32, i32, i32, f64, f64)>,",
             "    pub sun: [f32; 3],", "    pub sky: &'static [([f32; 3], [f32; 3])],",
             "    pub sun_radiance: [f32; 3],", "}", "", "pub const CASES: &[Case] = &["]
    for name, p in CASES:
        base = {"type": "sunsky", **p}
        em = mi.load_dict(base)
        params = mi.traverse(em)
        sun = list(params["sun_direction"])
        sky_only = mi.load_dict({**base, "sun_scale": 0.0})
        views = [elev(e, a) for e, a in VIEWS] + [near_sun(sun, 1.0), near_sun(sun, 5.0)]
        sky = [(v, radiance(sky_only, v)) for v in views]
        sun_only = mi.load_dict({**base, "sky_scale": 0.0})
        sun_rad = radiance(sun_only, sun)
        alb = p.get("albedo", 0.3)
        alb = alb["value"] if isinstance(alb, dict) else [alb] * 3
        when = "None"
        if "latitude" in p or not p:
            q = {"latitude": 35.6894, "longitude": 139.6917, "timezone": 9.0, "year": 2010,
                 "month": 7, "day": 10, "hour": 15.0, "minute": 0.0, **p}
            when = "Some(({latitude!r}, {longitude!r}, {timezone!r}, {year}, {month}, {day}, {hour!r}, {minute!r}))".format(**q)
        f = lambda v: "[" + ", ".join(f"{x:.7e}" for x in v) + "]"
        lines.append("    Case {")
        lines.append(f"        name: {name!r},".replace("'", '"'))
        lines.append(f"        turbidity: {float(p.get('turbidity', 3.0))!r},")
        lines.append(f"        albedo: {f(alb)},")
        lines.append(f"        sun_scale: {float(p.get('sun_scale', 1.0))!r},")
        lines.append(f"        sky_scale: {float(p.get('sky_scale', 1.0))!r},")
        lines.append(f"        sun_aperture_deg: {float(p.get('sun_aperture', 0.5358))!r},")
        lines.append(f"        when: {when},")
        lines.append(f"        sun: {f(sun)},")
        lines.append("        sky: &[")
        for v, r in sky:
            lines.append(f"            ({f(v)}, {f(r)}),")
        lines.append("        ],")
        lines.append(f"        sun_radiance: {f(sun_rad)},")
        lines.append("    },")
    lines.append("];")
    with open(OUT, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("wrote", OUT)


if __name__ == "__main__":
    main()
