//! `manylights`: render scenes, compare images, inspect scenes, run benchmarks.

/// `print!` to standard output that ends the process quietly once the reader has gone
/// (`manylights info scene.xml | head`) instead of panicking on the broken pipe.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout().lock(), $($t)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
        }
    }};
}

/// [`out!`] with a newline.
macro_rules! outln {
    ($($t:tt)*) => {{
        out!("{}\n", format_args!($($t)*))
    }};
}

mod bench;
mod bench_many;
mod bench_matrix;
mod export;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use manylights::image::{self, Image};
use manylights::render::{self, Integrator, RenderSettings};
use manylights::scene::{self, LoadOptions, SceneDesc};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

#[derive(Parser)]
#[command(
    name = "manylights",
    version,
    about = "A physically based renderer built on many-light methods",
    long_about = "A physically based renderer built on many-light methods.\n\n\
        Scenes: Mitsuba 0.6/3 XML (.xml), Wavefront OBJ/MTL (.obj), PLY (.ply).\n\
        Images: OpenEXR (float32, with metadata) and PNG (sRGB), written atomically."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render a scene to EXR and PNG.
    Render(Box<RenderArgs>),
    /// Compare an image with a reference: relMSE, RMSE, mean absolute error.
    Compare {
        /// Image to judge (EXR, HDR, PNG…).
        image: PathBuf,
        /// Reference image.
        reference: PathBuf,
        /// Write a false-colour map of the per-pixel relative squared error (PNG).
        #[arg(long, value_name = "PNG")]
        error_map: Option<PathBuf>,
    },
    /// Convert an image (EXR, HDR, PNG…) to PNG (sRGB) or EXR, by the output's extension.
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// Exposure of a PNG in stops.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        exposure: f32,
        /// Average blocks of N×N pixels (box downsampling by an integer factor).
        #[arg(long, value_name = "N", default_value_t = 1)]
        downsample: usize,
    },
    /// Show what a scene holds: counts, bounds, memory, warnings.
    Info {
        scene: PathBuf,
        /// Set a scene parameter ($name in Mitsuba files), e.g. -D spp=64.
        #[arg(short = 'D', value_name = "NAME=VALUE")]
        define: Vec<String>,
    },
    /// Run the benchmarks the issues ask for and print their figures.
    Bench(bench::BenchArgs),
    /// Write the loaded scene in a neutral form for other renderers: DIR/scene.json
    /// (camera, film, materials, emitters, depth) and world-space binary PLY meshes.
    Export(ExportArgs),
}

