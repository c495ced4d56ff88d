//! The automatic pipeline (`--integrator auto`, the default of `render`): a quality level
//! or a time is all it is told, and it picks and tunes the many-light pipeline itself — the
//! course's production system, whose sampling settings are fixed inside the renderer.
//!
//! Each pass is multidimensional lightcuts over a fresh set of virtual lights, its clamped
//! transport restored by compensation (unbiased), its gather points from Owen-scrambled
//! Sobol samples whatever sampler the scene file names. A quality level ([`Quality`]) fixes
//! the work per pixel — lights, gather points, the cut's threshold, passes — so that its
//! cost per pixel is predictable; a time budget instead runs passes until the time is
//! spent, the last one sized to end on it. A scene whose emitters give no light is path
//! traced (black, with the loader's warning).
//!
//! | quality | lights per pass | gather points per pixel | MDLC error | largest light cut | passes |
//! |---|---|---|---|---|---|
//! | `preview` | 20 000 | 4 | 0.5 | 1000 | 1 |
//! | `draft` | 100 000 | 8 | 0.4 | 1000 | 1 |
//! | `good` | 300 000 | 16 | 0.3 | 1000 | 2 |
//! | `final` | 300 000 | 32 | 0.2 | 1000 | 4 |
//!
//! With a time budget the pass is `good`'s (or the level's asked for), repeated.

use crate::manylight::{LightOptions, ManyLightOptions, MdlcOptions, SolverOptions};
use crate::vpl::generate::DirectMode;

/// Light-tree samples per gather point where the automatic pipeline takes direct light
/// from the emitters.
pub const DIRECT_SAMPLES: u32 = 16;

/// Sets where a pass's direct light comes from (see [`DIRECT_SAMPLES`]).
pub fn set_direct(m: &mut ManyLightOptions, direct: DirectMode) {
    m.lights.direct = direct;
    if direct == DirectMode::Emitters {
        m.lights.direct_samples = DIRECT_SAMPLES;
    }
}

/// From this many emitters (lights that are not at infinity: area-light triangles, lamps,
/// points) the pilot also measures direct light from the emitters: where hundreds of
/// fixtures of like power light a point, its light cut refines into each of them, while
/// the light tree samples them at a cost that hardly grows with their number.
pub const PILOT_MANY_EMITTERS: usize = 64;

/// How good the automatic pipeline's image is to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    Preview,
    Draft,
    Good,
    Final,
}

/// What a quality level fixes (see the module's table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preset {
    /// Virtual lights per pass.
    pub vpls: usize,
    /// Gather points per pixel per pass.
    pub gather: u32,
    /// MDLC's relative error threshold.
    pub error: f32,
    pub max_cut: usize,
    /// Passes (independent light sets, averaged).
    pub passes: u32,
}

impl Quality {
    pub const ALL: [Quality; 4] = [
        Quality::Preview,
        Quality::Draft,
        Quality::Good,
        Quality::Final,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Quality::Preview => "preview",
            Quality::Draft => "draft",
            Quality::Good => "good",
            Quality::Final => "final",
        }
    }

    /// The level named `name` (`preview`, `draft`, `good`, `final`).
    pub fn parse(name: &str) -> Option<Quality> {
        Quality::ALL.into_iter().find(|q| q.name() == name)
    }

    pub fn preset(self) -> Preset {
        let (vpls, gather, error, passes) = match self {
            Quality::Preview => (20_000, 4, 0.5, 1),
            Quality::Draft => (100_000, 8, 0.4, 1),
            Quality::Good => (300_000, 16, 0.3, 2),
            Quality::Final => (300_000, 32, 0.2, 4),
        };
        Preset {
            vpls,
            gather,
            error,
            max_cut: 1000,
            passes,
        }
    }
}

impl Preset {
    /// The many-light method of one pass: MDLC over clamped virtual lights with
    /// compensation.
    pub fn options(&self) -> ManyLightOptions {
        ManyLightOptions {
            lights: LightOptions {
                vpls: self.vpls,
                passes: self.passes,
                compensate: true,
                ..Default::default()
            },
            solver: SolverOptions::Mdlc(MdlcOptions {
                error: self.error,
                max_cut: self.max_cut,
            }),
        }
    }
}

