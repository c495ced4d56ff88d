//! A closed grey room (pbrt-v4 file) lit by a projection light shining down from the
//! ceiling and a goniometric light hanging in a corner, both reading small EXR images
//! written beside the file.

use glam::Vec3;
use manylights::image::Image;
use std::path::PathBuf;

/// The slide: 8 × 6, a different colour in each pixel, brighter at the top-left.
pub fn slide() -> Image {
    let mut img = Image::new(8, 6);
    for y in 0..6 {
        for x in 0..8 {
            let k = (y * 8 + x) as f32;
            img.set(
                x,
                y,
                Vec3::new(
                    1.0 + (k * 0.37).sin(),
                    0.5 + 0.1 * x as f32,
                    2.0 - 0.3 * y as f32,
                ),
            );
        }
    }
    img.set(0, 0, Vec3::new(9.0, 1.0, 1.0));
    img
}

/// The goniometric diagram: 16 × 16 equal-area, grey values 1 … 4 by quadrant plus a
/// ripple (colour is averaged away as pbrt-v4 does).
pub fn diagram() -> Image {
    let mut img = Image::new(16, 16);
    for y in 0..16 {
        for x in 0..16 {
            let q = (x >= 8) as usize + 2 * (y >= 8) as usize;
            let v = 1.0 + q as f32 + 0.25 * ((x * y) as f32 * 0.5).sin();
            img.set(x, y, Vec3::new(v * 1.5, v, v * 0.5));
        }
    }
    img
}

/// Writes the room and its images into a fresh directory; returns the .pbrt path.
/// `lights` goes inside WorldBegin (`DEFAULT_LIGHTS` for both lights).
pub fn room(tag: &str, res: usize, lights: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ml-profiled-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    slide().write_exr(&dir.join("slide.exr"), &[], &[]).unwrap();
    diagram()
        .write_exr(&dir.join("diagram.exr"), &[], &[])
        .unwrap();
    let text = format!(
        r#"LookAt 0 0 0.95  0 0 -1  0 1 0
Camera "perspective" "float fov" 75
Film "rgb" "integer xresolution" {res} "integer yresolution" {res}
Sampler "halton" "integer pixelsamples" 16
WorldBegin
Material "diffuse" "rgb reflectance" [0.6 0.55 0.5]
Shape "trianglemesh"
  "point3 P" [-1 -1 -1  1 -1 -1  1 1 -1  -1 1 -1  -1 -1 1  1 -1 1  1 1 1  -1 1 1]
  "integer indices" [0 1 2 0 2 3  4 6 5 4 7 6  0 4 5 0 5 1  3 2 6 3 6 7  0 3 7 0 7 4  1 5 6 1 6 2]
{lights}"#
    );
    let p = dir.join("room.pbrt");
    std::fs::write(&p, text).unwrap();
    p
}

pub const DEFAULT_LIGHTS: &str = r#"AttributeBegin
  Translate 0 0.9 -0.2
  Rotate 90 1 0 0
  LightSource "projection" "string filename" "slide.exr" "float fov" 60 "float scale" 1.5
AttributeEnd
AttributeBegin
  Translate -0.5 0.3 -0.4
  Rotate 30 0 0 1
  LightSource "goniometric" "string filename" "diagram.exr" "rgb I" [1 0.8 0.6] "float scale" 0.4
AttributeEnd
"#;
