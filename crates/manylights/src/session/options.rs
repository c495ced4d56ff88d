//! Settings as front ends receive them — names and values from a command line, a JSON
//! request or Python keywords — and their checks. [`Options::settings`] is the one place
//! where an option that does not apply, a value out of range or two options that cannot go
//! together become a [`SettingsError`] naming them.

use super::{Method, Settings};
use crate::auto::Quality;
use crate::manylight::{
    LightOptions, LightcutsOptions, ManyLightOptions, MdlcOptions, SlcOptions, SolverOptions,
};
use crate::sampling::SamplerKind;
use crate::scene::Scene;
use crate::solve::matrix;
use crate::vpl::{reject::Rejection, ClampSetting, DirectMode};

/// Why settings cannot be used. Each names the option (as the CLI spells it, without
/// the dashes; [`SettingsError::describe`] spells it as a front end does) and the value.
#[derive(Debug, Clone, PartialEq)]
pub enum SettingsError {
    UnknownIntegrator(String),
    Invalid {
        option: &'static str,
        value: String,
        expected: String,
    },
    /// An option given for an integrator it does not apply to.
    NotFor {
        option: &'static str,
        integrator: String,
        applies_to: &'static str,
    },
    /// Two options that cannot be used together: `option`, and `with` = `value`.
    Conflict {
        option: &'static str,
        with: &'static str,
        value: String,
        reason: &'static str,
    },
}

impl SettingsError {
    /// The option the error is about.
    pub fn option(&self) -> &'static str {
        match self {
            SettingsError::UnknownIntegrator(_) => "integrator",
            SettingsError::Invalid { option, .. }
            | SettingsError::NotFor { option, .. }
            | SettingsError::Conflict { option, .. } => option,
        }
    }

    /// The message with each option name as `name` spells it (`--max-cut` on a command
    /// line, `max_cut` as a keyword).
    pub fn describe(&self, name: &dyn Fn(&str) -> String) -> String {
        match self {
            SettingsError::UnknownIntegrator(i) => format!(
                "unknown {} '{i}' ({}, or scene: the scene file's own)",
                name("integrator"),
                INTEGRATORS.join(", ")
            ),
            SettingsError::Invalid {
                option,
                value,
                expected,
            } => format!("{} {value}: {expected}", name(option)),
            SettingsError::NotFor {
                option,
                integrator,
                applies_to,
            } => format!(
                "{} is for {applies_to}, not for {} {integrator}",
                name(option),
                name("integrator")
            ),
            SettingsError::Conflict {
                option,
                with,
                value,
                reason,
            } => format!(
                "{} cannot be used with {} {value}: {reason}",
                name(option),
                name(with)
            ),
        }
    }
}

impl std::fmt::Display for SettingsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe(&|n| n.to_string()))
    }
}

impl std::error::Error for SettingsError {}

fn invalid(option: &'static str, value: impl ToString, expected: impl ToString) -> SettingsError {
    SettingsError::Invalid {
        option,
        value: value.to_string(),
        expected: expected.to_string(),
    }
}

/// Largest image side and pixel count a render accepts (as the scene loaders do).
pub const MAX_SIDE: usize = 1 << 16;
pub const MAX_PIXELS: usize = 1 << 28;
/// Most virtual lights per pass.
pub const MAX_VPLS: usize = 100_000_000;
/// Most rows a matrix method samples (each costs a shadow ray per light).
pub const MAX_ROWS: usize = 100_000;

/// Settings by name, every field optional: what a front end was given. `None` (or `false`)
/// is "not given": the scene's value or the method's default.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Options {
    /// `auto` (the default), `path`, `direct`, `ir`, `lightcuts`, `slc`, `mdlc`, `mrcs`,
    /// `lightslice`, `visclust`, `kmeans-vis`, or `scene` (the scene file's own, with its
    /// sample count).
    pub integrator: Option<String>,
    /// The automatic pipeline's quality: `preview`, `draft`, `good` (the default), `final`.
    pub quality: Option<String>,
    pub resolution: Option<(usize, usize)>,
    pub spp: Option<u32>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub max_depth: Option<i32>,
    /// `sobol` or `independent`.
    pub sampler: Option<String>,
    /// Seconds.
    pub time: Option<f64>,
    // the many-light methods (instant radiosity)
    pub vpls: Option<usize>,
    pub passes: Option<u32>,
    /// `auto`, `off` or a geometry bound in 1/m².
    pub clamp: Option<String>,
    pub compensate: bool,
    pub vsl: bool,
    pub vpl_rejection: bool,
    /// `vpl` or `emitters`.
    pub direct: Option<String>,
    // cuts: lightcuts, slc, mdlc
    pub error: Option<f32>,
    pub max_cut: Option<usize>,
    pub reconstruct: bool,
    // matrix methods
    pub rows: Option<usize>,
    pub columns: Option<usize>,
    /// MRCS: `time:SECONDS` or `error:RELATIVE`.
    pub budget: Option<String>,
}