#[derive(clap::Args)]
struct ExportArgs {
    /// Scene file (.xml, .obj, .ply, .gltf/.glb, .pbrt).
    scene: PathBuf,
    /// Directory to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Image size WIDTHxHEIGHT [default: the scene's]; the field of view is resolved for it.
    #[arg(long, value_name = "WxH")]
    res: Option<String>,
    /// Samples per pixel recorded in the export [default: the scene's].
    #[arg(long)]
    spp: Option<u32>,
    /// Longest path in segments (-1: unlimited) [default: the scene's].
    #[arg(long, allow_hyphen_values = true)]
    max_depth: Option<i32>,
    /// Set a scene parameter ($name in Mitsuba files), e.g. -D spp=64.
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    define: Vec<String>,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene file (.xml, .obj, .ply, .gltf/.glb, .pbrt).
    scene: PathBuf,
    /// Do not light a scene without emitters with the default white sky (glTF).
    #[arg(long)]
    no_default_sky: bool,
    /// Camera to render, by name (glTF) [default: the first].
    #[arg(long)]
    camera: Option<String>,
    /// Output image; both NAME.exr and NAME.png are written [default: SCENE-NAME.exr here].
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Samples per pixel [default: the scene's].
    #[arg(long)]
    spp: Option<u32>,
    /// Image size WIDTHxHEIGHT [default: the scene's].
    #[arg(long, value_name = "WxH")]
    res: Option<String>,
    /// Integrator: path (reference path tracer), direct, ir (instant radiosity, brute-force
    /// sum), lightcuts, slc (stochastic lightcuts), mdlc (multidimensional lightcuts),
    /// mrcs (matrix row-column sampling), lightslice, visclust (visibility clustering),
    /// kmeans-vis (clustered visibility) [default: the scene's].
    #[arg(long)]
    integrator: Option<String>,
    #[command(flatten)]
    ir: IrArgs,
    /// Longest path in segments (-1: unlimited) [default: the scene's].
    #[arg(long, allow_hyphen_values = true)]
    max_depth: Option<i32>,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Seed of the sample sequences; equal seeds give equal images.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Exposure of the PNG in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Random numbers: sobol (Owen-scrambled) or independent. Default: the sampler the
    /// scene names (independent for its independent one, sobol for any stratified or
    /// low-discrepancy one), sobol where it names none.
    #[arg(long)]
    sampler: Option<String>,
    /// Set a scene parameter ($name in Mitsuba files), e.g. -D spp=64.
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    define: Vec<String>,
    /// No progress bar or summary.
    #[arg(short, long)]
    quiet: bool,
}

/// Instant-radiosity options (`--integrator ir`).
#[derive(clap::Args, Clone)]
struct IrArgs {
    /// Virtual lights per pass.
    #[arg(long, default_value_t = 10_000, help_heading = "Instant radiosity")]
    vpls: usize,
    /// Independent sets of virtual lights, averaged (the image converges as they grow).
    #[arg(long, default_value_t = 1, help_heading = "Instant radiosity")]
    passes: u32,
    /// Bound on the geometry term: auto (the virtual-light density, relaxing as lights
    /// grow; with --compensate down to 1/80 of it from 4k lights on, as compensation
    /// restores what is cut), off, or a value in 1/m².
    #[arg(long, default_value = "auto", help_heading = "Instant radiosity")]
    clamp: String,
    /// Restore what clamping removes by path tracing (Kollig & Keller): unbiased.
    #[arg(long, help_heading = "Instant radiosity")]
    compensate: bool,
    /// Virtual spherical lights (Hašan et al. 2009) instead of points, for glossy scenes.
    #[arg(long, help_heading = "Instant radiosity")]
    vsl: bool,
    /// Keep virtual lights in proportion to their contribution to the image (Georgiev &
    /// Slusallek 2010): fewer wasted outside a room lit through its window. Unbiased.
    #[arg(long, help_heading = "Instant radiosity")]
    vpl_rejection: bool,
    /// Direct light from virtual lights (vpl) or from the emitters themselves (emitters).
    #[arg(long, default_value = "vpl", help_heading = "Instant radiosity")]
    direct: String,
    /// Lightcuts: relative error threshold of a cut (Weber's law).
    #[arg(long, default_value_t = 0.02, help_heading = "Lightcuts")]
    error: f32,
    /// Lightcuts: largest cut (clusters per gather point) [default: 1000; slc: 64, where a
    /// small cut gives about the same error in a quarter to a half of the time].
    #[arg(long, help_heading = "Lightcuts")]
    max_cut: Option<usize>,
    /// Lightcuts: full cuts every 4 pixels only, cheaper cuts guided by theirs between them
    /// (reconstruction cuts, Walter et al. 2005): about 2× faster (1.7–2.4× in `bench
    /// lightcuts`), but shadows and lights smaller than 4 pixels can be missed.
    #[arg(long, help_heading = "Lightcuts")]
    reconstruct: bool,
    /// Matrix methods: sampled rows (LightSlice: slices of the image, one row each).
    #[arg(long, default_value_t = 300, help_heading = "Matrix methods")]
    rows: usize,
    /// Matrix methods: clusters — representative columns (mrcs, lightslice) or shadow
    /// rays (visclust, kmeans-vis) per gather point.
    #[arg(long, default_value_t = 900, help_heading = "Matrix methods")]
    columns: usize,
    /// mrcs: choose rows and columns automatically for a budget, time:SECONDS (the solve's
    /// wall time) or error:RELATIVE (predicted error of the image sum), instead of
    /// --rows/--columns.
    #[arg(long, value_name = "KIND:VALUE", help_heading = "Matrix methods")]
    budget: Option<String>,
}

impl IrArgs {
    fn settings(&self, integrator: &str) -> Result<manylights::ir::IrSettings> {
        use manylights::ir::{ClampSetting, IrSettings, SolverChoice};
        if !(self.error > 0.0 && self.error < 1.0) {
            bail!("--error must be in (0, 1), got {}", self.error);
        }
        if self.max_cut == Some(0) {
            bail!("--max-cut must be at least 1");
        }
        // stochastic lightcuts draw a light per cluster: cost grows with the cut, while the
        // error is mostly the light set's. 10k lights, relMSE against the references: cbox
        // 4 spp, cut ≤ 1000 (mean 304) 39.8 s 9.5e-4; 8 spp, cut ≤ 64: 21.7 s 8.9e-4.
        // Interior 128×96, 16 spp: cut ≤ 1000, 21.0 s 7.6e-3; cut ≤ 64, 5.8 s 8.2e-3
        let max_cut = self
            .max_cut
            .unwrap_or(if integrator == "slc" { 64 } else { 1000 });
        let solver = match integrator {
            "ir" => SolverChoice::Brute,
            "lightcuts" => SolverChoice::Lightcuts {
                error: self.error,
                max_cut,
            },
            "slc" => SolverChoice::Stochastic {
                error: self.error,
                max_cut,
            },
            "mdlc" => SolverChoice::Mdlc {
                error: self.error,
                max_cut,
            },
            "mrcs" | "lightslice" | "visclust" | "kmeans-vis" => {
                use manylights::solve::matrix::{Method, Settings};
                if self.rows == 0 || self.columns == 0 {
                    bail!("--rows and --columns must be at least 1");
                }
                if self.rows > 100_000 {
                    bail!(
                        "--rows {} is more than 100000 (each row costs a shadow ray per light)",
                        self.rows
                    );
                }
                if self.compensate {
                    bail!("--compensate works with ir, lightcuts, slc and mdlc, not with {integrator}");
                }
                let budget = match &self.budget {
                    None => None,
                    Some(b) if integrator == "mrcs" => Some(
                        b.parse()
                            .map_err(|e: String| anyhow::anyhow!("--budget: {e}"))?,
                    ),
                    Some(_) => bail!("--budget is for --integrator mrcs only"),
                };
                SolverChoice::Matrix(Settings {
                    method: match integrator {
                        "mrcs" => Method::Mrcs,
                        "lightslice" => Method::LightSlice,
                        "visclust" => Method::VisClust,
                        _ => Method::KmeansVis,
                    },
                    rows: self.rows,
                    columns: self.columns,
                    budget,
                    ..Default::default()
                })
            }
            other => bail!("'{other}' is not a many-light integrator"),
        };
        let clamp = match self.clamp.as_str() {
            "auto" => ClampSetting::Auto,
            "off" => ClampSetting::Off,
            v => {
                let b: f32 = v
                    .parse()
                    .with_context(|| format!("--clamp expects auto, off or a number, got '{v}'"))?;
                if b.is_nan() || b <= 0.0 {
                    bail!("--clamp must be positive");
                }
                ClampSetting::Value(b)
            }
        };
        let direct = match self.direct.as_str() {
            "vpl" => manylights::vpl::DirectMode::Vpl,
            "emitters" => manylights::vpl::DirectMode::Emitters,
            d => bail!("--direct expects vpl or emitters, got '{d}'"),
        };
        if self.reconstruct && integrator != "lightcuts" {
            bail!("--reconstruct works with --integrator lightcuts only, not with {integrator}");
        }
        if self.vpls == 0 || self.vpls > 100_000_000 {
            bail!("--vpls must be between 1 and 10^8");
        }
        Ok(IrSettings {
            solver,
            vpls: self.vpls,
            passes: self.passes.max(1),
            direct,
            clamp,
            compensate: self.compensate,
            vsl: self.vsl,
            rejection: self
                .vpl_rejection
                .then(manylights::vpl::reject::Rejection::default),
            reconstruct: self.reconstruct,
            ..Default::default()
        })
    }
}

fn cmd_convert(input: &Path, output: &Path, exposure: f32, downsample: usize) -> Result<()> {
    let mut img =
        Image::read(input, false).with_context(|| format!("reading {}", input.display()))?;
    if downsample > 1 {
        if !(img.width.is_multiple_of(downsample) && img.height.is_multiple_of(downsample)) {
            bail!(
                "--downsample {downsample} does not divide {}x{}",
                img.width,
                img.height
            );
        }
        img = img.downsample(downsample);
    } else if downsample == 0 {
        bail!("--downsample must be at least 1");
    }
    match output.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => img.write_png(output, exposure)?,
        Some(e) if e.eq_ignore_ascii_case("exr") => img.write_exr(output, &[], &[])?,
        _ => bail!("{}: the output must end in .png or .exr", output.display()),
    }
    Ok(())
}

