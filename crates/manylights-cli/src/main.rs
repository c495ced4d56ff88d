//! `manylights`: render scenes, compare images, inspect scenes, run benchmarks. A thin
//! shell over the library's render session: parse → settings → session → write.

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

mod commands;
mod export;
mod serve;
mod summary;

use anyhow::Result;
use clap::{Parser, Subcommand};
use commands::{outputs, parse_defines, parse_res, print_warnings};
use manylights::scene::{self, LoadOptions};
use manylights::session::{Options, Progress, Session, SessionError, SettingsError};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser)]
#[command(
    name = "manylights",
    version,
    about = "A physically based renderer built on many-light methods",
    long_about = "A physically based renderer built on many-light methods.\n\n\
        Scenes: Mitsuba 0.6/3 XML (.xml), pbrt-v4 (.pbrt), glTF 2.0 (.gltf, .glb), \
        Wavefront OBJ/MTL (.obj), PLY (.ply).\n\
        Images: OpenEXR (float32, with metadata and AOVs) and PNG (sRGB), written atomically."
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
        #[command(flatten)]
        daylight: DaylightArgs,
    },
    /// Run the benchmarks (the `manylights-bench` binary built beside this one).
    #[command(disable_help_flag = true)]
    Bench {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Write the loaded scene in a neutral form for other renderers: DIR/scene.json
    /// (camera, film, materials, emitters, depth) and world-space binary PLY meshes.
    Export(ExportArgs),
    /// Run the render service: an HTTP API and a web render gallery.
    Serve(Box<serve::ServeArgs>),
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// Scene file (.xml, .obj, .ply, .gltf/.glb, .pbrt).
    pub scene: PathBuf,
    /// Directory to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Image size WIDTHxHEIGHT [default: the scene's]; the field of view is resolved for it.
    #[arg(long, value_name = "WxH")]
    pub res: Option<String>,
    /// Samples per pixel recorded in the export [default: the scene's].
    #[arg(long)]
    pub spp: Option<u32>,
    /// Longest path in segments (-1: unlimited) [default: the scene's].
    #[arg(long, allow_hyphen_values = true)]
    pub max_depth: Option<i32>,
    /// Set a scene parameter ($name in Mitsuba files), e.g. -D spp=64.
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    pub define: Vec<String>,
    #[command(flatten)]
    pub daylight: DaylightArgs,
}

/// Daylight for any scene: a Hošek–Wilkie sky and sun in place of its environment and
/// distant lights.
#[derive(clap::Args, Clone, Default)]
pub struct DaylightArgs {
    /// Light by the sun (and sky): ELEVATION,AZIMUTH in degrees (azimuth from north
    /// through east), a place and local time YYYY-MM-DDTHH:MM@LAT,LON,TZ (e.g.
    /// 2024-06-21T15:00@48.85,2.35,2), or `off` for the sky alone.
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub sun: Option<String>,
    /// Light by the sky (and sun) of this turbidity (1 clear – 10 hazy); with --sun alone: 3.
    #[arg(long, value_name = "TURBIDITY")]
    pub sky: Option<f32>,
    /// The scene's up axis for --sun/--sky: y (glTF, OBJ, Mitsuba; north −z) or z (pbrt,
    /// CAD; north +y).
    #[arg(long, value_name = "AXIS", default_value = "y")]
    pub up: String,
}

