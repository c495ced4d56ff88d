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
