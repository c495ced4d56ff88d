//! `manylights bench`: the figures the issues ask for, each against a baseline measured in
//! the same run on the same machine. Timings are medians of repeated runs (the machine is
//! noisy); Mitsuba 3 and Embree run through Python when it has them (`pip install
//! mitsuba==3.9.1 embreex`), and are skipped with the reason otherwise.

use anyhow::{bail, Context, Result};
use glam::{Vec2, Vec3, Vec3A};
use manylights::geometry::bvh::Blas;
use manylights::image::{compare, Image};
use manylights::render::{render, RenderSettings};
use manylights::sampling::{Pcg32, SamplerKind};
use manylights::scene::{self, LoadOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Which benchmark: pt (path-tracing throughput vs Mitsuba 3), bvh (build, memory,
    /// rays/s vs Embree), ir (instant radiosity table), lightcuts (scaling table, MDLC),
    /// equal-time (anchor scenes), matrix (MRCS, LightSlice, visibility clustering vs brute
    /// force and lightcuts), suite-scenes (write the report suite's generated scenes to
    /// --out and print their paths), all.
    #[arg(default_value = "all")]
    pub which: String,
    /// Python with `mitsuba` (and `embreex`) for the side-by-side runs
    /// [default: $MANYLIGHTS_PYTHON, else python3].
    #[arg(long)]
    pub python: Option<String>,
    /// Directory for generated scenes, images and the report.
    #[arg(long, default_value = "bench-out")]
    pub out: PathBuf,
    /// Repeats per measurement (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Fewer samples and rays: a smoke run.
    #[arg(long)]
    pub quick: bool,
    /// pt: samples per pixel for every renderer [default: 64, or 16 with --quick].
    #[arg(long)]
    pub spp: Option<u32>,
    /// lightcuts, equal-time: only the scenes whose path contains this (lightcuts: cbox,
    /// interior; equal-time: cbox.xml, manylights); lightcuts then skips the MDLC table.
    #[arg(long)]
    pub scene: Option<String>,
    /// lightcuts: only these virtual-light counts (comma-separated, e.g. 100000); skips
    /// the MDLC table.
    #[arg(long, value_delimiter = ',')]
    pub lights: Option<Vec<usize>>,
}

fn repo_root() -> PathBuf {
    // the scenes live next to the binary's workspace when run from a checkout
    let here = std::env::current_dir().unwrap_or_default();
    for a in here.ancestors() {
        if a.join("scenes/cbox/cbox.xml").exists() {
            return a.to_path_buf();
        }
    }
    here
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

fn python(args: &BenchArgs) -> String {
    args.python
        .clone()
        .or_else(|| std::env::var("MANYLIGHTS_PYTHON").ok())
        .unwrap_or_else(|| "python3".into())
}

/// Whether `py` can import `module`; the reason when not.
fn has_module(py: &str, module: &str) -> std::result::Result<(), String> {
    match Command::new(py)
        .args(["-c", &format!("import {module}")])
        .output()
    {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!(
            "{py} cannot import {module} ({}); install with `pip install {}`",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
                .trim(),
            if module == "mitsuba" {
                "mitsuba==3.9.1 (llvm_ad_rgb also needs libllvm19)"
            } else {
                module
            }
        )),
        Err(e) => Err(format!("cannot run {py}: {e}")),
    }
}

/// The Python to run Mitsuba 3 with, if it has it (else says why not and gives None).
/// Asked once per run (`bench all` needs it twice).
pub(crate) fn mitsuba_python(args: &BenchArgs) -> Option<String> {
    static FOUND: std::sync::OnceLock<Option<String>> = std::sync::OnceLock::new();
    FOUND
        .get_or_init(|| {
            let py = python(args);
            match has_module(&py, "mitsuba") {
                Ok(()) => Some(py),
                Err(why) => {
                    eprintln!("skipping Mitsuba 3: {why}");
                    None
                }
            }
        })
        .clone()
}

/// Renders `scene` with Mitsuba 3's `variant` at `spp`, `repeats` times after a warm-up
/// (JIT variants compile their kernels in it), through `tools/bench/mitsuba_time.py`;
/// writes the last image to `out_img` and returns the median seconds, or why it failed.
pub(crate) fn mitsuba_render(
    py: &str,
    root: &Path,
    scene: &Path,
    variant: &str,
    spp: u32,
    repeats: usize,
    out_img: &Path,
) -> std::result::Result<f64, String> {
    let o = Command::new(py)
        .arg(root.join("tools/bench/mitsuba_time.py"))
        .arg(scene)
        .arg(variant)
        .arg(spp.to_string())
        .arg(repeats.to_string())
        .arg(out_img)
        .output()
        .map_err(|e| format!("cannot run {py}: {e}"))?;
    if !o.status.success() {
        return Err(String::from_utf8_lossy(&o.stderr)
            .lines()
            .last()
            .unwrap_or("failed")
            .to_string());
    }
    let j: serde_json::Value = serde_json::from_slice(
        o.stdout
            .split(|&b| b == b'\n')
            .rfind(|l| l.starts_with(b"{"))
            .unwrap_or(b"{}"),
    )
    .map_err(|e| format!("unreadable timing line: {e}"))?;
    let ts: Vec<f64> = j["times"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v.as_f64())
        .collect();
    if ts.is_empty() {
        return Err("no timings in its output".into());
    }
    Ok(median(ts))
}

/// A displaced sphere of about `2·rings²` triangles (a stand-in for a scanned model).
fn bumpy_sphere(center: Vec3, radius: f32, rings: u32) -> manylights::geometry::Mesh {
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
fn highpoly_scene(root: &Path, out: &Path) -> Result<PathBuf> {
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

struct PtRow {
    scene: String,
    renderer: String,
    seconds: f64,
    samples_per_s: f64,
    rel_mse: Option<f64>,
}

/// How a `bench pt` row names our sampler: the scene's own (the first row) or ours.
fn sampler_label(kind: SamplerKind, scenes: bool) -> String {
    let name = kind.name();
    if scenes {
        format!("{name}, the scene's")
    } else {
        name.to_string()
    }
}

fn bench_pt(args: &BenchArgs, root: &Path, report: &mut String) -> Result<()> {
    let spp: u32 = args.spp.unwrap_or(if args.quick { 16 } else { 64 });
    if spp == 0 {
        bail!("--spp must be at least 1");
    }
    let max_depth = 8;
    let scenes = vec![
        (
            "cbox".to_string(),
            root.join("scenes/cbox/cbox.xml"),
            Some(root.join("scenes/cbox/ref/cbox.exr")),
        ),
        (
            "cbox-highpoly (261k tris)".to_string(),
            highpoly_scene(root, &args.out)?,
            None,
        ),
    ];
    let mts = mitsuba_python(args);
    let mut rows: Vec<PtRow> = Vec::new();
    for (name, path, reference) in &scenes {
        let mut desc = scene::load_desc(path, &LoadOptions::default())?;
        desc.integrator.max_depth = max_depth;
        let s = scene::build::build(desc)?;
        let pixels = (s.camera.width * s.camera.height) as f64;
        let pt = manylights::reference::PathTracer::from_scene(&s);
        // ours with the sampler the scene names (Mitsuba renders with it too), and with
        // our Sobol where that is another
        let mut samplers = vec![s.integrator.sampler.unwrap_or(SamplerKind::Sobol)];
        if samplers[0] != SamplerKind::Sobol {
            samplers.push(SamplerKind::Sobol);
        }
        // Rounds alternate the renderers (ours, then each Mitsuba variant, one render each),
        // so that the machine's drift over minutes — up to 15% here — lands on all of them
        // alike instead of on whichever ran during a slow spell.
        const VARIANTS: [&str; 2] = ["scalar_rgb", "llvm_ad_rgb"];
        let mut times = vec![Vec::new(); samplers.len()];
        let mut imgs = vec![None; samplers.len()];
        let mut mts_times: [Vec<f64>; VARIANTS.len()] = Default::default();
        let mut mts_skip: [Option<String>; VARIANTS.len()] = Default::default();
        let mts_img = |variant: &str| {
            args.out.join(format!(
                "mitsuba-{variant}-{}.exr",
                path.file_stem().unwrap().to_string_lossy()
            ))
        };
        for k in 0..args.repeats {
            for (j, &sampler) in samplers.iter().enumerate() {
                let st = RenderSettings {
                    spp,
                    seed: k as u64,
                    sampler,
                    ..Default::default()
                };
                let r = render(&s, &pt, &st, &|_, _| {}, &AtomicBool::new(false))?;
                times[j].push(r.seconds);
                imgs[j] = Some(r.image);
            }
            let Some(py) = &mts else { continue };
            for (v, variant) in VARIANTS.iter().enumerate() {
                if mts_skip[v].is_some() {
                    continue;
                }
                match mitsuba_render(py, root, path, variant, spp, 1, &mts_img(variant)) {
                    Ok(t) => mts_times[v].push(t),
                    Err(why) => mts_skip[v] = Some(why),
                }
            }
        }
        let refimg = reference
            .as_ref()
            .map(|r| Image::read(r, false))
            .transpose()?;
        let err = |i: &Image| {
            refimg
                .as_ref()
                .and_then(|r| compare(i, r).ok())
                .map(|e| e.rel_mse)
        };
        for (j, sampler) in samplers.iter().enumerate() {
            let t = median(std::mem::take(&mut times[j]));
            rows.push(PtRow {
                scene: name.clone(),
                renderer: format!(
                    "manylights ({})",
                    sampler_label(*sampler, j == 0 && s.integrator.sampler.is_some())
                ),
                seconds: t,
                samples_per_s: pixels * spp as f64 / t,
                rel_mse: imgs[j].as_ref().and_then(err),
            });
        }
        if mts.is_none() {
            continue;
        }
        for (v, variant) in VARIANTS.iter().enumerate() {
            if let Some(why) = &mts_skip[v] {
                eprintln!("skipping Mitsuba {variant}: {why}");
                continue;
            }
            let t = median(std::mem::take(&mut mts_times[v]));
            let e = Image::read(&mts_img(variant), false)
                .ok()
                .as_ref()
                .and_then(err);
            rows.push(PtRow {
                scene: name.clone(),
                renderer: format!("mitsuba {variant}"),
                seconds: t,
                samples_per_s: pixels * spp as f64 / t,
                rel_mse: e,
            });
        }
    }
    let mut s = format!(
        "## Path-tracing throughput\n\n256x256, {spp} spp, max_depth {max_depth}, rr_depth 5, both cores; median of {} runs. \
         Ours renders with the sampler the scene names, as Mitsuba does (the first of our rows), \
         and with our Owen-scrambled Sobol where that is another; the ratio column gives ours ÷ \
         theirs for each of our rows, in that order.\n\n\
         | scene | renderer | seconds | M samples/s | ours ÷ theirs (throughput) | relMSE vs reference |\n|---|---|---|---|---|---|\n",
        args.repeats
    );
    for r in &rows {
        let ours: Vec<f64> = rows
            .iter()
            .filter(|o| o.scene == r.scene && o.renderer.starts_with("manylights"))
            .map(|o| o.samples_per_s)
            .collect();
        s += &format!(
            "| {} | {} | {:.2} | {:.2} | {} | {} |\n",
            r.scene,
            r.renderer,
            r.seconds,
            r.samples_per_s / 1e6,
            if r.renderer.starts_with("manylights") {
                "1".to_string()
            } else {
                ours.iter()
                    .map(|o| format!("{:.2}", o / r.samples_per_s))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            r.rel_mse.map_or("–".into(), |e| format!("{e:.2e}"))
        );
    }
    out!("{s}");
    report.push_str(&s);
    Ok(())
}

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

fn bench_bvh(args: &BenchArgs, report: &mut String) -> Result<()> {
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
    out!("{s}");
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

pub fn run(args: BenchArgs) -> Result<()> {
    let root = repo_root();
    if !root.join("scenes/cbox/cbox.xml").exists() {
        bail!("run `manylights bench` from the repository (it needs scenes/cbox)");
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
    match args.which.as_str() {
        "pt" => bench_pt(&args, &root, &mut report)?,
        "bvh" => bench_bvh(&args, &mut report)?,
        "ir" => crate::bench_many::bench_ir(&root, &args.out, args.quick, &mut report)?,
        "lightcuts" => crate::bench_many::bench_lightcuts(&root, &args, &mut report)?,
        "equal-time" => crate::bench_many::bench_equal_time(
            &root,
            args.quick,
            args.scene.as_deref(),
            mitsuba_python(&args).as_deref(),
            &args.out,
            &mut report,
        )?,
        "matrix" => crate::bench_matrix::bench_matrix(&root, args.quick, &mut report)?,
        "suite-scenes" => {
            // the generated scenes of the report's suite (too large to keep in the repo)
            let p = highpoly_scene(&root, &args.out)?;
            outln!("{}", p.display());
            return Ok(());
        }
        "all" => {
            bench_bvh(&args, &mut report)?;
            bench_pt(&args, &root, &mut report)?;
            crate::bench_many::bench_lightcuts(&root, &args, &mut report)?;
            crate::bench_many::bench_equal_time(
                &root,
                args.quick,
                args.scene.as_deref(),
                mitsuba_python(&args).as_deref(),
                &args.out,
                &mut report,
            )?;
            crate::bench_many::bench_ir(&root, &args.out, args.quick, &mut report)?;
            crate::bench_matrix::bench_matrix(&root, args.quick, &mut report)?;
        }
        other => {
            bail!("unknown benchmark '{other}' (pt, bvh, ir, lightcuts, equal-time, matrix, suite-scenes, all)")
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
