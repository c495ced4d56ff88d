//! `bvh`: build time, memory and closest-hit / occlusion rays per second of our BVH
//! against Embree 4 (through `embreex`), alternated pass by pass.

use crate::common::{has_module, median, python, repo_root, BenchArgs};
use crate::scenes::bumpy_sphere;
use anyhow::{bail, Context, Result};
use glam::{Vec2, Vec3, Vec3A};
use manylights::geometry::bvh::Blas;
use manylights::sampling::Pcg32;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// Incoherent rays through a mesh's bounds: origins on a sphere around it, directions to
/// random points inside, occlusion distance to that point.
fn random_rays(b: &manylights::math::Bounds3, n: usize) -> Vec<(Vec3, Vec3, f32)> {
    let mut rng = Pcg32::new(42, 0);
    let (c, r) = b.bounding_sphere();
    (0..n)
        .map(|_| {
            let o = c + manylights::sampling::warp::square_to_uniform_sphere(Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            )) * r
                * 1.5;
            let t =
                b.min + (b.max - b.min) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let d = t - o;
            let len = d.length();
            (o, d / len, len)
        })
        .collect()
}

pub fn bench_bvh(args: &BenchArgs, report: &mut String) -> Result<()> {
    let rings = if args.quick { 200 } else { 500 };
    let mesh = bumpy_sphere(Vec3::ZERO, 1.0, rings);
    let nt = mesh.indices.len();
    let mut builds = Vec::new();
    let mut blas = Blas::default();
    for _ in 0..args.repeats {
        let t = Instant::now();
        blas = Blas::build(&[(&mesh, 0)]);
        builds.push(t.elapsed().as_secs_f64());
    }
    let build_s = median(builds);
    let mem = blas.memory_bytes();
    let n_rays = if args.quick { 200_000 } else { 1_000_000 };
    let rays = random_rays(&mesh.bounds(), n_rays);
    let (mut hits, mut occluded) = (0usize, 0usize);
    // one pass of each query over all rays: (closest-hit seconds, occlusion seconds)
    let mut time_ours = || {
        let t = Instant::now();
        hits = 0;
        for (o, d, _) in &rays {
            let mut h = manylights::geometry::Hit::none(f32::INFINITY);
            if blas.intersect(Vec3A::from(*o), Vec3A::from(*d), &mut h, 0) {
                hits += 1;
            }
        }
        let closest = t.elapsed().as_secs_f64();
        let t = Instant::now();
        occluded = 0;
        for (o, d, tmax) in &rays {
            if blas.occluded(Vec3A::from(*o), Vec3A::from(*d), *tmax) {
                occluded += 1;
            }
        }
        (closest, t.elapsed().as_secs_f64())
    };
    // With Embree, rounds alternate one pass of ours with one of Embree's, and each ratio
    // is the median of the rounds' ratios: this machine's speed drifts by 10-20% within
    // minutes, which separate batches of runs turned into ratios anywhere from 0.7 to 1.1.
    let py = python(args);
    let mut embree = match has_module(&py, "embreex") {
        Err(why) => {
            eprintln!("skipping Embree: {why}");
            None
        }
        Ok(()) => match EmbreeRays::start(&py, &args.out, &mesh, &rays) {
            Ok(e) => Some(e),
            Err(why) => {
                eprintln!("skipping Embree: {why:#}");
                None
            }
        },
    };
    let passes = if embree.is_some() {
        2 * args.repeats.max(1)
    } else {
        args.repeats.max(1)
    };
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    for _ in 0..passes {
        ours.push(time_ours());
        if let Some(e) = &mut embree {
            match e.round() {
                Ok(t) => theirs.push(t),
                Err(why) => {
                    eprintln!("skipping Embree: {why:#}");
                    embree = None;
                    theirs.clear();
                }
            }
        }
    }
    let info = embree.map(EmbreeRays::finish);
    let mut s = format!(
        "## BVH\n\nDisplaced sphere, {nt} triangles; {n_rays} incoherent rays, one thread; {}.\n\n\
         | | manylights (obvhs-built CWBVH, our walk and node test, huge pages and prefetching past the LLC) | Embree 4 (embreex) | ours ÷ Embree |\n|---|---|---|---|\n",
        if theirs.is_empty() {
            format!("median of {} passes", ours.len())
        } else {
            format!(
                "{} rounds, each one pass of ours then one of Embree's; rays/s are medians over the rounds, and each ratio the median of the rounds' ratios",
                ours.len()
            )
        }
    );
    let rate = |t: f64| n_rays as f64 / t;
    let ours_c = rate(median(ours.iter().map(|t| t.0).collect()));
    let ours_o = rate(median(ours.iter().map(|t| t.1).collect()));
    let their = |f: fn(&(f64, f64)) -> f64| {
        (!theirs.is_empty()).then(|| rate(median(theirs.iter().map(f).collect())))
    };
    let their_c = their(|t| t.0);
    let their_o = their(|t| t.1);
    // per round: ours ÷ theirs in rays/s is their seconds ÷ ours
    let ratio = |f: fn(&(f64, f64)) -> f64| {
        if theirs.is_empty() {
            return "–".to_string();
        }
        let r = ours.iter().zip(&theirs).map(|(a, b)| f(b) / f(a)).collect();
        format!("{:.2}", median(r))
    };
    let mrays = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:.2}", v / 1e6));
    s += &format!(
        "| build (s, {} threads) | {:.3} | {} (its own threads) | – |\n",
        rayon::current_num_threads(),
        build_s,
        info.as_ref()
            .map_or("–".into(), |i| format!("{:.3}", i.build_s))
    );
    s += &format!(
        "| memory per triangle (bytes, BVH + triangles) | {:.1} | – | – |\n",
        mem as f64 / nt as f64
    );
    s += &format!(
        "| closest-hit rays/s (M) | {:.2} | {} | {} |\n",
        ours_c / 1e6,
        mrays(their_c),
        ratio(|t| t.0)
    );
    s += &format!(
        "| occlusion rays/s (M) | {:.2} | {} | {} |\n",
        ours_o / 1e6,
        mrays(their_o),
        ratio(|t| t.1)
    );
    s += &format!(
        "\nHits: ours {hits} closest / {occluded} occluded; Embree {} / {}.\n",
        info.as_ref().map_or("–".into(), |i| i.hits.to_string()),
        info.as_ref().map_or("–".into(), |i| i.occluded.to_string())
    );
    crate::common::emit(&s);
    report.push_str(&s);
    Ok(())
}

