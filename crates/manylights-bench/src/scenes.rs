//! Scenes the benchmarks and the report's suite generate (too large to keep in the repo).

use anyhow::{Context, Result};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// A displaced sphere of about `2·rings²` triangles (a stand-in for a scanned model).
pub fn bumpy_sphere(center: Vec3, radius: f32, rings: u32) -> manylights::geometry::Mesh {
    let mut m = manylights::geometry::shapes::sphere(Vec3::ZERO, 1.0, rings);
    for p in &mut m.positions {
        let d = p.normalize_or_zero();
        let (theta, phi) = (d.z.clamp(-1.0, 1.0).acos(), d.y.atan2(d.x));
        let bump = 1.0
            + 0.04 * (9.0 * theta).sin() * (13.0 * phi).sin()
            + 0.015 * (37.0 * theta + 5.0 * phi).sin();
        *p = center + d * radius * bump;
    }
    m.normals.clear();
    m.compute_smooth_normals();
    m
}

fn write_ply(path: &Path, m: &manylights::geometry::Mesh) -> Result<()> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        m.positions.len(),
        m.indices.len()
    )
    .into_bytes();
    for (p, n) in m.positions.iter().zip(&m.normals) {
        for v in [p.x, p.y, p.z, n.x, n.y, n.z] {
            out.extend(v.to_le_bytes());
        }
    }
    for t in &m.indices {
        out.push(3);
        for i in t {
            out.extend((*i as i32).to_le_bytes());
        }
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

/// The Cornell box with its short box replaced by a ~261k-triangle displaced sphere.
pub fn highpoly_scene(root: &Path, out: &Path) -> Result<PathBuf> {
    let dir = out.join("highpoly");
    std::fs::create_dir_all(&dir)?;
    let ply = dir.join("bumpy-sphere.ply");
    if !ply.exists() {
        write_ply(
            &ply,
            &bumpy_sphere(Vec3::new(0.335, -0.62, 0.38), 0.36, 256),
        )?;
    }
    let cbox = std::fs::read_to_string(root.join("scenes/cbox/cbox.xml"))?;
    let start = cbox
        .find("<shape type=\"cube\" id=\"small-box\">")
        .context("cbox.xml layout changed")?;
    let end = start
        + cbox[start..]
            .find("</shape>")
            .context("cbox.xml layout changed")?
        + "</shape>".len();
    let replacement = "<shape type=\"ply\" id=\"bumpy\"><string name=\"filename\" value=\"bumpy-sphere.ply\"/><ref id=\"white\"/></shape>";
    let xml = format!("{}{}{}", &cbox[..start], replacement, &cbox[end..]);
    let path = dir.join("cbox-highpoly.xml");
    std::fs::write(&path, xml)?;
    Ok(path)
}

/// A 40 m hall (floor, walls, ceiling, 16 pillars) lit by `n` small spherical lamps in a
/// grid under the ceiling, one in 37 blue; their total power is the same whatever `n`, so
/// images of every `n` are alike (the many-fixture case: string lights, a station hall).
/// What lights the hall of [`lamp_hall_xml`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fixture {
    /// Small spherical lamps (one light each).
    Sphere,
    /// IES downlights ([`DOWNLIGHT_IES`], beside the scene as `downlight.ies`), aimed at
    /// the floor.
    Ies,
}

/// A downlight's LM-63-2002 file (type C, rotationally symmetric, 5° steps): a cos^4
/// beam to 60° from the nadir with a little uplight, as recessed downlights are measured.
pub fn downlight_ies() -> String {
    let v: Vec<f32> = (0..=36).map(|k| k as f32 * 5.0).collect();
    let c: Vec<String> = v
        .iter()
        .map(|&a| {
            let d = if a <= 60.0 {
                a.to_radians().cos().powi(4)
            } else if a < 90.0 {
                0.0625 * (90.0 - a) / 30.0
            } else {
                0.02
            };
            format!("{:.2}", 1000.0 * d)
        })
        .collect();
    let list = |a: &[String]| a.join(" ");
    format!(
        "IESNA:LM-63-2002\n[TEST] manylights-bench synthetic downlight\n[LUMINAIRE] recessed \
         downlight\nTILT=NONE\n1 -1 1 {} 1 1 2 0.15 0.15 0\n1 1 20\n{}\n0\n{}\n",
        v.len(),
        list(&v.iter().map(|x| x.to_string()).collect::<Vec<_>>()),
        list(&c)
    )
}

