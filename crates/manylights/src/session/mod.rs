//! The render session: the one way anything renders. The CLI, the render service and the
//! Python package are thin shells over it.
//!
//! ```text
//! Settings ──► Session::prepare(scene, settings) ──► session.render(progress, cancel) ──► Film
//! ```
//!
//! [`Settings`] are typed and validated here, not in a front end: the method and its
//! options ([`Method`]), the image size, samples per pixel, seed, threads, path depth,
//! sampler and an optional time budget. Front ends that receive names and values (command
//! lines, JSON, keyword arguments) fill an [`Options`] and turn it into settings with
//! [`Options::settings`], which rejects what does not apply with a [`SettingsError`]
//! naming the option and the value.
//!
//! ```
//! use manylights::scene::{self, LoadOptions};
//! use manylights::session::{Options, Session};
//! use std::sync::atomic::AtomicBool;
//!
//! let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cbox/cbox.xml");
//! let scene = scene::load(&path, &LoadOptions::default()).unwrap();
//! let options = Options {
//!     integrator: Some("lightcuts".into()),
//!     vpls: Some(2_000),
//!     resolution: Some((32, 32)),
//!     spp: Some(1),
//!     ..Default::default()
//! };
//! let session = Session::prepare(&scene, options.settings(&scene).unwrap()).unwrap();
//! let film = session.render(&|p| eprintln!("{:.0}%", 100.0 * p.fraction()), &AtomicBool::new(false)).unwrap();
//! assert_eq!((film.rgb.width, film.rgb.height), (32, 32));
//! assert!(film.aov("cut.Y").is_some());
//! ```

mod options;

pub use options::{check_resolution, Options, SettingsError, INTEGRATORS, MAX_PIXELS, MAX_SIDE};

use crate::camera::Camera;
use crate::film::{Accumulator, Film};
use crate::manylight::pass::PassPlan;
use crate::manylight::{ManyLightOptions, ManyLightReport};
use crate::reference::PathTracer;
use crate::render::{Isolated, RayPass};
use crate::sampling::SamplerKind;
use crate::scene::Scene;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What renders the image.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// The reference path tracer (next-event estimation, MIS, Russian roulette).
    Path,
    /// Direct light only: the path tracer with paths of two segments.
    Direct,
    /// A many-light method: its virtual lights and the solver that sums them.
    ManyLight(ManyLightOptions),
}

impl Method {
    /// The integrator name (`path`, `direct`, `ir`, `lightcuts`, `slc`, `mdlc`, `mrcs`,
    /// `lightslice`, `visclust`, `kmeans-vis`).
    pub fn name(&self) -> &'static str {
        match self {
            Method::Path => "path",
            Method::Direct => "direct",
            Method::ManyLight(m) => m.solver.name(),
        }
    }

    /// The name with the options that change what is estimated (`mdlc+comp`, `ir+vsl`…).
    pub fn label(&self) -> String {
        let mut s = self.name().to_string();
        if let Method::ManyLight(m) = self {
            let l = &m.lights;
            for (on, tag) in [
                (l.vsl, "+vsl"),
                (l.compensate, "+comp"),
                (l.rejection.is_some(), "+rej"),
            ] {
                if on {
                    s += tag;
                }
            }
        }
        s
    }
}

/// Everything a render is told, typed. `None` fields take the scene's value.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub method: Method,
    /// Image size (the field of view is kept along the scene's axis).
    pub resolution: Option<(usize, usize)>,
    /// Samples per pixel per pass (the path tracer's samples, a many-light method's gather
    /// points).
    pub spp: Option<u32>,
    /// Seed of every sample sequence: equal seeds give equal images.
    pub seed: u64,
    /// Worker threads; 0: all cores.
    pub threads: usize,
    /// Longest path in segments (Mitsuba's `max_depth`; -1: unlimited).
    pub max_depth: Option<i32>,
    /// Random numbers; None: the scene's sampler, Sobol where it names none.
    pub sampler: Option<SamplerKind>,
    /// Wall-clock budget in seconds: passes are rendered until it is spent (at least one;
    /// a many-light method's `passes` is then the most it renders).
    pub time: Option<f64>,
    /// Side of the square tiles the image is cut into.
    pub tile_size: usize,
}

impl Settings {
    /// Settings for `method` with the scene's values for everything else.
    pub fn new(method: Method) -> Settings {
        Settings {
            method,
            resolution: None,
            spp: None,
            seed: 0,
            threads: 0,
            max_depth: None,
            sampler: None,
            time: None,
            tile_size: 16,
        }
    }

    /// Checks every value (see [`SettingsError`]).
    pub fn validate(&self) -> Result<(), SettingsError> {
        options::validate(self)
    }
}