/// Embree 4 through `tools/bench/embree_rays.py`, kept running so that its passes can
/// alternate with ours: it builds the scene, then times one pass of each query per
/// `round` line on its standard input.
struct EmbreeRays {
    child: std::process::Child,
    input: std::process::ChildStdin,
    output: std::io::BufReader<std::process::ChildStdout>,
    info: EmbreeInfo,
}

struct EmbreeInfo {
    build_s: f64,
    hits: u64,
    occluded: u64,
}

impl EmbreeRays {
    fn start(
        py: &str,
        out: &Path,
        mesh: &manylights::geometry::Mesh,
        rays: &[(Vec3, Vec3, f32)],
    ) -> Result<EmbreeRays> {
        use std::process::Stdio;
        std::fs::create_dir_all(out)?;
        let file = out.join("bvh-rays.bin");
        let mut buf = Vec::new();
        for v in [mesh.positions.len(), mesh.indices.len(), rays.len()] {
            buf.extend((v as u64).to_le_bytes());
        }
        for p in &mesh.positions {
            for c in p.to_array() {
                buf.extend(c.to_le_bytes());
            }
        }
        for t in &mesh.indices {
            for i in t {
                buf.extend(i.to_le_bytes());
            }
        }
        for c in rays.iter().flat_map(|r| r.0.to_array()) {
            buf.extend(c.to_le_bytes());
        }
        for c in rays.iter().flat_map(|r| r.1.to_array()) {
            buf.extend(c.to_le_bytes());
        }
        for (_, _, t) in rays {
            buf.extend(t.to_le_bytes());
        }
        std::fs::write(&file, buf)?;
        let mut child = Command::new(py)
            .arg(repo_root().join("tools/bench/embree_rays.py"))
            .arg(&file)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()?;
        let input = child.stdin.take().context("embree_rays.py: no stdin")?;
        let output =
            std::io::BufReader::new(child.stdout.take().context("embree_rays.py: no stdout")?);
        let mut e = EmbreeRays {
            child,
            input,
            output,
            info: EmbreeInfo {
                build_s: 0.0,
                hits: 0,
                occluded: 0,
            },
        };
        // the first line: the build, once the file is read
        let j = e.line();
        let _ = std::fs::remove_file(&file);
        let j = j?;
        e.info.build_s = j["build_s"]
            .as_f64()
            .context("embree_rays.py: no build_s")?;
        Ok(e)
    }

    /// The next JSON line of the script's output.
    fn line(&mut self) -> Result<serde_json::Value> {
        use std::io::BufRead;
        let mut l = String::new();
        loop {
            l.clear();
            if self.output.read_line(&mut l)? == 0 {
                bail!("embree_rays.py ended early (its error is above)");
            }
            if l.starts_with('{') {
                return Ok(serde_json::from_str(&l)?);
            }
        }
    }

    /// One pass of each query: (closest-hit seconds, occlusion seconds).
    fn round(&mut self) -> Result<(f64, f64)> {
        use std::io::Write;
        writeln!(self.input, "round")?;
        self.input.flush()?;
        let j = self.line()?;
        self.info.hits = j["hit_count"].as_u64().unwrap_or(0);
        self.info.occluded = j["occluded_count"].as_u64().unwrap_or(0);
        let f = |k: &str| {
            j[k].as_f64()
                .with_context(|| format!("embree_rays.py: no {k}"))
        };
        Ok((f("closest_s")?, f("occluded_s")?))
    }

    fn finish(self) -> EmbreeInfo {
        let EmbreeRays {
            mut child,
            input,
            info,
            ..
        } = self;
        drop(input);
        let _ = child.wait();
        info
    }
}