/// Below this share of gather points on surfaces that are not diffuse, the automatic
/// pipeline keeps the many-light method without a pilot: it is what virtual lights are
/// good at, and the pilot would only cost time.
pub const PILOT_GLOSSY_SHARE: f64 = 0.1;

/// The path tracer must be predicted this much cheaper (at equal error) for the automatic
/// pipeline to choose it: the pilot's estimates are noisy, and the many-light method's
/// error is the smoother one.
pub const PILOT_MARGIN: f64 = 0.7;

/// What a pilot measured of one method on a small image, scaled to the full one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PilotRun {
    /// Seconds of one full-size pass: its fixed part (virtual lights, trees) plus its
    /// per-pixel part times the pixels.
    pub pass_cost: f64,
    /// relMSE of one pass (two independent passes compared).
    pub pass_rel_mse: f64,
    /// Samples (gather points) per pixel of that pass.
    pub spp: u32,
}

/// What the automatic pipeline renders with, as its pilot decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Choice {
    /// The quality's many-light pipeline, its direct light as said.
    ManyLight { direct: DirectMode },
    /// The path tracer, at this many samples per pixel (the quality's predicted error), or
    /// per pass of a time budget.
    Path { spp: u32 },
}

/// The path tracer's samples per pass under a time budget.
pub const PATH_PASS_SPP: u32 = 16;

/// Chooses among the many-light pipeline's variants (`many`: its direct light from virtual
/// lights first, then any other measured, each for `passes` passes) and the path tracer
/// (`path`). A variant other than the first must have [`PILOT_MARGIN`] of its error ×
/// time; then, with a quality level, the path tracer must reach the chosen variant's error
/// in [`PILOT_MARGIN`] of its time, and with a time budget have that much less error ×
/// time. Returns the choice and a sentence for the render's notes (empty: the default).
pub fn choose(
    many: &[(DirectMode, PilotRun)],
    passes: u32,
    path: &PilotRun,
    timed: bool,
) -> (Choice, String) {
    let passes = passes.max(1) as f64;
    let sane = |x: f64| x.is_finite() && x > 0.0;
    let cost = |r: &PilotRun| (r.pass_cost * passes, r.pass_rel_mse / passes);
    let Some(&(first, _)) = many.first() else {
        return (
            Choice::ManyLight {
                direct: DirectMode::Vpl,
            },
            String::new(),
        );
    };
    // the many-light variant: the first unless another has clearly less error × time
    let (mut direct, mut note) = (first, String::new());
    let (mut many_time, mut many_err) = cost(&many[0].1);
    for (d, r) in &many[1..] {
        let (t, e) = cost(r);
        if sane(t)
            && sane(e)
            && sane(many_time * many_err)
            && t * e < PILOT_MARGIN * many_time * many_err
        {
            note = format!(
                "auto took direct light from {}: its pilot's error × time is {:.1}× below direct light from {}",
                direct_name(*d),
                many_time * many_err / (t * e),
                direct_name(first)
            );
            (direct, many_time, many_err) = (*d, t, e);
        }
    }
    // the path tracer's error falls as 1/spp: its cost per unit of 1/error
    let path_per_spp = path.pass_cost / path.spp.max(1) as f64;
    let path_err_1 = path.pass_rel_mse * path.spp.max(1) as f64;
    if !(sane(many_time) && sane(many_err) && sane(path_per_spp) && sane(path_err_1)) {
        return (Choice::ManyLight { direct }, note);
    }
    if timed {
        let (m, p) = (many_err * many_time, path_err_1 * path_per_spp);
        if p < PILOT_MARGIN * m {
            let note = format!(
                "auto chose the path tracer: its pilot's error × time is {:.1}× below the many-light pipeline's",
                m / p
            );
            return (Choice::Path { spp: PATH_PASS_SPP }, note);
        }
        return (Choice::ManyLight { direct }, note);
    }
    let spp = (path_err_1 / many_err)
        .ceil()
        .clamp(1.0, 1u32.wrapping_shl(16) as f64) as u32;
    let path_time = spp as f64 * path_per_spp;
    if path_time < PILOT_MARGIN * many_time {
        let note = format!(
            "auto chose the path tracer at {spp} spp: its pilot predicts the relMSE of the many-light pipeline ({many_err:.1e}) in {:.1}× less time",
            many_time / path_time
        );
        return (Choice::Path { spp }, note);
    }
    (Choice::ManyLight { direct }, note)
}

