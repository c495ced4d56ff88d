//! The conformance suite's feature scenes (scenes/conformance/*.xml, one material, emitter
//! or shape type each; written by tools/conformance/make_scenes.py) against Mitsuba 3's
//! renders of them (scenes/conformance/ref/, tools/conformance/references.py): each image's
//! mean within 2% per channel of Mitsuba's, and its relMSE against Mitsuba's within 2× of
//! the two renders' own noise (ours from one half of the samples against the other,
//! Mitsuba's recorded in ref/refs.json the same way). A scene whose difference has a
//! known, measured reason is listed in `KNOWN` with it and the bounds it must stay within.

mod common;
use common::*;
use manylights::image::{compare, rel_mse_where, Image};
use std::path::Path;

const SPP: u32 = 256;

/// Scenes with a known, measured difference from Mitsuba 3: name, reason, the largest
/// per-channel mean deviation allowed and the largest relMSE over its bound.
const KNOWN: &[(&str, &str, f64, f64)] = &[(
    "normalmap",
    "Mitsuba's normalmap drops light directions below the unperturbed shading normal (a \
     light-leak guard); we evaluate in the perturbed frame alone, as pbrt-v4 and Cycles do: \
     0.5-0.6% brighter on a strongly bumped card",
    0.01,
    1.5,
)];

/// Mitsuba's own noise per reference, from refs.json (`"noise_rel_mse": x` after the file's
/// name), without a JSON parser.
fn reference_noise(name: &str) -> f64 {
    let text = std::fs::read_to_string(repo().join("scenes/conformance/ref/refs.json"))
        .expect("refs.json");
    let at = text
        .find(&format!("\"{name}.exr\""))
        .unwrap_or_else(|| panic!("{name} missing from refs.json"));
    let rest = &text[at..];
    let key = "\"noise_rel_mse\":";
    let v = &rest[rest.find(key).expect("noise") + key.len()..];
    let end = v.find([',', '\n', '}']).unwrap();
    v[..end].trim().parse().expect("a number")
}

struct Row {
    name: String,
    mean_ratio: [f64; 3],
    rel_mse: f64,
    bound: f64,
    warnings: usize,
    /// Samples that came back NaN or infinite (dropped by the film): none allowed.
    bad_samples: u64,
}

fn check(xml: &Path) -> Row {
    let name = xml.file_stem().unwrap().to_string_lossy().to_string();
    let s = load(&format!("scenes/conformance/{name}.xml"));
    compare_with(&name, &s, &name)
}

/// Our path tracer on `s` against Mitsuba's reference `reference`.exr.
fn compare_with(name: &str, s: &manylights::scene::Scene, reference: &str) -> Row {
    let a = path_trace(s, SPP / 2, 1);
    let b = path_trace(s, SPP / 2, 2);
    let mut ours = Image::new(a.rgb.width, a.rgb.height);
    for (o, (x, y)) in ours
        .pixels
        .iter_mut()
        .zip(a.rgb.pixels.iter().zip(&b.rgb.pixels))
    {
        *o = (*x + *y) * 0.5;
    }
    // half against half is 4× the variance of their mean
    let our_noise = rel_mse_where(&a.rgb.pixels, &b.rgb.pixels, |_| true) / 4.0;
    let r = common::reference(&format!("scenes/conformance/ref/{reference}.exr"));
    let st = compare(&ours, &r).unwrap();
    Row {
        name: name.to_string(),
        mean_ratio: st.mean_ratio,
        rel_mse: st.rel_mse,
        bound: 2.0 * (our_noise + reference_noise(reference)),
        warnings: s.warnings.len(),
        bad_samples: a.stats.bad_samples + b.stats.bad_samples,
    }
}

#[test]
fn feature_scenes_match_mitsuba() {
    let dir = repo().join("scenes/conformance");
    let mut scenes: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 20, "{} scenes", scenes.len());
    let mut failures = Vec::new();
    eprintln!("scene                  mean ratio (R, G, B)     relMSE    bound  warnings");
    // and the public ones: Bitterli's Cornell box in Mitsuba 3 and pbrt-v4 format, both
    // against Mitsuba 3's render of the Mitsuba file (at 64 × 64)
    let public = [
        (
            "bitterli_cornell_mitsuba",
            "scenes/bitterli-cornell/scene_v3.xml",
        ),
        (
            "bitterli_cornell_pbrt",
            "scenes/bitterli-cornell/scene-v4.pbrt",
        ),
    ];
    let rows = scenes
        .iter()
        .map(|xml| check(xml))
        .chain(
            public
                .iter()
                .map(|(name, rel)| compare_with(name, &load_at(rel, 64, 64), "bitterli_cornell")),
        )
        // the Veach-style MIS plates in pbrt-v4 against Mitsuba's render of their twin
        .chain(std::iter::once(compare_with(
            "veach_mis_pbrt",
            &load("scenes/conformance/pbrt/veach_mis.pbrt"),
            "veach_mis",
        )));
    for row in rows {
        let dev = row
            .mean_ratio
            .iter()
            .map(|c| (c - 1.0).abs())
            .fold(0.0, f64::max);
        let ok = dev <= 0.02 && row.rel_mse <= row.bound && row.bad_samples == 0;
        eprintln!(
            "{:<22} {:.3} {:.3} {:.3}  {:>9.2e} {:>8.2e} {:>3}  {}{}",
            row.name,
            row.mean_ratio[0],
            row.mean_ratio[1],
            row.mean_ratio[2],
            row.rel_mse,
            row.bound,
            row.warnings,
            if ok { "ok" } else { "DIFFERS" },
            if row.bad_samples > 0 {
                format!(" ({} bad samples)", row.bad_samples)
            } else {
                String::new()
            }
        );
        match KNOWN.iter().find(|k| k.0 == row.name) {
            Some((_, reason, max_dev, max_over)) => {
                assert!(
                    dev <= *max_dev && row.rel_mse <= max_over * row.bound,
                    "{}: mean off by {dev:.3}, relMSE {:.2e} (bound {:.2e}): more than \
                     the known difference ({reason})",
                    row.name,
                    row.rel_mse,
                    row.bound
                );
            }
            None if !ok => failures.push(row.name.clone()),
            None => {}
        }
    }
    assert!(failures.is_empty(), "differ from Mitsuba 3: {failures:?}");
}
