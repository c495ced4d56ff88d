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
mod pilot;

pub use options::{
    check_resolution, Options, SettingsError, INTEGRATORS, MANY_LIGHT_INTEGRATORS, MAX_PIXELS,
    MAX_SIDE,
};

use crate::auto::{self, Choice, Quality};
use crate::camera::Camera;
use crate::film::{Accumulator, Film, PassImage};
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
    /// The automatic pipeline at a quality level (see [`crate::auto`]): MDLC with
    /// compensation, its settings fixed inside the renderer.
    Auto(Quality),
}

impl Method {
    /// The integrator name (`path`, `direct`, `ir`, `lightcuts`, `slc`, `mdlc`, `mrcs`,
    /// `lightslice`, `visclust`, `kmeans-vis`).
    pub fn name(&self) -> &'static str {
        match self {
            Method::Path => "path",
            Method::Direct => "direct",
            Method::ManyLight(m) => m.solver.name(),
            Method::Auto(_) => "auto",
        }
    }

    /// The name with the options that change what is estimated (`mdlc+comp`, `ir+vsl`…).
    pub fn label(&self) -> String {
        if let Method::Auto(q) = self {
            return format!("auto ({})", q.name());
        }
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
    /// The path tracer's passes (independent sets of `spp` samples, averaged: `spp` ×
    /// `passes` in all; None: one). A many-light method's are in its options.
    pub passes: Option<u32>,
    /// How direct light reaches the automatic pipeline's gather points: from virtual lights
    /// like the rest (`Vpl`) or from the emitters, sampled through the light tree
    /// ([`auto::DIRECT_SAMPLES`] per gather point; virtual lights then carry the indirect
    /// light). None: its pilot decides where the scene has many emitters. A named
    /// many-light method takes this in its own options.
    pub direct: Option<crate::vpl::generate::DirectMode>,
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
            passes: None,
            direct: None,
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
    /// Passes asked of a render with a time budget, whose passes are not planned.
    #[error("a render with a time budget has no planned passes to render one by one (give spp and passes instead of time)")]
    Budget,
    #[error("pass {index} does not exist: the render has {passes} passes (0 … {})", passes - 1)]
    Pass { index: u32, passes: u32 },
    #[error("passes {got:?} given to merge, where the render has passes 0 … {} once each", planned - 1)]
    Passes { got: Vec<u32>, planned: u32 },
    #[error("pass {index} is {}x{}, the render {}x{}", got.0, got.1, want.0, want.1)]
    PassSize {
        index: u32,
        got: (usize, usize),
        want: (usize, usize),
    },
}

/// One pass of a render, as [`Session::render_pass`] returns it for [`Session::merge`].
pub struct PassOutput {
    pub index: u32,
    /// Samples (gather points) per pixel it took.
    pub spp: u32,
    pub image: PassImage,
    /// Its many-light figures (empty for the path tracer).
    pub report: ManyLightReport,
    pub seconds: f64,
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
    /// The many-light method each pass runs (the automatic pipeline's, resolved); None:
    /// the path tracer.
    many: Option<ManyLightOptions>,
    /// What preparing decided that the film should say (the automatic pipeline's choice).
    notes: Vec<String>,
    /// Seconds the automatic pipeline's pilot took in `prepare`: part of the render's time
    /// (and of its budget).
    pilot_seconds: f64,
}

/// The most passes a time budget may run (each pass's work is its own).
pub(crate) const MAX_TIMED_PASSES: u32 = 1 << 16;

/// How many passes a render runs and what each takes: samples (gather points) per pixel,
/// and for the automatic pipeline under a time budget, virtual lights. Without a budget:
/// the planned passes, each of `full` samples (and the method's lights). With one: a first
/// pass of a quarter of them measures what a pass costs — a part that grows with the lights
/// (tracing them, their trees: measured), a part that grows with the samples (fitted to
/// the last two passes of different sizes, else the rest of the last one) — then passes of
/// `full` while one fits in the time left, and a last one sized to end on the budget. The
/// automatic pipeline also sizes its light sets: a pass's lights may take at most a
/// quarter of a full pass and of the time left, so that a short budget or a small image
/// is not spent tracing lights.
struct Schedule {
    budget: Option<f64>,
    max_passes: u32,
    full: u32,
    /// The automatic pipeline's lights per pass (its preset's), which a budget may lower.
    lights: Option<usize>,
}