fn parse_defines(d: &[String]) -> Result<Vec<(String, String)>> {
    d.iter()
        .map(|s| match s.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => bail!("-D expects NAME=VALUE, got '{s}'"),
        })
        .collect()
}

fn parse_res(s: &str) -> Result<(usize, usize)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--res expects WIDTHxHEIGHT, got '{s}'"))?;
    let w: usize = w
        .trim()
        .parse()
        .with_context(|| format!("bad width in --res '{s}'"))?;
    let h: usize = h
        .trim()
        .parse()
        .with_context(|| format!("bad height in --res '{s}'"))?;
    if w == 0 || h == 0 {
        bail!("--res {s}: the image must have at least one pixel");
    }
    if w > 1 << 16 || h > 1 << 16 || w * h > 1 << 28 {
        bail!("--res {s} is too large (at most 65536 on a side and 2^28 pixels)");
    }
    Ok((w, h))
}

/// Makes the integrator a render asks for.
pub fn make_integrator(name: &str, scene: &scene::Scene) -> Result<Box<dyn Integrator>> {
    let mut pt = manylights::reference::PathTracer::from_scene(scene);
    match name {
        "path" => Ok(Box::new(pt)),
        "direct" => {
            pt.max_depth = 2;
            Ok(Box::new(pt))
        }
        other => {
            bail!(
                "unknown integrator '{other}' (available: path, direct, ir, lightcuts, slc, mdlc)"
            )
        }
    }
}