impl DaylightArgs {
    pub fn daylight(&self) -> Result<Option<manylights::light::sunsky::SunSky>> {
        use manylights::light::sunsky::{daylight, Up};
        if self.sun.is_none() && self.sky.is_none() {
            return Ok(None);
        }
        let up = match self.up.as_str() {
            "y" | "Y" => Up::Y,
            "z" | "Z" => Up::Z,
            other => anyhow::bail!("--up '{other}': expected y or z"),
        };
        Ok(Some(
            daylight(self.sun.as_deref(), self.sky, up).map_err(anyhow::Error::msg)?,
        ))
    }
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene file (.xml, .obj, .ply, .gltf/.glb, .pbrt).
    scene: PathBuf,
    #[command(flatten)]
    daylight: DaylightArgs,
    /// Do not light a scene without emitters with the default white sky (glTF).
    #[arg(long)]
    no_default_sky: bool,
    /// Camera to render, by name (glTF) [default: the first].
    #[arg(long)]
    camera: Option<String>,
    /// Output image; both NAME.exr and NAME.png are written [default: SCENE-NAME.exr here].
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Render on Ray, its passes spread over the cluster at ADDRESS (HOST:PORT), or over
    /// N local workers with `local:N`: the same image as here, bit for bit. Runs the
    /// Python package's `manylights.distributed` (pip install
    /// "./crates/manylights-py[distributed]") with $MANYLIGHTS_PYTHON [default: python3];
    /// the scene must be at the same path on every machine, or sent with --ship.
    #[arg(long, value_name = "ADDRESS")]
    ray: Option<String>,
    /// With --ray: send the scene's folder to the workers through Ray's object store (for
    /// machines that do not share its path).
    #[arg(long, requires = "ray")]
    ship: bool,
    /// Samples per pixel [default: the scene's]; a many-light method's gather points per
    /// pixel and pass.
    #[arg(long)]
    spp: Option<u32>,
    /// Image size WIDTHxHEIGHT [default: the scene's].
    #[arg(long, value_name = "WxH")]
    res: Option<String>,
    /// Integrator: auto (the automatic many-light pipeline: choose only --quality or
    /// --time), scene (the scene file's own, with its sample count), path (reference path
    /// tracer), direct, ir (instant radiosity, brute-force sum), lightcuts, slc (stochastic
    /// lightcuts), mdlc (multidimensional lightcuts), mrcs (matrix row-column sampling),
    /// lightslice, visclust (visibility clustering), kmeans-vis (clustered visibility)
    /// [default: auto].
    #[arg(long)]
    integrator: Option<String>,
    /// auto: preview, draft, good or final (see the README's table) [default: good].
    #[arg(long)]
    quality: Option<String>,
    /// Render until SECONDS of wall time are spent (loading excluded), the last pass sized
    /// to end on it.
    #[arg(long, value_name = "SECONDS")]
    time: Option<f64>,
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

/// The many-light methods' options [defaults: the library's].
#[derive(clap::Args, Clone)]
struct IrArgs {
    /// Virtual lights per pass [default: 10000].
    #[arg(long, help_heading = "Instant radiosity")]
    vpls: Option<usize>,
    /// Independent sets of virtual lights, averaged (the image converges as they grow);
    /// for path and direct, sets of --spp samples [default: 1].
    #[arg(long, help_heading = "Instant radiosity")]
    passes: Option<u32>,
    /// Bound on the geometry term: auto (the virtual-light density, relaxing as lights
    /// grow; with --compensate down to 1/80 of it from 4k lights on, as compensation
    /// restores what is cut), off, or a value in 1/m² [default: auto].
    #[arg(long, help_heading = "Instant radiosity")]
    clamp: Option<String>,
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
    /// Direct light from virtual lights (vpl) or from the emitters themselves (emitters)
    /// [default: vpl; with auto, its pilot chooses where many emitters light the scene].
    #[arg(long, help_heading = "Instant radiosity")]
    direct: Option<String>,
    /// Lightcuts, slc, mdlc: relative error threshold of a cut (Weber's law) [default:
    /// 0.02].
    #[arg(long, help_heading = "Lightcuts")]
    error: Option<f32>,
    /// Lightcuts: largest cut (clusters per gather point) [default: 1000; slc: 64, where a
    /// small cut gives about the same error in a quarter to a half of the time].
    #[arg(long, help_heading = "Lightcuts")]
    max_cut: Option<usize>,
    /// Lightcuts: full cuts every 4 pixels only, cheaper cuts guided by theirs between them
    /// (reconstruction cuts, Walter et al. 2005): about 2× faster (1.7–2.4× in `bench
    /// lightcuts`), but shadows and lights smaller than 4 pixels can be missed.
    #[arg(long, help_heading = "Lightcuts")]
    reconstruct: bool,
    /// Matrix methods: sampled rows (LightSlice: slices of the image, one row each)
    /// [default: 300].
    #[arg(long, help_heading = "Matrix methods")]
    rows: Option<usize>,
    /// Matrix methods: clusters — representative columns (mrcs, lightslice) or shadow
    /// rays (visclust, kmeans-vis) per gather point [default: 900].
    #[arg(long, help_heading = "Matrix methods")]
    columns: Option<usize>,
    /// mrcs: choose rows and columns automatically for a budget, time:SECONDS (the solve's
    /// wall time) or error:RELATIVE (predicted error of the image sum), instead of
    /// --rows/--columns.
    #[arg(long, value_name = "KIND:VALUE", help_heading = "Matrix methods")]
    budget: Option<String>,
}

impl RenderArgs {
    /// `manylights.load`'s keywords for what was given, as JSON (for --ray).
    fn load_json(&self) -> Result<serde_json::Value> {
        let params: serde_json::Map<String, serde_json::Value> = parse_defines(&self.define)?
            .into_iter()
            .map(|(k, v)| (k, v.into()))
            .collect();
        Ok(serde_json::json!({
            "params": params,
            "camera": self.camera,
            "no_default_sky": self.no_default_sky,
            "sun": self.daylight.sun,
            "sky": self.daylight.sky,
            "up": self.daylight.up,
        }))
    }