/// One pass's size.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PassSize {
    spp: u32,
    /// Virtual lights (None: the method's own).
    vpls: Option<usize>,
}

/// What a finished pass cost: its size, seconds in all, and seconds spent on its lights.
struct PassCost {
    size: PassSize,
    seconds: f64,
    fixed: f64,
}

/// The fewest virtual lights the automatic pipeline gives a pass.
const MIN_PASS_LIGHTS: usize = 5_000;

impl Schedule {
    fn new(s: &Settings, many: Option<&ManyLightOptions>, full: u32) -> Schedule {
        let planned = many
            .map_or(s.passes.unwrap_or(1), |m| m.lights.passes)
            .max(1);
        let max_passes = match (s.time, &s.method) {
            (None, _) => planned,
            // an expert's passes are the most a budget may run; the automatic pipeline's
            // and the path tracer's passes only serve the budget
            (Some(_), Method::ManyLight(_)) if planned > 1 => planned,
            (Some(_), _) => MAX_TIMED_PASSES,
        };
        let lights = match (s.time, &s.method, many) {
            (Some(_), Method::Auto(_), Some(m)) => Some(m.lights.vpls),
            _ => None,
        };
        Schedule {
            budget: s.time,
            max_passes,
            full: full.max(1),
            lights,
        }
    }

    fn first(&self) -> PassSize {
        match self.budget {
            Some(_) => PassSize {
                spp: self.full.div_ceil(4),
                vpls: self.lights.map(|v| (v / 4).max(MIN_PASS_LIGHTS.min(v))),
            },
            None => PassSize {
                spp: self.full,
                vpls: None,
            },
        }
    }