fn print_warnings(w: &[scene::Warning], quiet: bool) {
    if quiet {
        return;
    }
    const MAX: usize = 20;
    for x in w.iter().take(MAX) {
        eprintln!("warning: {x}");
    }
    if w.len() > MAX {
        eprintln!(
            "warning: … and {} more (see `manylights info`)",
            w.len() - MAX
        );
    }
}

/// Output paths (EXR, PNG) for a render.
fn outputs(args: &RenderArgs) -> Result<(PathBuf, PathBuf)> {
    let base = match &args.output {
        Some(o) => o.clone(),
        None => {
            let stem = args
                .scene
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("render");
            PathBuf::from(format!("{stem}.exr"))
        }
    };
    let ext = base
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !matches!(ext.as_str(), "exr" | "png" | "") {
        bail!("output {} must end in .exr or .png", base.display());
    }
    let exr = base.with_extension("exr");
    let png = base.with_extension("png");
    let dir = exr
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        bail!("output directory {} does not exist", dir.display());
    }
    let probe = dir.join(format!(".manylights-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok((exr, png))
}

fn cmd_export(args: &ExportArgs) -> Result<()> {
    if args.out.exists() && !args.out.is_dir() {
        bail!("--out {} exists and is not a directory", args.out.display());
    }
    let opts = LoadOptions {
        params: parse_defines(&args.define)?,
        ..Default::default()
    };
    let mut desc: SceneDesc = scene::load_desc(&args.scene, &opts)?;
    if let Some(r) = &args.res {
        let (w, h) = parse_res(r)?;
        desc.film.width = w;
        desc.film.height = h;
    }
    if let Some(s) = args.spp {
        if s == 0 {
            bail!("--spp must be at least 1");
        }
        desc.spp = s;
    }
    if let Some(d) = args.max_depth {
        desc.integrator.max_depth = d;
    }
    print_warnings(&desc.warnings, false);
    let s = export::export(&desc, &args.out)?;
    eprintln!(
        "exported {} triangles in {} meshes ({} bitmaps) to {}",
        s.triangles,
        s.meshes,
        s.textures,
        args.out.join("scene.json").display()
    );
    Ok(())
}

fn cmd_render(args: RenderArgs) -> Result<()> {
    let (exr_path, png_path) = outputs(&args)?;
    let opts = LoadOptions {
        params: parse_defines(&args.define)?,
        no_default_sky: args.no_default_sky,
        camera: args.camera.clone(),
    };
    let t0 = std::time::Instant::now();
    let mut desc: SceneDesc = scene::load_desc(&args.scene, &opts)?;
    if let Some(r) = &args.res {
        let (w, h) = parse_res(r)?;
        desc.film.width = w;
        desc.film.height = h;
    }
    if let Some(s) = args.spp {
        if s == 0 {
            bail!("--spp must be at least 1");
        }
        desc.spp = s;
    }
    if let Some(d) = args.max_depth {
        desc.integrator.max_depth = d;
    }
    let scene = scene::build::build(desc)?;
    let load_s = t0.elapsed().as_secs_f64();
    print_warnings(&scene.warnings, args.quiet);
    let integrator_name = args
        .integrator
        .clone()
        .unwrap_or(scene.integrator.name.clone());
    let many = matches!(
        integrator_name.as_str(),
        "ir" | "lightcuts" | "slc" | "mdlc" | "mrcs" | "lightslice" | "visclust" | "kmeans-vis"
    );
    let ir_settings = if many {
        Some(args.ir.settings(&integrator_name)?)
    } else {
        None
    };
    let integrator = if ir_settings.is_some() {
        None
    } else {
        Some(make_integrator(&integrator_name, &scene)?)
    };
    let settings = RenderSettings {
        spp: scene.spp,
        seed: args.seed,
        threads: args.threads,
        sampler: match args.sampler.as_deref() {
            None => scene
                .integrator
                .sampler
                .unwrap_or(manylights::sampling::SamplerKind::Sobol),
            Some("sobol") => manylights::sampling::SamplerKind::Sobol,
            Some("independent") => manylights::sampling::SamplerKind::Independent,
            Some(s) => bail!("unknown sampler '{s}' (sobol, independent)"),
        },
        ..Default::default()
    };
    let sampler_name = settings.sampler.name();
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} rendering [{bar:40}] {percent}% {elapsed} (eta {eta})",
            )
            .unwrap_or(indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    };
    let cancel = AtomicBool::new(false);
    let progress = |done: u64, total: u64| {
        bar.set_length(total);
        bar.set_position(done);
    };
    let mut summary_extra = String::new();
    let (res, name) = match (&integrator, &ir_settings) {
        (Some(i), _) => (
            render::render(&scene, i.as_ref(), &settings, &progress, &cancel)?,
            i.name(),
        ),
        (None, Some(irs)) => {
            let (r, rep) = manylights::ir::render(&scene, irs, &settings, &progress, &cancel)?;
            summary_extra = format!(
                "instant radiosity: {} virtual lights/pass ({} bytes each), {} passes, generated in {:.2} s; clamp bound {} ; clamped away {:.2}% of the image{}",
                rep.vpls_per_pass.first().copied().unwrap_or(0),
                std::mem::size_of::<manylights::vpl::VirtualLight>(),
                rep.vpls_per_pass.len(),
                rep.generate_seconds,
                if rep.clamp_bound.is_finite() { format!("{:.3} /m²", rep.clamp_bound) } else { "off".into() },
                rep.clamped_fraction * 100.0,
                if irs.compensate { " (restored by compensation)" } else { "" }
            );
            if rep.candidates > 0 {
                summary_extra += &format!(
                    "\nVPL rejection: kept {} of {} particle lights ({:.1}%)",
                    rep.kept,
                    rep.candidates,
                    100.0 * rep.kept as f64 / rep.candidates as f64
                );
            }
            if let Some(m) = &rep.matrix {
                summary_extra += &format!(
                    "\nmatrix: {} rows, {:.0} clusters; rows {:.2} s, clustering {:.2} s, columns {:.2} s{}",
                    m.rows,
                    m.columns,
                    m.row_seconds,
                    m.cluster_seconds,
                    m.column_seconds,
                    if m.predicted_error > 0.0 {
                        format!("; predicted relative error {:.2e}", m.predicted_error)
                    } else {
                        String::new()
                    }
                );
            } else if irs.solver != manylights::ir::SolverChoice::Brute {
                summary_extra += &format!(
                    "\nlightcuts: mean cut {:.1} ({:.2}% of the lights), largest pixel mean {:.0}; trees {} KiB built in {:.3} s",
                    rep.mean_cut,
                    100.0 * rep.mean_cut / rep.vpls_per_pass.first().copied().unwrap_or(1).max(1) as f64,
                    rep.max_cut,
                    rep.tree_bytes / 1024,
                    rep.tree_seconds
                );
            }
            (
                r,
                format!(
                    "{integrator_name}{}{}{}",
                    if irs.vsl { "+vsl" } else { "" },
                    if irs.compensate { "+comp" } else { "" },
                    if irs.rejection.is_some() { "+rej" } else { "" }
                ),
            )
        }
        _ => unreachable!(),
    };
    bar.finish_and_clear();
    let meta = vec![
        ("scene".to_string(), scene.source.display().to_string()),
        ("integrator".to_string(), name.clone()),
        ("spp".to_string(), res.spp.to_string()),
        ("sampler".to_string(), sampler_name.to_string()),
        ("seconds".to_string(), format!("{:.3}", res.seconds)),
        ("seed".to_string(), args.seed.to_string()),
        (
            "renderer".to_string(),
            format!("manylights {}", env!("CARGO_PKG_VERSION")),
        ),
    ];
    res.image.write_exr(&exr_path, &meta, &res.aovs)?;
    res.image.write_png(&png_path, args.exposure)?;
    if let Some((_, cut)) = res.aovs.iter().find(|(n, _)| n == "cut.Y") {
        if cut.iter().any(|&c| c > 0.0) && integrator_name != "ir" {
            let max = cut.iter().cloned().fold(1.0f32, f32::max);
            let fc = image::false_colour(cut, res.image.width, res.image.height, 1.0, max);
            let p = exr_path.with_file_name(format!(
                "{}-cut.png",
                exr_path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("render")
            ));
            fc.write_png(&p, 0.0)?;
            if !args.quiet {
                eprintln!(
                    "cut sizes (false colour, log scale 1 … {max:.0}) written to {}",
                    p.display()
                );
            }
        }
    }
    if !args.quiet {
        let (w, h) = (res.image.width, res.image.height);
        let samples = (w * h) as f64 * res.spp as f64;
        eprintln!(
            "{}x{} at {} spp ({}) with '{}' in {:.2} s (load {:.2} s): {:.2} M samples/s, {:.1} M rays/s",
            w,
            h,
            res.spp,
            sampler_name,
            name,
            res.seconds,
            load_s,
            samples / res.seconds / 1e6,
            res.stats.total_rays() as f64 / res.seconds / 1e6
        );
        if !summary_extra.is_empty() {
            eprintln!("{summary_extra}");
        }
        if res.stats.bad_samples > 0 {
            eprintln!(
                "warning: {} samples had non-finite radiance and were dropped",
                res.stats.bad_samples
            );
        }
        eprintln!("wrote {} and {}", exr_path.display(), png_path.display());
    }
    Ok(())
}