    /// The library's options for what was given.
    fn options(&self) -> Result<Options> {
        let ir = &self.ir;
        Ok(Options {
            integrator: self.integrator.clone(),
            quality: self.quality.clone(),
            resolution: self.res.as_deref().map(parse_res).transpose()?,
            spp: self.spp,
            seed: Some(self.seed),
            threads: Some(self.threads),
            max_depth: self.max_depth,
            sampler: self.sampler.clone(),
            time: self.time,
            vpls: ir.vpls,
            passes: ir.passes,
            clamp: ir.clamp.clone(),
            compensate: ir.compensate,
            vsl: ir.vsl,
            vpl_rejection: ir.vpl_rejection,
            direct: ir.direct.clone(),
            error: ir.error,
            max_cut: ir.max_cut,
            reconstruct: ir.reconstruct,
            rows: ir.rows,
            columns: ir.columns,
            budget: ir.budget.clone(),
        })
    }
}

/// A settings error with its options spelled as flags (`--max-cut`).
pub fn flag(e: SettingsError) -> anyhow::Error {
    anyhow::anyhow!(e.describe(&|n| format!("--{n}")))
}

/// Raised by Ctrl-C: the render stops between tiles and nothing is written.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn cmd_render(args: RenderArgs) -> Result<()> {
    let (exr_path, png_path) = outputs(args.output.as_deref(), &args.scene)?;
    let options = args.options()?;
    if let Some(address) = &args.ray {
        let ray = commands::OnRay {
            address,
            ship: args.ship,
            exposure: args.exposure,
            quiet: args.quiet,
        };
        return commands::render_on_ray(&args.scene, &ray, &options, &args.load_json()?, &exr_path);
    }
    let load = LoadOptions {
        params: parse_defines(&args.define)?,
        no_default_sky: args.no_default_sky,
        camera: args.camera.clone(),
        daylight: args.daylight.daylight()?,
    };
    let t0 = std::time::Instant::now();
    let scene = scene::load(&args.scene, &load)?;
    let load_s = t0.elapsed().as_secs_f64();
    print_warnings(&scene.warnings, args.quiet);
    let settings = options.settings(&scene).map_err(flag)?;
    let session = Session::prepare(&scene, settings).map_err(|e| match e {
        SessionError::Settings(s) => flag(s),
        e => e.into(),
    })?;
    let bar = summary::progress_bar(args.quiet);
    let progress = |p: &Progress| summary::show_progress(&bar, p);
    let (film, report) = session.render_with_report(&progress, &INTERRUPTED)?;
    bar.finish_and_clear();
    if film.cancelled {
        anyhow::bail!(
            "interrupted after {:.1} s: nothing written ({} not touched)",
            film.seconds,
            exr_path.display()
        );
    }
    film.write_exr(&exr_path)?;
    film.write_png(&png_path, args.exposure)?;
    let cut_png = summary::write_cut_map(&session, &film, &exr_path)?;
    if !args.quiet {
        summary::print(&session, &film, report.as_ref(), load_s);
        if let Some((p, max)) = cut_png {
            eprintln!(
                "cut sizes (false colour, log scale 1 … {max:.0}) written to {}",
                p.display()
            );
        }
        eprintln!("wrote {} and {}", exr_path.display(), png_path.display());
    }
    Ok(())
}

/// `manylights bench …`: runs `manylights-bench` from beside this binary.
fn cmd_bench(args: &[String]) -> Result<()> {
    let exe = std::env::current_exe()?;
    let bench = exe.with_file_name(format!("manylights-bench{}", std::env::consts::EXE_SUFFIX));
    if !bench.exists() {
        anyhow::bail!(
            "{} is not built: cargo build --release -p manylights-bench",
            bench.display()
        );
    }
    let status = std::process::Command::new(&bench).args(args).status()?;
    std::process::exit(status.code().unwrap_or(1));
}

fn main() {
    let cli = Cli::parse();
    if let Cmd::Serve(a) = cli.cmd {
        // the service stops on Ctrl-C by itself, finishing its requests
        if let Err(e) = serve::cmd_serve(*a) {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
        return;
    }
    // a first Ctrl-C cancels the render between tiles; a second one ends the process
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    });
    let r = match cli.cmd {
        Cmd::Render(a) => cmd_render(*a),
        Cmd::Compare {
            image,
            reference,
            error_map,
        } => commands::cmd_compare(&image, &reference, error_map.as_deref()),
        Cmd::Convert {
            input,
            output,
            exposure,
            downsample,
        } => commands::cmd_convert(&input, &output, exposure, downsample),
        Cmd::Info {
            scene,
            define,
            daylight,
        } => commands::cmd_info(&scene, &define, &daylight),
        Cmd::Bench { args } => cmd_bench(&args),
        Cmd::Export(a) => commands::cmd_export(&a),
        Cmd::Serve(_) => unreachable!("served above"),
    };
    if let Err(e) = r {
        // one line: the chain of causes joined
        let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("error: {}", msg.join(": "));
        std::process::exit(if INTERRUPTED.load(Ordering::SeqCst) {
            130
        } else {
            1
        });
    }
}