/// The hall's scene file: `n` fixtures of one kind (the same total power) over a 40 m
/// hall, seen at `width` × `height`. With [`Fixture::Ies`] the file needs
/// [`downlight_ies`] beside it as `downlight.ies`.
pub fn lamp_hall_xml(n: usize, width: usize, height: usize, kind: Fixture) -> String {
    let cols = ((n as f64 / 4.0).sqrt().round() as usize).max(1);
    let rows = n.div_ceil(cols);
    let (length, wide, high) = (40.0f32, 10.0f32, 6.0f32);
    let mut x = format!(
        r#"<?xml version="1.0" encoding="utf-8"?>
<!-- a hall lit by {n} fixtures (manylights-bench: scenes::lamp_hall_xml) -->
<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="6"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="60"/>
    <transform name="to_world"><lookat origin="0, 1.7, -19" target="0, 2.5, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{width}"/><integer name="height" value="{height}"/><rfilter type="box"/></film>
  </sensor>
  <bsdf type="diffuse" id="stone"><rgb name="reflectance" value="0.6, 0.58, 0.55"/></bsdf>
  <bsdf type="diffuse" id="wood"><rgb name="reflectance" value="0.45, 0.3, 0.2"/></bsdf>
  <shape type="rectangle"><transform name="to_world"><scale x="{hw}" y="{hl}"/><rotate x="1" angle="-90"/></transform><ref id="wood"/></shape>
  <shape type="rectangle"><transform name="to_world"><scale x="{hw}" y="{hl}"/><rotate x="1" angle="90"/><translate y="{high}"/></transform><ref id="stone"/></shape>
  <shape type="rectangle"><transform name="to_world"><scale x="{hl}" y="{hh}"/><rotate y="1" angle="90"/><translate x="{nhw}" y="{hh}"/></transform><ref id="stone"/></shape>
  <shape type="rectangle"><transform name="to_world"><scale x="{hl}" y="{hh}"/><rotate y="1" angle="-90"/><translate x="{hw}" y="{hh}"/></transform><ref id="stone"/></shape>
  <shape type="rectangle"><transform name="to_world"><scale x="{hw}" y="{hh}"/><rotate y="1" angle="180"/><translate y="{hh}" z="{hl}"/></transform><ref id="stone"/></shape>
"#,
        hw = wide / 2.0,
        hl = length / 2.0,
        hh = high / 2.0,
        nhw = -wide / 2.0,
    );
    for k in 0..8 {
        for px in [-3.0f32, 3.0] {
            let z = -15.0 + k as f32 * 4.3;
            x += &format!(
                "  <shape type=\"cylinder\"><float name=\"radius\" value=\"0.3\"/><point name=\"p0\" x=\"{px}\" y=\"0\" z=\"{z}\"/><point name=\"p1\" x=\"{px}\" y=\"{high}\" z=\"{z}\"/><ref id=\"stone\"/></shape>\n"
            );
        }
    }
    // (lamps shrink where the grid would make them touch: above about 10,000)
    let radius = 0.06f32.min(0.3 * wide / cols as f32);
    let power = 2000.0 / n as f32;
    let l = power / (std::f32::consts::PI * 4.0 * std::f32::consts::PI * radius * radius);
    for i in 0..n {
        let (r, c) = (i / cols, i % cols);
        let px = -wide / 2.0 + (c as f32 + 0.5) * wide / cols as f32;
        let pz = -length / 2.0 + (r as f32 + 0.5) * length / rows as f32;
        let py = high - 0.4 - 0.3 * ((i * 7919) % 5) as f32 / 4.0;
        let col = if i % 37 != 0 {
            [1.0, 0.85, 0.6]
        } else {
            [0.3, 0.5, 1.0]
        };
        x += &match kind {
            Fixture::Sphere => format!(
                "  <shape type=\"sphere\"><point name=\"center\" x=\"{px:.3}\" y=\"{py:.3}\" z=\"{pz:.3}\"/><float name=\"radius\" value=\"{radius}\"/><emitter type=\"area\"><rgb name=\"radiance\" value=\"{:.4}, {:.4}, {:.4}\"/></emitter></shape>\n",
                l * col[0], l * col[1], l * col[2]
            ),
            // the downlight's flux is about 1000 cd × 1.2 sr: scaled to the lamp's power
            Fixture::Ies => format!(
                "  <emitter type=\"spot\"><string name=\"filename\" value=\"downlight.ies\"/><rgb name=\"intensity\" value=\"{:.5}, {:.5}, {:.5}\"/><transform name=\"to_world\"><lookat origin=\"{px:.3}, {py:.3}, {pz:.3}\" target=\"{px:.3}, 0, {pz:.3}\" up=\"0, 0, 1\"/></transform></emitter>\n",
                power / 1200.0 * col[0], power / 1200.0 * col[1], power / 1200.0 * col[2]
            ),
        };
    }
    x + "</scene>\n"
}