fn cmd_compare(a: &Path, b: &Path, map: Option<&Path>) -> Result<()> {
    let img = Image::read(a, false)?;
    let reference = Image::read(b, false)?;
    let s = image::compare(&img, &reference)?;
    outln!("relMSE {:.4e}", s.rel_mse);
    outln!("RMSE   {:.4e}", s.rmse);
    outln!("MAE    {:.4e}", s.mae);
    outln!(
        "mean ratio (image/reference) R {:.5} G {:.5} B {:.5}",
        s.mean_ratio[0],
        s.mean_ratio[1],
        s.mean_ratio[2]
    );
    if let Some(m) = map {
        let e = image::rel_error_map(&img, &reference);
        let fc = image::false_colour(&e, img.width, img.height, 1e-4, 1.0);
        fc.write_png(m, 0.0)?;
        outln!(
            "error map (relative squared error, log scale 1e-4 … 1) written to {}",
            m.display()
        );
    }
    Ok(())
}

fn human_bytes(b: usize) -> String {
    if b >= 1 << 30 {
        format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64)
    } else if b >= 1 << 20 {
        format!("{:.1} MiB", b as f64 / (1u64 << 20) as f64)
    } else {
        format!("{:.1} KiB", b as f64 / 1024.0)
    }
}

fn cmd_info(path: &Path, define: &[String]) -> Result<()> {
    let opts = LoadOptions {
        params: parse_defines(define)?,
        ..Default::default()
    };
    let s = scene::load(path, &opts)?;
    let st = &s.stats;
    outln!("scene       {}", s.source.display());
    outln!(
        "loaded in   {:.3} s, built in {:.3} s",
        st.load_seconds,
        st.build_seconds
    );
    outln!(
        "film        {}x{}, {} spp",
        s.camera.width,
        s.camera.height,
        s.spp
    );
    outln!(
        "integrator  {} (max_depth {}, rr_depth {})",
        s.integrator.name,
        s.integrator.max_depth,
        s.integrator.rr_depth
    );
    outln!(
        "sampler     {}",
        match s.integrator.sampler {
            Some(k) => format!("{} (as the scene names)", k.name()),
            None => "sobol (the scene names none)".to_string(),
        }
    );
    outln!(
        "triangles   {} ({} after instancing)",
        st.triangles,
        st.instanced_triangles
    );
    let mut extra = String::new();
    if st.normal_mapped_meshes > 0 || st.alpha_tested_meshes > 0 {
        extra = format!(
            " ({} normal-mapped, {} alpha-tested)",
            st.normal_mapped_meshes, st.alpha_tested_meshes
        );
    }
    outln!(
        "meshes      {}{extra}, instances {}",
        st.meshes,
        st.instances
    );
    let b = s.geometry.bounds;
    outln!(
        "bounds      [{:.3}, {:.3}, {:.3}] – [{:.3}, {:.3}, {:.3}]",
        b.min.x,
        b.min.y,
        b.min.z,
        b.max.x,
        b.max.y,
        b.max.z
    );
    let mats: Vec<String> = st
        .materials_by_type
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
    outln!(
        "materials   {}",
        if mats.is_empty() {
            "none".into()
        } else {
            mats.join(", ")
        }
    );
    let lights: Vec<String> = st
        .lights_by_type
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
    outln!(
        "emitters    {}",
        if lights.is_empty() {
            "none".into()
        } else {
            lights.join(", ")
        }
    );
    outln!("light tree  {} nodes", s.lights.sampler.node_count());
    outln!(
        "memory      geometry + BVH {}, textures {}",
        human_bytes(st.geometry_bytes),
        human_bytes(st.texture_bytes)
    );
    outln!("warnings    {}", s.warnings.len());
    for w in &s.warnings {
        outln!("  {w}");
    }
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Render(a) => cmd_render(*a),
        Cmd::Compare {
            image,
            reference,
            error_map,
        } => cmd_compare(&image, &reference, error_map.as_deref()),
        Cmd::Convert {
            input,
            output,
            exposure,
            downsample,
        } => cmd_convert(&input, &output, exposure, downsample),
        Cmd::Info { scene, define } => cmd_info(&scene, &define),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Export(a) => cmd_export(&a),
    };
    if let Err(e) = r {
        // one line: the chain of causes joined
        let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("error: {}", msg.join(": "));
        std::process::exit(1);
    }
}
