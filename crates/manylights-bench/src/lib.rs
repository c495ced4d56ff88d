//! The benchmarks the issues ask for, each against a baseline measured in the same run on
//! the same machine: `manylights-bench WHICH` (or `manylights bench WHICH`). Timings are
//! medians of repeated runs, alternated between the renderers compared (the machine drifts);
//! Mitsuba 3 and Embree run through Python when it has them (`pip install mitsuba==3.9.1
//! embreex`), and are skipped with the reason otherwise. Every render goes through the
//! library's session API, as a user's would.

mod bvh;
pub mod common;
mod daylight;
mod fixtures;
mod flat;
mod many;
mod matrix;
mod plot;
mod pt;
pub mod scenes;
mod serve;

use anyhow::{bail, Context, Result};
pub use common::BenchArgs;
use common::{mitsuba_python, repo_root};

/// Runs the benchmark `args.which` and writes its report to `args.out`.
pub fn run(args: BenchArgs) -> Result<()> {
    let root = repo_root();
    if !root.join("scenes/cbox/cbox.xml").exists() {
        bail!("run the benchmarks from the repository (they need scenes/cbox)");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut report = format!(
        "# manylights bench\n\n{} · {} · {} cores\n\n",
        chrono_like_now(),
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(
                |c| c.lines().find(|l| l.starts_with("model name")).map(|l| l
                    .split(':')
                    .nth(1)
                    .unwrap_or("")
                    .trim()
                    .to_string())
            )
            .unwrap_or_default(),
        rayon::current_num_threads()
    );
    let equal_time = |report: &mut String| {
        many::bench_equal_time(
            &root,
            args.quick,
            args.scene.as_deref(),
            mitsuba_python(&args).as_deref(),
            &args.out,
            report,
        )
    };
    match args.which.as_str() {
        "pt" => pt::bench_pt(&args, &root, &mut report)?,
        "bvh" => bvh::bench_bvh(&args, &mut report)?,
        "ir" => many::bench_ir(&root, &args.out, args.quick, &mut report)?,
        "lightcuts" => many::bench_lightcuts(&root, &args, &mut report)?,
        "equal-time" => equal_time(&mut report)?,
        "matrix" => matrix::bench_matrix(&root, args.quick, &mut report)?,
        "fixtures" => fixtures::bench_fixtures(&args, &args.out, &mut report)?,
        "flat-cost" => flat::bench_flat_cost(&args, &args.out, &mut report)?,
        "daylight" => daylight::bench_daylight(&root, &args, &mut report)?,
        "serve" => serve::bench_serve(&args, &root, &mut report)?,
        "suite-scenes" => {
            // the generated scenes of the report's suite (too large to keep in the repo)
            let p = scenes::highpoly_scene(&root, &args.out)?;
            common::emit(&format!("{}\n", p.display()));
            return Ok(());
        }
        "all" => {
            bvh::bench_bvh(&args, &mut report)?;
            pt::bench_pt(&args, &root, &mut report)?;
            many::bench_lightcuts(&root, &args, &mut report)?;
            equal_time(&mut report)?;
            many::bench_ir(&root, &args.out, args.quick, &mut report)?;
            matrix::bench_matrix(&root, args.quick, &mut report)?;
            fixtures::bench_fixtures(&args, &args.out, &mut report)?;
            flat::bench_flat_cost(&args, &args.out, &mut report)?;
            daylight::bench_daylight(&root, &args, &mut report)?;
        }
        other => {
            bail!("unknown benchmark '{other}' (pt, bvh, ir, lightcuts, equal-time, matrix, fixtures, flat-cost, daylight, serve, suite-scenes, all)")
        }
    }
    let path = args.out.join(format!("bench-{}.md", args.which));
    manylights::image::atomic_write(&path, |p| {
        std::fs::write(p, &report).map_err(|e| e.to_string())
    })
    .map_err(anyhow::Error::msg)?;
    eprintln!("report written to {}", path.display());
    Ok(())
}

/// Date for the report header (UTC, from the system clock).
fn chrono_like_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let days = (secs / 86400) as i64;
    // civil-from-days (Howard Hinnant)
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    format!("{}-{:02}-{:02}", if m <= 2 { y + 1 } else { y }, m, d)
}