/// Where a render stands, given to the progress callback after each tile.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Work done and in all (tiles over the passes, a time budget's share in its units).
    pub done: u64,
    pub total: u64,
    /// The pass being rendered (from 0) and how many are planned (None: until a time
    /// budget is spent).
    pub pass: u32,
    pub passes: Option<u32>,
    pub elapsed: f64,
    /// Seconds left, estimated from the rate so far (None before the first tile).
    pub eta: Option<f64>,
}

impl Progress {
    /// Done over total, 0 … 1.
    pub fn fraction(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            (self.done as f64 / self.total as f64).min(1.0)
        }
    }
}

/// Why a session could not be prepared or run.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// A many-light method on a scene whose emitters give no light.
    #[error("the scene has no emitters: '{method}' has no light to turn into virtual lights (use --integrator path, which renders it black)")]
    NoLights { method: &'static str },
    /// Geometry that loading should have repaired is not finite.
    #[error("the scene's geometry is not finite (bounds {0}); it cannot be rendered")]
    Geometry(String),
    #[error("cannot start {0} threads: {1}")]
    Threads(usize, String),
}

/// A render prepared for a scene: the settings resolved against it (camera at the asked
/// resolution, samples, depth, sampler), checked, ready to run any number of times.
pub struct Session<'s> {
    scene: &'s Scene,
    settings: Settings,
    camera: Camera,
    spp: u32,
    max_depth: i32,
    sampler: SamplerKind,
}

/// The most passes a time budget may run (each pass's work is its own).
const MAX_TIMED_PASSES: u32 = 1 << 16;

