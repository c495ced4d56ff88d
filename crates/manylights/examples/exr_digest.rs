//! Prints a digest of every channel's samples in each EXR given (header attributes such as
//! the render time are left out), and the relMSE of its RGB against the first file's: the
//! before/after check of refactors (`tools/identity.sh`).
//!
//! `cargo run --release --example exr_digest -- A.exr B.exr …`

use exr::prelude::*;
use std::hash::Hasher;

fn channels(path: &str) -> std::result::Result<Vec<(String, Vec<f32>)>, String> {
    let img = read_all_flat_layers_from_file(path).map_err(|e| format!("{path}: {e}"))?;
    let mut out = Vec::new();
    for layer in &img.layer_data {
        for ch in &layer.channel_data.list {
            let v: Vec<f32> = ch.sample_data.values_as_f32().collect();
            out.push((ch.name.to_string(), v));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

fn digest(chs: &[(String, Vec<f32>)]) -> u64 {
    // FNV-1a over names and sample bits: stable across runs and platforms
    let mut h = FnvHasher(0xcbf29ce484222325);
    for (name, v) in chs {
        h.write(name.as_bytes());
        for x in v {
            h.write(&x.to_bits().to_le_bytes());
        }
    }
    h.finish()
}

struct FnvHasher(u64);
impl Hasher for FnvHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= *b as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }
}

fn get<'a>(c: &'a [(String, Vec<f32>)], n: &str) -> Option<&'a Vec<f32>> {
    c.iter().find(|x| x.0 == n).map(|x| &x.1)
}

/// The RGB of a file's channels as pixels.
fn rgb(c: &[(String, Vec<f32>)]) -> Option<Vec<manylights::math::Rgb>> {
    let (r, g, b) = (get(c, "R")?, get(c, "G")?, get(c, "B")?);
    Some(
        r.iter()
            .zip(g)
            .zip(b)
            .map(|((&r, &g), &b)| glam::Vec3::new(r, g, b))
            .collect(),
    )
}

fn rel_mse(a: &[(String, Vec<f32>)], b: &[(String, Vec<f32>)]) -> Option<f64> {
    let (x, y) = (rgb(a)?, rgb(b)?);
    (x.len() == y.len()).then(|| manylights::image::rel_mse_where(&x, &y, |_| true))
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let mut first: Option<Vec<(String, Vec<f32>)>> = None;
    for f in &files {
        match channels(f) {
            Ok(chs) => {
                let names: Vec<&str> = chs.iter().map(|c| c.0.as_str()).collect();
                let rel = first.as_ref().and_then(|a| rel_mse(&chs, a));
                println!(
                    "{:016x}  {}  [{}]{}",
                    digest(&chs),
                    f,
                    names.join(","),
                    rel.map(|r| format!("  relMSE vs first {r:.3e}"))
                        .unwrap_or_default()
                );
                first.get_or_insert(chs);
            }
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    }
}