/// Every integrator's name: the automatic pipeline, the path tracers, then
/// [`MANY_LIGHT_INTEGRATORS`]. (`scene` is not one: it names the scene file's own.)
pub const INTEGRATORS: &[&str] = &[
    "auto",
    "path",
    "direct",
    "ir",
    "lightcuts",
    "slc",
    "mdlc",
    "mrcs",
    "lightslice",
    "visclust",
    "kmeans-vis",
];

/// The many-light methods an expert may name.
pub const MANY_LIGHT_INTEGRATORS: &[&str] = &[
    "ir",
    "lightcuts",
    "slc",
    "mdlc",
    "mrcs",
    "lightslice",
    "visclust",
    "kmeans-vis",
];

const MANY: &str =
    "the many-light integrators (ir, lightcuts, slc, mdlc, mrcs, lightslice, visclust, kmeans-vis)";
const CUTS: &str = "lightcuts, slc and mdlc";
const MATRIX: &str = "mrcs, lightslice, visclust and kmeans-vis";

impl Options {
    /// The typed settings these options give for `scene`.
    pub fn settings(&self, scene: &Scene) -> Result<Settings, SettingsError> {
        let name = match self.integrator.as_deref() {
            None => "auto".to_string(),
            Some("scene") => scene.integrator.name.clone(),
            Some(n) => n.to_string(),
        };
        let method = self.method(&name)?;
        let sampler = match self.sampler.as_deref() {
            None => None,
            Some("sobol") => Some(SamplerKind::Sobol),
            Some("independent") => Some(SamplerKind::Independent),
            Some(s) => return Err(invalid("sampler", s, "expected sobol or independent")),
        };
        if let (Some(_), Method::ManyLight(m)) = (self.time, &method) {
            if let SolverOptions::Matrix(ms) = &m.solver {
                if ms.budget.is_some() {
                    return Err(SettingsError::Conflict {
                        option: "time",
                        with: "budget",
                        value: self.budget.clone().unwrap_or_default(),
                        reason: "give the render's time, or MRCS's own budget, not both",
                    });
                }
            }
        }
        let passes = matches!(method, Method::Path | Method::Direct)
            .then_some(self.passes)
            .flatten();
        let direct = match method {
            Method::Auto(_) => self.direct_mode()?,
            _ => None,
        };
        let settings = Settings {
            method,
            passes,
            resolution: self.resolution,
            spp: self.spp,
            seed: self.seed.unwrap_or(0),
            threads: self.threads.unwrap_or(0),
            max_depth: self.max_depth,
            sampler,
            time: self.time,
            direct,
            ..Settings::new(Method::Path)
        };
        settings.validate()?;
        Ok(settings)
    }

    /// `direct`, parsed.
    fn direct_mode(&self) -> Result<Option<DirectMode>, SettingsError> {
        match self.direct.as_deref() {
            None => Ok(None),
            Some(d) => DirectMode::parse(d)
                .map(Some)
                .ok_or_else(|| invalid("direct", d, "expected vpl or emitters")),
        }
    }

