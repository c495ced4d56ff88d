//! The report's quick suite as a regression test: every scene of the suite with every
//! integrator at a small budget, through the `manylights` binary, judged by `manylights
//! compare` against the reference. Fails on a crash, a NaN, or an error past the tolerance
//! stored in `tools/report/tolerances.json` — never on a timing. Renders are deterministic
//! for a seed, so the stored figures are exact on a given build; tolerances are 1.5× them.
//!
//! After an intended change of quality, re-record with
//! `MANYLIGHTS_RECORD_TOLERANCES=1 cargo test --release -p manylights-cli --test suite`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_manylights"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> String {
    let o = Command::new(bin())
        .args(args)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "manylights {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn rel_mse(img: &Path, reference: &Path) -> f64 {
    let out = run(&[
        "compare",
        img.to_str().unwrap(),
        reference.to_str().unwrap(),
    ]);
    let v: f64 = out
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN);
    assert!(v.is_finite(), "relMSE of {} is {v}: {out}", img.display());
    v
}

/// (integrator arguments) at the quick budget.
fn methods() -> Vec<(&'static str, Vec<&'static str>)> {
    // instant radiosity at one budget, with one option or none
    let ir = |extra: &[&'static str]| {
        let mut a = vec!["--integrator", "ir", "--vpls", "500", "--passes", "2"];
        a.extend_from_slice(extra);
        a
    };
    vec![
        ("path", vec!["--integrator", "path", "--spp", "16"]),
        (
            "lightcuts",
            vec!["--integrator", "lightcuts", "--vpls", "2000", "--spp", "1"],
        ),
        (
            // the cut its tolerance was measured with (slc's default is 64 clusters since)
            "slc",
            vec![
                "--integrator",
                "slc",
                "--vpls",
                "2000",
                "--spp",
                "1",
                "--max-cut",
                "1000",
            ],
        ),
        (
            "mdlc",
            vec![
                "--integrator",
                "mdlc",
                "--vpls",
                "2000",
                "--spp",
                "4",
                "--error",
                "0.08",
            ],
        ),
        (
            "mrcs",
            vec!["--integrator", "mrcs", "--vpls", "5000", "--spp", "1"],
        ),
        (
            "lightslice",
            vec!["--integrator", "lightslice", "--vpls", "5000", "--spp", "1"],
        ),
        (
            "visclust",
            vec![
                "--integrator",
                "visclust",
                "--vpls",
                "2000",
                "--columns",
                "200",
            ],
        ),
        (
            "kmeans-vis",
            vec![
                "--integrator",
                "kmeans-vis",
                "--vpls",
                "2000",
                "--columns",
                "200",
            ],
        ),
        ("ir", ir(&[])),
        ("ir+comp", ir(&["--compensate"])),
        ("ir+vsl", ir(&["--vsl"])),
        ("ir+rej", ir(&["--vpl-rejection"])),
    ]
}

#[test]
fn quick_suite_stays_within_its_tolerances() {
    let out = std::env::temp_dir().join(format!("manylights-suite-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let highpoly = manylights_bench::scenes::highpoly_scene(&repo(), &out)
        .unwrap()
        .display()
        .to_string();
    // (name, scene, reference or None: our path tracer at 512 spp, resolution); the bundled
    // 256×256 Mitsuba references are box-downsampled 4× to the test's 64×64
    let scenes: Vec<(&str, String, Option<&str>, &str)> = vec![
        (
            "cbox",
            "scenes/cbox/cbox.xml".into(),
            Some("scenes/cbox/ref/cbox.exr"),
            "64x64",
        ),
        (
            "cbox-glossy",
            "scenes/cbox/cbox-glossy.xml".into(),
            Some("scenes/cbox/ref/cbox-glossy.exr"),
            "64x64",
        ),
        (
            "cbox-manylights",
            "scenes/cbox/cbox-manylights.xml".into(),
            Some("scenes/cbox/ref/cbox-manylights.exr"),
            "64x64",
        ),
        (
            "interior",
            "scenes/interior/interior.xml".into(),
            None,
            "64x48",
        ),
        ("highpoly", highpoly, None, "64x64"),
    ];
    let tol_path = repo().join("tools/report/tolerances.json");
    let record = std::env::var_os("MANYLIGHTS_RECORD_TOLERANCES").is_some();
    let stored: BTreeMap<String, f64> = std::fs::read_to_string(&tol_path)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or_default();
    let mut measured = BTreeMap::new();
    let mut failures = Vec::new();
    for (name, scene, reference, res) in &scenes {
        let reference = match reference {
            Some(r) => {
                let small = out.join(format!("{name}-ref.exr"));
                run(&[
                    "convert",
                    repo().join(r).to_str().unwrap(),
                    small.to_str().unwrap(),
                    "--downsample",
                    "4",
                ]);
                small
            }
            None => {
                let r = out.join(format!("{name}-ref.exr"));
                run(&[
                    "render",
                    scene,
                    "-o",
                    r.to_str().unwrap(),
                    "--res",
                    res,
                    "--spp",
                    "512",
                    "--integrator",
                    "path",
                    "--sampler",
                    "sobol",
                    "-q",
                ]);
                r
            }
        };
        for (m, args) in methods() {
            let img = out.join(format!("{name}-{m}.exr"));
            let mut a = vec![
                "render",
                scene.as_str(),
                "-o",
                img.to_str().unwrap(),
                "--res",
                res,
                // the sampler the tolerances were recorded with, whatever the scene names
                "--sampler",
                "sobol",
                "-q",
            ];
            a.extend(args.iter().copied());
            run(&a);
            let e = rel_mse(&img, &reference);
            let key = format!("{name}/{m}");
            eprintln!("{key}: relMSE {e:.4e}");
            if let Some(&t) = stored.get(&key) {
                if e > t && !record {
                    failures.push(format!("{key}: relMSE {e:.4e} > tolerance {t:.4e}"));
                }
            } else if !record {
                failures.push(format!("{key}: no stored tolerance (record them)"));
            }
            measured.insert(key, e * 1.5);
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    if record {
        std::fs::write(
            &tol_path,
            serde_json::to_string_pretty(&measured).unwrap() + "\n",
        )
        .unwrap();
        eprintln!(
            "recorded {} tolerances in {}",
            measured.len(),
            tol_path.display()
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
