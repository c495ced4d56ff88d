//! What the benchmarks share: their arguments, where the repository is, medians, loading
//! a scene at a size, and Mitsuba 3 through Python.

use anyhow::Result;
use manylights::film::Film;
use manylights::manylight::{ManyLightOptions, ManyLightReport};
use manylights::sampling::SamplerKind;
use manylights::scene::{self, Scene};
use manylights::session::{Method, Session, Settings};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Which benchmark: pt (path-tracing throughput vs Mitsuba 3), bvh (build, memory,
    /// rays/s vs Embree), ir (instant radiosity table), lightcuts (scaling table, MDLC),
    /// equal-time (anchor scenes), matrix (MRCS, LightSlice, visibility clustering vs brute
    /// force and lightcuts), fixtures (light-tree build, many-lamp halls), flat-cost (the hall from 10 to 100,000 fixtures at equal error, with a plot), daylight (sky sampling
    /// through a room's openings vs the whole sky), serve (the render
    /// service under load: API latency while it renders), suite-scenes (write the report suite's generated scenes to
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
    /// flat-cost: one kind of fixture (spheres, ies).
    #[arg(long)]
    pub scene: Option<String>,
    /// lightcuts: only these virtual-light counts (comma-separated, e.g. 100000); skips
    /// the MDLC table.
    #[arg(long, value_delimiter = ',')]
    pub lights: Option<Vec<usize>>,
}

pub fn repo_root() -> PathBuf {
    // the scenes live next to the binary's workspace when run from a checkout
    let here = std::env::current_dir().unwrap_or_default();
    for a in here.ancestors() {
        if a.join("scenes/cbox/cbox.xml").exists() {
            return a.to_path_buf();
        }
    }
    here
}

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

pub fn python(args: &BenchArgs) -> String {
    args.python
        .clone()
        .or_else(|| std::env::var("MANYLIGHTS_PYTHON").ok())
        .unwrap_or_else(|| "python3".into())
}

/// Whether `py` can import `module`; the reason when not.
pub fn has_module(py: &str, module: &str) -> std::result::Result<(), String> {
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
pub fn mitsuba_python(args: &BenchArgs) -> Option<String> {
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
pub fn mitsuba_render(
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

/// Writes a benchmark's table to standard output (a reader that has gone is no error: the
/// report file gets it too).
pub fn emit(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// Loads a scene of the repository (`rel` under `root`) at `w × h`.
pub fn load_at(root: &Path, rel: &str, w: usize, h: usize) -> Result<Scene> {
    let mut d = scene::load_desc(&root.join(rel), &Default::default())?;
    d.film.width = w;
    d.film.height = h;
    Ok(scene::build::build(d)?)
}

/// Renders `scene` through a session with `settings`' method at `spp` and `seed` (the
/// rest the scene's), with Sobol samples unless `settings` names a sampler (the benchmarks'
/// recorded figures are Sobol's, whatever the scene file names): the film and, for a
/// many-light method, its report.
pub fn render_with(
    scene: &Scene,
    mut settings: Settings,
    spp: u32,
    seed: u64,
) -> Result<(Film, Option<ManyLightReport>)> {
    settings.spp = Some(spp);
    settings.seed = seed;
    settings.sampler.get_or_insert(SamplerKind::Sobol);
    let session = Session::prepare(scene, settings)?;
    Ok(session.render_with_report(&|_| {}, &AtomicBool::new(false))?)
}

/// The reference path tracer at `spp` and `seed`.
pub fn render_path(scene: &Scene, spp: u32, seed: u64) -> Result<Film> {
    Ok(render_with(scene, Settings::new(Method::Path), spp, seed)?.0)
}

/// A many-light method at `spp` gather points per pixel and `seed`.
pub fn render_ml(
    scene: &Scene,
    opts: &ManyLightOptions,
    spp: u32,
    seed: u64,
) -> Result<(Film, ManyLightReport)> {
    let (f, r) = render_with(
        scene,
        Settings::new(Method::ManyLight(opts.clone())),
        spp,
        seed,
    )?;
    Ok((f, r.unwrap_or_default()))
}

/// The automatic pipeline at `quality` as a user gets it (seed 1, no samples given, so its
/// pilot runs, timed with it) and the path tracer given its time.
pub struct AutoAndPath {
    pub auto: Film,
    pub auto_seconds: f64,
    /// Where auto's direct light came from, or that it path traced.
    pub choice: &'static str,
    pub path: Film,
}

pub fn auto_and_path(scene: &Scene, quality: manylights::auto::Quality) -> Result<AutoAndPath> {
    let t = std::time::Instant::now();
    let session = Session::prepare(
        scene,
        Settings {
            seed: 1,
            ..Settings::new(Method::Auto(quality))
        },
    )?;
    let choice = match session.many_light() {
        None => "path traced",
        Some(m) if m.lights.direct == manylights::vpl::generate::DirectMode::Emitters => "emitters",
        Some(_) => "virtual lights",
    };
    let auto = session.render(&|_| {}, &AtomicBool::new(false))?;
    let auto_seconds = t.elapsed().as_secs_f64();
    let mut timed = Settings::new(Method::Path);
    timed.time = Some(auto_seconds);
    timed.seed = 1;
    timed.sampler = Some(SamplerKind::Sobol);
    let path = Session::prepare(scene, timed)?.render(&|_| {}, &AtomicBool::new(false))?;
    Ok(AutoAndPath {
        auto,
        auto_seconds,
        choice,
        path,
    })
}