impl<'s> Session<'s> {
    /// Resolves `settings` against `scene` and checks both: a settings error, a many-light
    /// method on a scene without light, or geometry that is not finite is an error here,
    /// not a black image later.
    pub fn prepare(scene: &'s Scene, settings: Settings) -> Result<Session<'s>, SessionError> {
        settings.validate()?;
        let b = scene.geometry.bounds;
        if !(b.min.is_finite() && b.max.is_finite()) && scene.geometry.triangle_count() > 0 {
            return Err(SessionError::Geometry(format!("{:?} – {:?}", b.min, b.max)));
        }
        if let Method::ManyLight(m) = &settings.method {
            let lights = &scene.lights;
            let emits = (0..lights.len()).any(|i| {
                lights
                    .power(crate::geometry::LightId(i as u32))
                    .max_element()
                    > 0.0
            });
            if !emits {
                return Err(SessionError::NoLights {
                    method: m.solver.name(),
                });
            }
        }
        let camera = match settings.resolution {
            Some((w, h)) if (w, h) != (scene.camera.width, scene.camera.height) => {
                scene.camera.with_resolution(w, h)
            }
            _ => scene.camera.clone(),
        };
        Ok(Session {
            scene,
            spp: settings.spp.unwrap_or(scene.spp).max(1),
            max_depth: match settings.method {
                Method::Direct => 2,
                _ => settings.max_depth.unwrap_or(scene.integrator.max_depth),
            },
            sampler: settings
                .sampler
                .or(scene.integrator.sampler)
                .unwrap_or(SamplerKind::Sobol),
            camera,
            settings,
        })
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The camera the session renders through (the scene's at the settings' resolution).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Samples (gather points) per pixel per pass.
    pub fn spp(&self) -> u32 {
        self.spp
    }

    pub fn sampler(&self) -> SamplerKind {
        self.sampler
    }

    /// Longest path in segments (-1: unlimited).
    pub fn max_depth(&self) -> i32 {
        self.max_depth
    }

    /// Renders. `progress` is called after each tile; raising `cancel` stops the render
    /// between tiles, and the film returned then says so (see [`Film::cancelled`]).
    pub fn render(
        &self,
        progress: &(dyn Fn(&Progress) + Sync),
        cancel: &AtomicBool,
    ) -> Result<Film, SessionError> {
        self.render_with_report(progress, cancel).map(|(f, _)| f)
    }

    /// [`Session::render`], with a many-light method's figures (virtual lights, clamp,
    /// cuts, trees; `None` for the path tracer).
    pub fn render_with_report(
        &self,
        progress: &(dyn Fn(&Progress) + Sync),
        cancel: &AtomicBool,
    ) -> Result<(Film, Option<ManyLightReport>), SessionError> {
        let t0 = Instant::now();
        let s = &self.settings;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(s.threads)
            .build()
            .map_err(|e| SessionError::Threads(s.threads, e.to_string()))?;
        let (w, h) = (self.camera.width, self.camera.height);
        let planned = match &s.method {
            Method::ManyLight(m) => m.lights.passes.max(1),
            _ => 1,
        };
        let max_passes = if s.time.is_some() {
            match &s.method {
                Method::ManyLight(m) if m.lights.passes > 1 => m.lights.passes,
                _ => MAX_TIMED_PASSES,
            }
        } else {
            planned
        };
        // the layout of sample indices follows the passes the render may run
        let layout_passes = max_passes;
        let mut acc = Accumulator::new(w, h);
        let mut report = ManyLightReport::default();
        let many = match &s.method {
            Method::ManyLight(m) => Some(m),
            _ => None,
        };
        let tracer = Isolated::new(PathTracer {
            max_depth: self.max_depth,
            ..PathTracer::from_scene(self.scene)
        });
        let mut pass = 0;
        let mut pass_seconds = 0f64;
        let cancelled = loop {
            if cancel.load(Ordering::Relaxed) {
                break true;
            }
            let tp = Instant::now();
            let report_progress = |done: u64, total: u64| {
                let elapsed = t0.elapsed().as_secs_f64();
                let (d, t, eta) = match s.time {
                    // a budget: the time is the work
                    Some(budget) => {
                        let frac = (elapsed / budget).min(1.0);
                        (
                            (frac * 1000.0) as u64,
                            1000,
                            Some((budget - elapsed).max(0.0)),
                        )
                    }
                    None => {
                        let d = pass as u64 * total + done;
                        let t = max_passes as u64 * total;
                        let eta = (d > 0).then(|| elapsed * (t - d.min(t)) as f64 / d as f64);
                        (d, t, eta)
                    }
                };
                progress(&Progress {
                    done: d,
                    total: t,
                    pass,
                    passes: s.time.is_none().then_some(max_passes),
                    elapsed,
                    eta,
                });
            };
            // (what the workers read for every sample is isolated on cache lines of its own:
            // see `render::Isolated`)
            let image = match many {
                Some(m) => {
                    let plan = Isolated::new(PassPlan {
                        scene: self.scene,
                        camera: &self.camera,
                        options: m,
                        spp: self.spp,
                        seed: s.seed,
                        sampler: self.sampler,
                        passes: layout_passes,
                        max_depth: self.max_depth,
                        tile_size: s.tile_size,
                    });
                    pool.install(|| plan.render(pass, &mut report, &report_progress, cancel))
                }
                None => {
                    let ray_pass = Isolated::new(RayPass {
                        scene: self.scene,
                        camera: &self.camera,
                        integrator: &**tracer,
                        spp: self.spp,
                        seed: s.seed,
                        sampler: self.sampler,
                        pass,
                        tile_size: s.tile_size,
                    });
                    pool.install(|| ray_pass.render(&report_progress, cancel))
                }
            };
            let complete = image.complete;
            acc.add(image);
            if !complete {
                break true;
            }
            pass += 1;
            pass_seconds = pass_seconds.max(tp.elapsed().as_secs_f64());
            if pass >= max_passes {
                break false;
            }
            if let Some(budget) = s.time {
                // stop where another pass would overrun the budget
                if t0.elapsed().as_secs_f64() + pass_seconds > budget {
                    break false;
                }
            }
        };
        let passes = acc.passes();
        let stats = acc.stats;
        let (rgb, aovs) = acc.finish(many.is_some() || passes > 1);
        if many.is_some() {
            report.clamped_fraction =
                crate::manylight::pass::clamped_fraction(report.clamped_fraction, &rgb, passes);
            if let Some(cut) = aovs.iter().find(|a| a.name == "cut.Y") {
                let (mut csum, mut cmax) = (0f64, 0f32);
                for c in &cut.data {
                    csum += *c as f64;
                    cmax = cmax.max(*c);
                }
                report.mean_cut = csum / (w * h).max(1) as f64;
                report.max_cut = cmax;
            }
        }
        let seconds = t0.elapsed().as_secs_f64();
        let spp = self.spp * passes.max(1);
        let metadata = vec![
            ("scene".to_string(), self.scene.source.display().to_string()),
            ("integrator".to_string(), s.method.label()),
            ("spp".to_string(), spp.to_string()),
            ("passes".to_string(), passes.to_string()),
            ("sampler".to_string(), self.sampler.name().to_string()),
            ("seconds".to_string(), format!("{seconds:.3}")),
            ("seed".to_string(), s.seed.to_string()),
            (
                "renderer".to_string(),
                format!("manylights {}", env!("CARGO_PKG_VERSION")),
            ),
        ];
        Ok((
            Film {
                rgb,
                aovs,
                metadata,
                spp,
                passes,
                seconds,
                stats,
                cancelled,
            },
            many.map(|_| report),
        ))
    }
}