fn direct_name(d: DirectMode) -> &'static str {
    match d {
        DirectMode::Vpl => "virtual lights",
        DirectMode::Emitters => "the emitters",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(pass_cost: f64, pass_rel_mse: f64, spp: u32) -> PilotRun {
        PilotRun {
            pass_cost,
            pass_rel_mse,
            spp,
        }
    }

    const VPL: Choice = Choice::ManyLight {
        direct: DirectMode::Vpl,
    };

    #[test]
    fn direct_light_from_the_emitters_is_taken_only_when_clearly_better() {
        let vpl = run(5.0, 1e-3, 16);
        // the path tracer is never worth it here
        let path = run(1.0, 1e-1, 8);
        // 6 s at 4e-4 (2.4e-3 per pass × s against 5e-3): taken, with a note
        let (c, note) = choose(
            &[
                (DirectMode::Vpl, vpl),
                (DirectMode::Emitters, run(6.0, 4e-4, 16)),
            ],
            2,
            &path,
            false,
        );
        assert_eq!(
            c,
            Choice::ManyLight {
                direct: DirectMode::Emitters
            }
        );
        assert!(
            note.contains("from the emitters") && note.contains("2.1×"),
            "{note}"
        );
        // 4 s at 1e-3 (4e-3 against 5e-3): not by the margin
        let (c, note) = choose(
            &[
                (DirectMode::Vpl, vpl),
                (DirectMode::Emitters, run(4.0, 1e-3, 16)),
            ],
            2,
            &path,
            true,
        );
        assert_eq!(c, VPL);
        assert!(note.is_empty());
        // the path tracer is weighed against the variant chosen
        let (c, _) = choose(
            &[
                (DirectMode::Vpl, vpl),
                (DirectMode::Emitters, run(1.0, 1e-3, 16)),
            ],
            2,
            &run(0.1, 1e-2, 8),
            false,
        );
        assert_eq!(
            c,
            Choice::ManyLight {
                direct: DirectMode::Emitters
            }
        );
    }

    #[test]
    fn the_path_tracer_is_chosen_only_when_clearly_cheaper() {
        // many-light: 2 passes of 5 s at relMSE 1e-3 each → 10 s for 5e-4
        let many = run(5.0, 1e-3, 16);
        // path: 8 spp in 0.1 s at relMSE 1e-2 → 1 spp: 0.0125 s, 8e-2; 160 spp for 5e-4 in 2 s
        let (c, note) = choose(&[(DirectMode::Vpl, many)], 2, &run(0.1, 1e-2, 8), false);
        assert_eq!(c, Choice::Path { spp: 160 });
        assert!(note.contains("160 spp"), "{note}");
        // path 5× costlier per sample: 10 s against 10 s is not enough
        assert_eq!(
            choose(&[(DirectMode::Vpl, many)], 2, &run(0.5, 1e-2, 8), false).0,
            VPL
        );
        // under a time budget: error × time 5e-3 against 1e-3 → path; against 6e-3 → many
        assert!(matches!(
            choose(&[(DirectMode::Vpl, many)], 2, &run(0.1, 1e-2, 8), true).0,
            Choice::Path { .. }
        ));
        assert_eq!(
            choose(&[(DirectMode::Vpl, many)], 2, &run(0.6, 1e-2, 8), true).0,
            VPL
        );
        // a pilot that measured nothing (black, or no time) keeps the many-light pipeline
        assert_eq!(
            choose(&[(DirectMode::Vpl, many)], 2, &run(0.1, 0.0, 8), false).0,
            VPL
        );
        assert_eq!(
            choose(
                &[(DirectMode::Vpl, run(5.0, f64::NAN, 16))],
                2,
                &run(0.1, 1e-2, 8),
                false
            )
            .0,
            VPL
        );
    }
}
