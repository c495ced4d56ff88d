//! A grey room (Mitsuba 3 file) lit by IES fixtures: a downlight hanging from the ceiling
//! (type C, bilateral, brighter along its 0° plane) and a wall washer aimed at a wall
//! (a spot whose beam is the file's), both reading `.ies` files written beside the scene.

use std::path::PathBuf;

/// The synthetic fixtures' intensity (candela) at type C angles (degrees): peak · f(V) ·
/// (1 + 0.5 sin V cos 2H), brighter along the 0–180° plane, the same in every plane at the
/// nadir.
pub fn model(peak: f32, falloff: impl Fn(f32) -> f32, h: f32, v: f32) -> f32 {
    peak * falloff(v) * (1.0 + 0.5 * v.to_radians().sin() * (2.0 * h.to_radians()).cos())
}

/// A type C file over vertical angles `v` and horizontal `planes` (degrees) sampling
/// `intensity(H, V)`.
pub fn type_c_file(v: &[f32], planes: &[f32], intensity: impl Fn(f32, f32) -> f32) -> String {
    let mut candela = String::new();
    for &h in planes {
        for &a in v {
            candela += &format!("{:.4} ", intensity(h, a));
        }
        candela.push('\n');
    }
    let list = |a: &[f32]| {
        a.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    format!(
        "IESNA:LM-63-2002\n[TEST] manylights test fixture\n[LUMINAIRE] synthetic\nTILT=NONE\n\
         1 -1 1 {} {} 1 2 0.2 0.2 0\n1 1 30\n{}\n{}\n{candela}",
        v.len(),
        planes.len(),
        list(v),
        list(planes)
    )
}

/// A bilateral (0–180°) file of `v` vertical angles over planes 0°, 45° … 180° sampling
/// [`model`].
pub fn type_c(peak: f32, v: &[f32], falloff: impl Fn(f32) -> f32) -> String {
    type_c_file(v, &[0.0, 45.0, 90.0, 135.0, 180.0], |h, a| {
        model(peak, &falloff, h, a)
    })
}

pub const DOWN_PEAK: f32 = 40.0;
pub const WASHER_PEAK: f32 = 60.0;

/// The downlight's falloff: cos^1.5 over the lower hemisphere.
pub fn down_falloff(v: f32) -> f32 {
    v.to_radians().cos().max(0.0).powf(1.5)
}

/// The downlight, 5° steps.
pub fn downlight() -> String {
    let v: Vec<f32> = (0..=18).map(|k| k as f32 * 5.0).collect();
    type_c(DOWN_PEAK, &v, down_falloff)
}

/// The wall washer's falloff: flat to 25°, out by 35°.
pub fn washer_falloff(v: f32) -> f32 {
    if v <= 25.0 {
        1.0
    } else if v < 35.0 {
        (35.0 - v) / 10.0
    } else {
        0.0
    }
}

/// The wall washer, sampled where its falloff bends.
pub fn washer() -> String {
    type_c(
        WASHER_PEAK,
        &[0.0, 10.0, 25.0, 35.0, 90.0, 180.0],
        washer_falloff,
    )
}

/// The handedness fixture (type C, no symmetry: planes 0°, 45° … 315°, the circle closed
/// by the file's wrap): 30 · cos V · (1 + 0.5 sin V sin H), brightest in the 90° plane,
/// darkest in the 270° one.
pub fn asym_model(h: f32, v: f32) -> f32 {
    let (h, v) = (h.to_radians(), v.to_radians());
    30.0 * v.cos().max(0.0) * (1.0 + 0.5 * v.sin() * h.sin())
}

pub fn asym() -> String {
    let v: Vec<f32> = (0..=18).map(|k| k as f32 * 5.0).collect();
    let planes: Vec<f32> = (0..8).map(|k| k as f32 * 45.0).collect();
    type_c_file(&v, &planes, asym_model)
}

/// Writes the room (`lights` inside the scene) and both IES files; returns the scene path.
pub fn room(tag: &str, res: usize, spp: u32, lights: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ml-ies-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("down.ies"), downlight()).unwrap();
    std::fs::write(dir.join("washer.ies"), washer()).unwrap();
    std::fs::write(dir.join("asym.ies"), asym()).unwrap();
    let text = format!(
        r#"<scene version="3.0.0">
<sensor type="perspective"><float name="fov" value="70"/>
  <transform name="to_world"><lookat origin="0, 1, 2.9" target="0, 1, 0" up="0, 1, 0"/></transform>
  <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>
  <film type="hdrfilm"><integer name="width" value="{res}"/><integer name="height" value="{res}"/></film>
</sensor>
<bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
{floor}{ceiling}{back}{left}{right}
{lights}
</scene>"#,
        floor = super::grey_wall(r#"<rotate x="1" angle="-90"/>"#),
        ceiling = super::grey_wall(r#"<rotate x="1" angle="90"/><translate y="2"/>"#),
        back = super::grey_wall(r#"<translate y="1" z="-1"/>"#),
        left = super::grey_wall(r#"<rotate y="1" angle="90"/><translate x="-1" y="1"/>"#),
        right = super::grey_wall(r#"<rotate y="1" angle="-90"/><translate x="1" y="1"/>"#),
    );
    let p = dir.join("room.xml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The downlight 1.8 m up (its axis, local +z, turned to −y; 0° plane along x) and the
/// washer in a corner aimed at the back wall.
pub const DEFAULT_LIGHTS: &str = r#"<emitter type="point"><string name="filename" value="down.ies"/>
  <transform name="to_world"><lookat origin="0.2, 1.8, 0" target="0.2, 0, 0" up="0, 0, 1"/></transform></emitter>
<emitter type="spot"><string name="filename" value="washer.ies"/><rgb name="intensity" value="1, 0.8, 0.6"/>
  <transform name="to_world"><lookat origin="-0.8, 1.9, 0.8" target="-0.3, 0.8, -1" up="0, 1, 0"/></transform></emitter>"#;