    /// The method `name` with these options, each checked to apply to it.
    fn method(&self, name: &str) -> Result<Method, SettingsError> {
        let not_for = |option: &'static str, applies_to: &'static str| SettingsError::NotFor {
            option,
            integrator: name.to_string(),
            applies_to,
        };
        let many = MANY_LIGHT_INTEGRATORS.contains(&name);
        let cuts = matches!(name, "lightcuts" | "slc" | "mdlc");
        let matrix = matches!(name, "mrcs" | "lightslice" | "visclust" | "kmeans-vis");
        if !INTEGRATORS.contains(&name) {
            return Err(SettingsError::UnknownIntegrator(name.to_string()));
        }
        let given = [
            (
                "quality",
                self.quality.is_some(),
                name == "auto",
                "--integrator auto",
            ),
            ("vpls", self.vpls.is_some(), many, MANY),
            (
                "passes",
                self.passes.is_some(),
                many || matches!(name, "path" | "direct"),
                "path, direct and the many-light methods",
            ),
            ("clamp", self.clamp.is_some(), many, MANY),
            ("compensate", self.compensate, many, MANY),
            ("vsl", self.vsl, many, MANY),
            ("vpl-rejection", self.vpl_rejection, many, MANY),
            (
                "direct",
                self.direct.is_some(),
                many || name == "auto",
                "auto and the many-light methods",
            ),
            ("error", self.error.is_some(), cuts, CUTS),
            ("max-cut", self.max_cut.is_some(), cuts, CUTS),
            (
                "reconstruct",
                self.reconstruct,
                name == "lightcuts",
                "lightcuts",
            ),
            ("rows", self.rows.is_some(), matrix, MATRIX),
            ("columns", self.columns.is_some(), matrix, MATRIX),
            ("budget", self.budget.is_some(), name == "mrcs", "mrcs"),
        ];
        for (option, is_given, applies, to) in given {
            if is_given && !applies {
                return Err(not_for(option, to));
            }
        }
        if name == "auto" {
            let q = match self.quality.as_deref() {
                None => Quality::Good,
                Some(q) => Quality::parse(q).ok_or_else(|| {
                    invalid(
                        "quality",
                        q,
                        format!("expected {}", Quality::ALL.map(|q| q.name()).join(", ")),
                    )
                })?,
            };
            return Ok(Method::Auto(q));
        }
        if name == "path" {
            return Ok(Method::Path);
        }
        if name == "direct" {
            return Ok(Method::Direct);
        }
        let defaults = LightOptions::default();
        let clamp = match self.clamp.as_deref() {
            None | Some("auto") => ClampSetting::Auto,
            Some("off") => ClampSetting::Off,
            Some(v) => {
                let b: f32 = v
                    .parse()
                    .map_err(|_| invalid("clamp", v, "expected auto, off or a bound in 1/m²"))?;
                if !(b > 0.0 && b.is_finite()) {
                    return Err(invalid("clamp", v, "the bound must be positive"));
                }
                ClampSetting::Value(b)
            }
        };
        let direct = self.direct_mode()?.unwrap_or(DirectMode::Vpl);
        let lights = LightOptions {
            vpls: self.vpls.unwrap_or(defaults.vpls),
            passes: self.passes.unwrap_or(defaults.passes),
            direct,
            clamp,
            compensate: self.compensate,
            vsl: self.vsl,
            rejection: self.vpl_rejection.then(Rejection::default),
            ..defaults
        };
        let solver = match name {
            "ir" => SolverOptions::Brute,
            "lightcuts" => {
                let d = LightcutsOptions::default();
                SolverOptions::Lightcuts(LightcutsOptions {
                    error: self.error.unwrap_or(d.error),
                    max_cut: self.max_cut.unwrap_or(d.max_cut),
                    reconstruct: self.reconstruct,
                })
            }
            "slc" => {
                let d = SlcOptions::default();
                SolverOptions::Stochastic(SlcOptions {
                    error: self.error.unwrap_or(d.error),
                    max_cut: self.max_cut.unwrap_or(d.max_cut),
                })
            }
            "mdlc" => {
                let d = MdlcOptions::default();
                SolverOptions::Mdlc(MdlcOptions {
                    error: self.error.unwrap_or(d.error),
                    max_cut: self.max_cut.unwrap_or(d.max_cut),
                })
            }
            _ => {
                let d = matrix::Settings::default();
                let budget = match &self.budget {
                    None => None,
                    Some(b) => Some(b.parse().map_err(|e: String| invalid("budget", b, e))?),
                };
                SolverOptions::Matrix(matrix::Settings {
                    method: match name {
                        "mrcs" => matrix::Method::Mrcs,
                        "lightslice" => matrix::Method::LightSlice,
                        "visclust" => matrix::Method::VisClust,
                        _ => matrix::Method::KmeansVis,
                    },
                    rows: self.rows.unwrap_or(d.rows),
                    columns: self.columns.unwrap_or(d.columns),
                    budget,
                    ..d
                })
            }
        };
        Ok(Method::ManyLight(ManyLightOptions { lights, solver }))
    }
}

