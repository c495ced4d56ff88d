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