    /// The next pass's size after the passes of `history`, with `elapsed` seconds of the
    /// render gone; None: the render is done.
    fn next(&self, history: &[PassCost], elapsed: f64) -> Option<PassSize> {
        if history.len() as u32 >= self.max_passes {
            return None;
        }
        let Some(budget) = self.budget else {
            return Some(PassSize {
                spp: self.full,
                vpls: None,
            });
        };
        let left = budget - elapsed;
        let last = history.last()?;
        // seconds per sample: the part of a pass that is not its lights, fitted to the last
        // two passes with different samples, else the last one's
        let rest = |c: &PassCost| (c.seconds - c.fixed).max(0.0);
        let n1 = last.size.spp as f64;
        let b = match history.iter().rev().find(|c| c.size.spp != last.size.spp) {
            Some(c0) => (rest(last) - rest(c0)) / (n1 - c0.size.spp as f64),
            None => rest(last) / n1,
        }
        .max(1e-9);
        // the lights' seconds: the last pass's, or per light where their number may change
        let (vpls, lights_s) = match (self.lights, last.size.vpls) {
            (Some(most), Some(v)) => {
                let per = last.fixed / v.max(1) as f64;
                let cap = (b * self.full as f64 / 3.0).min(0.25 * left) / per.max(1e-12);
                let v = (cap as usize).clamp(MIN_PASS_LIGHTS.min(most), most);
                (Some(v), per * v as f64)
            }
            _ => (None, last.fixed),
        };
        let fits = ((left - lights_s) / b).floor();
        if fits >= self.full as f64 {
            Some(PassSize {
                spp: self.full,
                vpls,
            })
        } else if fits >= 1.0 {
            Some(PassSize {
                spp: fits as u32,
                vpls,
            })
        } else {
            None
        }
    }
}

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
        let emits = scene.lights.emit();
        // where the sky comes in through openings, it is sampled through them
        crate::scene::openings::sky_guides(scene);
        if let (Method::ManyLight(m), false) = (&settings.method, emits) {
            return Err(SessionError::NoLights {
                method: m.solver.name(),
            });
        }
        let camera = match settings.resolution {
            Some((w, h)) if (w, h) != (scene.camera.width, scene.camera.height) => {
                scene.camera.with_resolution(w, h)
            }
            _ => scene.camera.clone(),
        };
        // the automatic pipeline's settings are its own: neither the scene's sample count
        // nor its sampler (Mitsuba files always name one) weaken them; a scene without
        // light is path traced (black)
        let mut notes = Vec::new();
        let t_pilot = Instant::now();
        let mut pilot_seconds = 0.0;
        let (many, spp, sampler) = match &settings.method {
            Method::Auto(q) => {
                let p = q.preset();
                let mut many = emits.then(|| p.options());
                if let (Some(m), Some(d)) = (&mut many, settings.direct) {
                    auto::set_direct(m, d);
                }
                let mut spp = settings.spp.unwrap_or(if emits { p.gather } else { 1 });
                // where much of the image is glossy or many emitters light it, a pilot
                // chooses the path tracer or where direct light comes from (not when the
                // samples per pixel or the direct light were given: then they were chosen)
                if emits && settings.spp.is_none() {
                    match pilot::run(scene, &settings, &camera, *q) {
                        Some((Choice::Path { spp: n }, note)) => {
                            many = None;
                            spp = n;
                            notes.push(note);
                        }
                        Some((Choice::ManyLight { direct }, note)) => {
                            if let Some(m) = &mut many {
                                auto::set_direct(m, direct);
                            }
                            if !note.is_empty() {
                                notes.push(note);
                            }
                        }
                        None => {}
                    }
                    // a budget must hold its first pass (a quarter of the level's gather
                    // points and lights, as `Schedule::first`): where it would not, the
                    // path tracer, whose passes are as small as need be, takes the budget
                    // (the measure, on the image's middle, runs 20–40% high on the boxes:
                    // hence 1.2, not 1)
                    if let (Some(budget), Some(_)) = (settings.time, &many) {
                        let lights = (p.vpls / 4).max(MIN_PASS_LIGHTS.min(p.vpls));
                        let first = pilot::first_pass_seconds(
                            scene,
                            &settings,
                            &camera,
                            *q,
                            spp.div_ceil(4),
                            lights,
                            0.5 * budget,
                        );
                        if let Some(m) = first.filter(|&m| m > 1.2 * budget) {
                            many = None;
                            spp = auto::PATH_PASS_SPP;
                            notes.push(if m.is_finite() {
                                format!("auto path traced: a first many-light pass takes about {m:.1} s here, more than the {budget} s asked for allows")
                            } else {
                                format!("auto path traced: a first many-light pass takes more than {:.1} s here, more than the {budget} s asked for allows", 8.0 * budget)
                            });
                        }
                    }
                    pilot_seconds = t_pilot.elapsed().as_secs_f64();
                }
                (many, spp, settings.sampler.unwrap_or(SamplerKind::Sobol))
            }
            m => (
                match m {
                    Method::ManyLight(o) => Some(o.clone()),
                    _ => None,
                },
                settings.spp.unwrap_or(scene.spp),
                settings
                    .sampler
                    .or(scene.integrator.sampler)
                    .unwrap_or(SamplerKind::Sobol),
            ),
        };
        Ok(Session {
            scene,
            spp: spp.max(1),
            max_depth: match settings.method {
                Method::Direct => 2,
                _ => settings.max_depth.unwrap_or(scene.integrator.max_depth),
            },
            sampler,
            camera,
            many,
            settings,
            notes,
            pilot_seconds,
        })
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// What the automatic pipeline decided, as sentences (the film carries them too).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Settings that render this session's image again without deciding anything: the
    /// automatic pipeline's choice made explicit (the path tracer at its samples, or the
    /// many-light pipeline at its gather points, either way without a pilot). Where a render
    /// is split across machines, each prepares these, so that all render the same method.
    pub fn pinned(&self) -> Settings {
        match (&self.settings.method, &self.many) {
            (Method::Auto(_), None) => Settings {
                method: Method::Path,
                spp: Some(self.spp),
                sampler: Some(self.sampler),
                max_depth: Some(self.max_depth),
                ..self.settings.clone()
            },
            (Method::Auto(_), Some(m)) => Settings {
                spp: Some(self.spp),
                direct: Some(m.lights.direct),
                ..self.settings.clone()
            },
            _ => self.settings.clone(),
        }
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

    /// The many-light method each pass runs (for `auto`, the one it chose); None: the
    /// path tracer.
    pub fn many_light(&self) -> Option<&ManyLightOptions> {
        self.many.as_ref()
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
        self.render_watched(progress, cancel, &|_, _| {})
    }

    /// [`Session::render_with_report`], calling `pass_done` after each complete pass with
    /// the mean of the passes so far and how many they are: a progressive render's
    /// preview, as the render service shows it.
    pub fn render_watched(
        &self,
        progress: &(dyn Fn(&Progress) + Sync),
        cancel: &AtomicBool,
        pass_done: &dyn Fn(&crate::image::Image, u32),
    ) -> Result<(Film, Option<ManyLightReport>), SessionError> {
        // the pilot's time is the render's: in its seconds, and spent from its budget
        let t0 = Instant::now()
            .checked_sub(std::time::Duration::from_secs_f64(self.pilot_seconds))
            .unwrap_or_else(Instant::now);
        let s = &self.settings;
        let pool = self.pool()?;
        let (w, h) = (self.camera.width, self.camera.height);
        let schedule = self.schedule();
        let mut acc = Accumulator::new(w, h);
        let mut report = ManyLightReport::default();
        let mut pass = 0;
        let mut size = schedule.first();
        let mut spp_total = 0u32;
        let mut history: Vec<PassCost> = Vec::new();
        let mut notes = self.notes.clone();
        let cancelled = loop {
            if cancel.load(Ordering::Relaxed) {
                break true;
            }
            let tp = Instant::now();
            let fixed_before = report.generate_seconds + report.tree_seconds;
            let image = self.run_pass(
                &pool,
                &schedule,
                pass,
                size,
                t0,
                &mut report,
                progress,
                cancel,
            );
            let complete = image.complete;
            acc.add(image, size.spp as f64);
            if !complete {
                break true;
            }
            spp_total += size.spp;
            pass += 1;
            pass_done(&acc.mean(), pass);
            let seconds = tp.elapsed().as_secs_f64();
            let fixed = report.generate_seconds + report.tree_seconds - fixed_before;
            history.push(PassCost {
                size,
                seconds,
                fixed,
            });
            let elapsed = t0.elapsed().as_secs_f64();
            if let (Some(budget), 1) = (s.time, pass) {
                if elapsed > 1.5 * budget {
                    notes.push(format!(
                        "one pass takes {elapsed:.1} s here, more than the {budget} s asked for \
                         ({fixed:.1} s of it virtual lights and trees): this is the cheapest \
                         image the settings give"
                    ));
                }
            }
            match schedule.next(&history, elapsed) {
                Some(n) => size = n,
                None => break false,
            }
        };
        let spp = if acc.passes() > 0 {
            spp_total
        } else {
            size.spp
        };
        let seconds = t0.elapsed().as_secs_f64();
        Ok(self.finish(acc, report, spp, seconds, cancelled, notes))
    }

    /// The passes a render without a time budget runs (each of [`Session::spp`] samples);
    /// None with a budget, whose passes depend on the time they take.
    pub fn planned_passes(&self) -> Option<u32> {
        let schedule = self.schedule();
        schedule.budget.is_none().then_some(schedule.max_passes)
    }

    /// Renders pass `index` alone (of [`Session::planned_passes`]): a distributed render's
    /// unit of work. Each pass has virtual lights and samples of its own, fixed by the seed
    /// and its index, so that passes rendered anywhere and given to [`Session::merge`] make
    /// the image [`Session::render`] makes, bit for bit.
    pub fn render_pass(
        &self,
        index: u32,
        progress: &(dyn Fn(&Progress) + Sync),
        cancel: &AtomicBool,
    ) -> Result<PassOutput, SessionError> {
        let schedule = self.schedule();
        if schedule.budget.is_some() {
            return Err(SessionError::Budget);
        }
        let passes = schedule.max_passes;
        if index >= passes {
            return Err(SessionError::Pass { index, passes });
        }
        let t0 = Instant::now();
        let pool = self.pool()?;
        let mut report = ManyLightReport::default();
        let size = schedule.first();
        let image = self.run_pass(
            &pool,
            &schedule,
            index,
            size,
            t0,
            &mut report,
            progress,
            cancel,
        );
        Ok(PassOutput {
            index,
            spp: size.spp,
            image,
            report,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The film of passes rendered by [`Session::render_pass`] (anywhere, in any order):
    /// averaged in the order of their indices, as [`Session::render`] does. Every planned
    /// pass must be there once; `seconds` is the render's wall time.
    pub fn merge(
        &self,
        mut passes: Vec<PassOutput>,
        seconds: f64,
    ) -> Result<(Film, Option<ManyLightReport>), SessionError> {
        let planned = self.planned_passes().ok_or(SessionError::Budget)?;
        passes.sort_by_key(|p| p.index);
        let indices: Vec<u32> = passes.iter().map(|p| p.index).collect();
        if indices != (0..planned).collect::<Vec<u32>>() {
            return Err(SessionError::Passes {
                got: indices,
                planned,
            });
        }
        let (w, h) = (self.camera.width, self.camera.height);
        let mut acc = Accumulator::new(w, h);
        let mut report = ManyLightReport::default();
        let (mut spp, mut cancelled) = (0, false);
        for p in passes {
            if (p.image.image.width, p.image.image.height) != (w, h) {
                return Err(SessionError::PassSize {
                    index: p.index,
                    got: (p.image.image.width, p.image.image.height),
                    want: (w, h),
                });
            }
            cancelled |= !p.image.complete;
            spp += p.spp;
            report.merge(p.report);
            acc.add(p.image, p.spp as f64);
        }
        Ok(self.finish(acc, report, spp, seconds, cancelled, self.notes.clone()))
    }

    /// The passes this session's render runs and their sizes.
    fn schedule(&self) -> Schedule {
        Schedule::new(&self.settings, self.many.as_ref(), self.spp)
    }

    fn pool(&self) -> Result<rayon::ThreadPool, SessionError> {
        let n = self.settings.threads;
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| SessionError::Threads(n, e.to_string()))
    }

    /// Renders pass `pass` of `size` on `pool`, adding its figures to `report`.
    #[allow(clippy::too_many_arguments)]
    fn run_pass(
        &self,
        pool: &rayon::ThreadPool,
        schedule: &Schedule,
        pass: u32,
        size: PassSize,
        t0: Instant,
        report: &mut ManyLightReport,
        progress: &(dyn Fn(&Progress) + Sync),
        cancel: &AtomicBool,
    ) -> PassImage {
        let s = &self.settings;
        let many = self.many.as_ref();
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
                    let t = schedule.max_passes as u64 * total;
                    let eta = (d > 0).then(|| elapsed * (t - d.min(t)) as f64 / d as f64);
                    (d, t, eta)
                }
            };
            progress(&Progress {
                done: d,
                total: t,
                pass,
                passes: s.time.is_none().then_some(schedule.max_passes),
                elapsed,
                eta,
            });
        };
        // (what the workers read for every sample is isolated on cache lines of its own:
        // see `render::Isolated`)
        let sized = size.vpls.zip(many).map(|(vpls, m)| {
            let mut m = m.clone();
            m.lights.vpls = vpls;
            m
        });
        match sized.as_ref().or(many) {
            Some(m) => {
                let plan = Isolated::new(PassPlan {
                    scene: self.scene,
                    camera: &self.camera,
                    options: m,
                    spp: size.spp,
                    stride: self.spp,
                    seed: s.seed,
                    sampler: self.sampler,
                    passes: schedule.max_passes,
                    max_depth: self.max_depth,
                    tile_size: s.tile_size,
                });
                pool.install(|| plan.render(pass, report, &report_progress, cancel))
            }
            None => {
                let tracer = Isolated::new(PathTracer {
                    max_depth: self.max_depth,
                    ..PathTracer::from_scene(self.scene)
                });
                let ray_pass = Isolated::new(RayPass {
                    scene: self.scene,
                    camera: &self.camera,
                    integrator: &**tracer,
                    spp: size.spp,
                    stride: self.spp,
                    seed: s.seed,
                    sampler: self.sampler,
                    pass,
                    tile_size: s.tile_size,
                });
                pool.install(|| ray_pass.render(&report_progress, cancel))
            }
        }
    }

    /// The film of the passes in `acc` and the render's figures.
    fn finish(
        &self,
        acc: Accumulator,
        mut report: ManyLightReport,
        spp: u32,
        seconds: f64,
        cancelled: bool,
        notes: Vec<String>,
    ) -> (Film, Option<ManyLightReport>) {
        let s = &self.settings;
        let many = self.many.as_ref();
        let (w, h) = (self.camera.width, self.camera.height);
        let passes = acc.passes();
        let stats = acc.stats;
        let (rgb, aovs, predicted_rel_mse) = acc.finish(many.is_some() || passes > 1);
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
        let mut metadata = vec![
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
        if let Some(e) = predicted_rel_mse {
            metadata.push(("predicted relMSE".to_string(), format!("{e:.3e}")));
        }
        (
            Film {
                rgb,
                aovs,
                metadata,
                spp,
                passes,
                seconds,
                stats,
                cancelled,
                predicted_rel_mse,
                notes,
            },
            many.map(|_| report),
        )
    }
}