/// Whether a `w × h` image can be rendered: at least one pixel, at most [`MAX_SIDE`] on a
/// side and [`MAX_PIXELS`] in all.
pub fn check_resolution(w: usize, h: usize) -> Result<(), SettingsError> {
    let v = format!("{w}x{h}");
    if w == 0 || h == 0 {
        return Err(invalid("res", v, "the image must have at least one pixel"));
    }
    if w > MAX_SIDE || h > MAX_SIDE || w.saturating_mul(h) > MAX_PIXELS {
        return Err(invalid(
            "res",
            v,
            "too large (at most 65536 on a side and 2^28 pixels)",
        ));
    }
    Ok(())
}

/// The checks of [`Settings::validate`].
pub(super) fn validate(s: &Settings) -> Result<(), SettingsError> {
    if let Some((w, h)) = s.resolution {
        check_resolution(w, h)?;
    }
    if s.spp == Some(0) {
        return Err(invalid("spp", 0, "must be at least 1"));
    }
    if let Some(d) = s.max_depth {
        if d < -1 {
            return Err(invalid(
                "max-depth",
                d,
                "must be -1 (unlimited) or at least 0",
            ));
        }
    }
    if let Some(t) = s.time {
        if !(t > 0.0 && t.is_finite()) {
            return Err(invalid("time", t, "must be a positive number of seconds"));
        }
    }
    if s.tile_size == 0 {
        return Err(invalid("tile-size", 0, "must be at least 1"));
    }
    if let Some(p) = s.passes {
        if p == 0 || p > super::MAX_TIMED_PASSES {
            return Err(invalid("passes", p, "must be between 1 and 65536"));
        }
    }
    if s.direct.is_some() && !matches!(s.method, Method::Auto(_)) {
        return Err(SettingsError::NotFor {
            option: "direct",
            integrator: s.method.name().to_string(),
            applies_to: "auto (a named many-light method takes it in its options)",
        });
    }
    let Method::ManyLight(m) = &s.method else {
        return Ok(());
    };
    let l = &m.lights;
    if l.vpls == 0 || l.vpls > MAX_VPLS {
        return Err(invalid("vpls", l.vpls, "must be between 1 and 10^8"));
    }
    if l.passes == 0 {
        return Err(invalid("passes", 0, "must be at least 1"));
    }
    if l.direct_samples == 0 {
        return Err(invalid("direct-samples", 0, "must be at least 1"));
    }
    if let ClampSetting::Value(b) = l.clamp {
        if !(b > 0.0 && b.is_finite()) {
            return Err(invalid("clamp", b, "the bound must be positive"));
        }
    }
    if l.vsl && !(l.vsl_k >= 1 && l.vsl_scale > 0.0 && l.vsl_scale.is_finite()) {
        return Err(invalid(
            "vsl",
            format!("k {} scale {}", l.vsl_k, l.vsl_scale),
            "the radius needs k ≥ 1 and a positive scale",
        ));
    }
    let cut = |error: f32, max_cut: usize| {
        if !(error > 0.0 && error < 1.0) {
            return Err(invalid("error", error, "must be in (0, 1)"));
        }
        if max_cut == 0 {
            return Err(invalid("max-cut", 0, "must be at least 1"));
        }
        Ok(())
    };
    match &m.solver {
        SolverOptions::Brute => {}
        SolverOptions::Lightcuts(o) => cut(o.error, o.max_cut)?,
        SolverOptions::Stochastic(o) => cut(o.error, o.max_cut)?,
        SolverOptions::Mdlc(o) => cut(o.error, o.max_cut)?,
        SolverOptions::Matrix(ms) => {
            if ms.rows == 0 || ms.columns == 0 {
                let (o, v) = if ms.rows == 0 {
                    ("rows", ms.rows)
                } else {
                    ("columns", ms.columns)
                };
                return Err(invalid(o, v, "must be at least 1"));
            }
            if ms.rows > MAX_ROWS {
                return Err(invalid(
                    "rows",
                    ms.rows,
                    "is more than 100000 (each row costs a shadow ray per light)",
                ));
            }
            if ms.budget.is_some() && ms.method != matrix::Method::Mrcs {
                return Err(SettingsError::Conflict {
                    option: "budget",
                    with: "integrator",
                    value: ms.method.name().to_string(),
                    reason: "only MRCS fits its clustering to a budget",
                });
            }
            if l.compensate {
                return Err(SettingsError::Conflict {
                    option: "compensate",
                    with: "integrator",
                    value: ms.method.name().to_string(),
                    reason: "compensation's recursion needs a point solver (use ir, lightcuts, slc or mdlc)",
                });
            }
            if !(ms.defensive >= 0.0 && ms.defensive <= 1.0) {
                return Err(invalid("defensive", ms.defensive, "must be in [0, 1]"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cbox() -> Scene {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cbox/cbox.xml");
        crate::scene::load(&p, &Default::default()).unwrap()
    }

    /// Each error names the option and its value; combinations that cannot work are
    /// refused instead of ignored.
    #[test]
    fn bad_options_name_the_option() {
        let s = cbox();
        let err = |o: Options| o.settings(&s).unwrap_err().to_string();
        let e = err(Options {
            integrator: Some("mdlc".into()),
            reconstruct: true,
            ..Default::default()
        });
        assert!(e.contains("reconstruct") && e.contains("mdlc"), "{e}");
        let e = err(Options {
            integrator: Some("mrcs".into()),
            compensate: true,
            ..Default::default()
        });
        assert!(e.contains("compensate") && e.contains("mrcs"), "{e}");
        let e = err(Options {
            integrator: Some("path".into()),
            vpls: Some(5),
            ..Default::default()
        });
        assert!(e.contains("vpls") && e.contains("path"), "{e}");
        let e = err(Options {
            integrator: Some("lightcuts".into()),
            error: Some(1.5),
            ..Default::default()
        });
        assert!(e.contains("error 1.5"), "{e}");
        let e = err(Options {
            resolution: Some((0, 10)),
            ..Default::default()
        });
        assert!(
            e.contains("res 0x10") && e.contains("at least one pixel"),
            "{e}"
        );
        let e = err(Options {
            integrator: Some("lightslice".into()),
            budget: Some("time:3".into()),
            ..Default::default()
        });
        assert!(e.contains("budget") && e.contains("lightslice"), "{e}");
        let e = err(Options {
            integrator: Some("mrcs".into()),
            budget: Some("time:x".into()),
            ..Default::default()
        });
        assert!(e.contains("budget time:x"), "{e}");
        let e = err(Options {
            integrator: Some("nope".into()),
            ..Default::default()
        });
        assert!(e.contains("unknown integrator 'nope'"), "{e}");
        let e = err(Options {
            time: Some(-1.0),
            ..Default::default()
        });
        assert!(e.contains("time -1"), "{e}");
        let e = err(Options {
            sampler: Some("halton".into()),
            ..Default::default()
        });
        assert!(e.contains("sampler halton"), "{e}");
        // a quality with a typo lists the valid ones; with an expert's method it names both
        let e = err(Options {
            quality: Some("godo".into()),
            ..Default::default()
        });
        assert!(
            e.contains("quality godo") && e.contains("preview, draft, good, final"),
            "{e}"
        );
        let e = err(Options {
            integrator: Some("mdlc".into()),
            quality: Some("good".into()),
            ..Default::default()
        });
        assert!(e.contains("quality") && e.contains("mdlc"), "{e}");
        let e = err(Options {
            vpls: Some(1000),
            ..Default::default()
        });
        assert!(e.contains("vpls") && e.contains("auto"), "{e}");
    }

    /// The scene's integrator is the default, and every name maps to its method.
    #[test]
    fn every_integrator_name_resolves() {
        let s = cbox();
        for &name in INTEGRATORS {
            let st = Options {
                integrator: Some(name.into()),
                ..Default::default()
            }
            .settings(&s)
            .unwrap();
            assert_eq!(st.method.name(), name);
        }
        // the automatic pipeline is the default; `scene` is the file's own integrator
        let st = Options::default().settings(&s).unwrap();
        assert_eq!(st.method, Method::Auto(Quality::Good));
        let st = Options {
            integrator: Some("scene".into()),
            ..Default::default()
        }
        .settings(&s)
        .unwrap();
        assert_eq!(st.method, Method::Path);
    }
}
