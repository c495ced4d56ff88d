//! The columns of the many-light matrix as the solvers see them ([`Columns`]): the scene,
//! one pass's virtual lights with their resolved BSDFs, and the clamps that bound each
//! element — and how those clamps are chosen for a light set ([`ClampSetting`]).

use super::{LightCache, VirtualLights, VlKind};
use crate::math::{luminance, Rgb};
use crate::scene::Scene;

/// What every solver needs besides the gather points: the matrix's columns and how each
/// element is bounded. [`super::element`] evaluates one element of it.
pub struct Columns<'a> {
    pub scene: &'a Scene,
    pub vls: &'a VirtualLights,
    /// The surface lights' BSDFs, resolved once.
    pub cache: LightCache<'a>,
    pub clamp: Clamp,
    /// Bound on one light's share of a gather point's total (spikes of glossy lights):
    /// contributions above `k · total` are cut to it; None: off.
    pub relative_clamp: Option<RelativeClamp>,
    pub vsl: VslSamples,
}

impl<'a> Columns<'a> {
    /// The columns of `vls` in `scene`, unclamped.
    pub fn new(scene: &'a Scene, vls: &'a VirtualLights) -> Columns<'a> {
        Columns {
            scene,
            vls,
            cache: LightCache::new(scene, vls),
            clamp: Clamp::Off,
            relative_clamp: None,
            vsl: VslSamples::default(),
        }
    }

    /// The columns with the clamps `setting` gives for this light set (see [`make_clamp`];
    /// `compensate`: compensation will restore what the geometry bound removes, and the
    /// share bound, which it cannot restore, is off).
    pub fn clamped(
        scene: &'a Scene,
        vls: &'a VirtualLights,
        setting: ClampSetting,
        compensate: bool,
    ) -> Columns<'a> {
        Columns {
            clamp: make_clamp(setting, scene, vls, compensate),
            relative_clamp: if compensate {
                None
            } else {
                relative_clamp(setting)
            },
            ..Columns::new(scene, vls)
        }
    }

    /// The same columns with geometry clamp `clamp`.
    pub fn with_clamp(self, clamp: Clamp) -> Columns<'a> {
        Columns { clamp, ..self }
    }

    /// The same columns with share clamp `rc`.
    pub fn with_relative_clamp(self, rc: Option<RelativeClamp>) -> Columns<'a> {
        Columns {
            relative_clamp: rc,
            ..self
        }
    }
}

/// How the geometry term is bounded (Kollig & Keller 2004).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Clamp {
    Off,
    /// G ≤ b (1/m²).
    Geometry(f32),
}

impl Clamp {
    #[inline]
    pub fn bound(&self) -> f32 {
        match self {
            Clamp::Off => f32::INFINITY,
            Clamp::Geometry(b) => *b,
        }
    }

    /// An element's `value` with geometry term `g`, cut to the bound: (kept, clamped away).
    #[inline]
    pub fn apply(&self, value: Rgb, g: f32) -> (Rgb, Rgb) {
        let b = self.bound();
        if g > b {
            let s = b / g;
            (value * s, value * (1.0 - s))
        } else {
            (value, Rgb::ZERO)
        }
    }
}

/// Options of the VSL cone integral.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VslSamples {
    /// Stratified uniform samples of the cone.
    pub cone: u32,
    /// Samples of the receiver's BSDF and of the light's BSDF each.
    pub bsdf: u32,
}

impl Default for VslSamples {
    fn default() -> Self {
        VslSamples { cone: 4, bsdf: 2 }
    }
}

/// Clamp of each light's contribution relative to the gather point's total: at most
/// `scale / √n` of it, where n is the number of lights the point sums. Well-sampled lights
/// each carry O(1/n) of the total, so the bias vanishes as n grows; a glossy VPL's spike
/// that carries a finite share is cut.
#[derive(Clone, Copy, Debug)]
pub struct RelativeClamp {
    pub scale: f32,
}

impl RelativeClamp {
    #[inline]
    pub fn bound(&self, n: usize) -> f32 {
        self.scale / (n.max(1) as f32).sqrt()
    }

    /// Cuts each value to `bound · Σ` (by luminance); returns (sum, removed).
    pub fn apply(&self, values: &[Rgb]) -> (Rgb, Rgb) {
        let total: Rgb = values.iter().sum();
        let lt = luminance(total);
        if !(lt > 0.0) {
            return (total, Rgb::ZERO);
        }
        let cap = self.bound(values.len()) * lt;
        let mut sum = Rgb::ZERO;
        for v in values {
            let l = luminance(*v);
            sum += if l > cap { *v * (cap / l) } else { *v };
        }
        (sum, total - sum)
    }
}

/// How a render bounds the geometry term: `Auto` (the virtual-light density N/A, relaxing
/// as lights grow; see [`auto_clamp`]), `Off`, or a bound in 1/m².
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClampSetting {
    Auto,
    Off,
    Value(f32),
}

/// Total surface area of the scene's triangles (after instancing): each object's own area
/// once, scaled by s² for its placements under a similarity (a hall of 10,000 instanced
/// lamps summed 90 M placed triangles for every light set), placed triangle by triangle
/// under any other transform.
pub fn scene_area(scene: &Scene) -> f32 {
    let g = &scene.geometry;
    let placed_area = |object: u32, to_world: Option<&crate::math::Transform>| -> f64 {
        g.objects[object as usize]
            .meshes
            .iter()
            .map(|&m| {
                let mesh = &g.meshes[m as usize];
                (0..mesh.triangle_count())
                    .map(|t| {
                        let v = mesh.vertices(t);
                        let v = to_world.map_or(v, |x| v.map(|p| x.point(p)));
                        0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length() as f64
                    })
                    .sum::<f64>()
            })
            .sum()
    };
    let mut own: Vec<Option<f64>> = vec![None; g.objects.len()];
    g.instances
        .iter()
        .map(|inst| match inst.to_world.uniform_scale() {
            Some(s) => {
                let a = *own[inst.object as usize]
                    .get_or_insert_with(|| placed_area(inst.object, None));
                a * (s as f64) * (s as f64)
            }
            None => placed_area(inst.object, Some(&inst.to_world)),
        })
        .sum::<f64>() as f32
}

/// The geometry-term bound for a light set: the density of virtual lights on the scene's
/// surfaces, N / A — connections closer than the typical spacing between lights are clamped,
/// and the bound grows (the bias vanishes) as the number of lights grows.
pub fn auto_clamp(scene: &Scene, n_surface: usize) -> f32 {
    let a = scene_area(scene).max(1e-12);
    (n_surface.max(1) as f32 / a).max(1e-6)
}

/// The clamp for a setting and a light set; `compensate`: compensation will restore what
/// it removes (then `Auto` is tighter, see [`compensated_clamp_divisor`]).
pub fn make_clamp(
    setting: ClampSetting,
    scene: &Scene,
    vls: &VirtualLights,
    compensate: bool,
) -> Clamp {
    match setting {
        ClampSetting::Off => Clamp::Off,
        ClampSetting::Value(b) => Clamp::Geometry(b),
        ClampSetting::Auto => {
            let n = clamped_lights(vls);
            let divisor = if compensate {
                compensated_clamp_divisor(n)
            } else {
                1.0
            };
            Clamp::Geometry(auto_clamp(scene, n) / divisor)
        }
    }
}

/// With compensation, `--clamp auto` bounds the geometry term by the light density divided
/// by this: 1 up to 4k lights, growing with their number to 80 at 320k (clamping
/// connections closer than up to about 9 times the lights' spacing). Compensation's paths
/// restore what that removes, and averaged over a pixel's gather points they are less noisy
/// than the nearest lights' 1/d² spikes, most of all in corners. Measured with MDLC
/// (docs/bench-ir.md), at a divisor of 32 against none:
/// - cbox, 300k lights, 64 gather points: relMSE 2.0e-4 → 1.3e-4, +15% time;
/// - many-light box, 1M lights, 128 gather points: 1.85e-4 → 1.61e-4, +10%;
/// - interior, 100k lights, 16 gather points, two seeds: 2.5e-3/3.8e-3 → 1.6e-3/1.7e-3,
///   +8%.
///
/// Since compensation's first bounce is stratified over the pixel's gather points
/// ([`compensation_sample`]) its noise is lower, and clamping harder pays (two seeds each):
/// - cbox, 300k lights, 16 gather points, error 0.63: divisor 32 → 82 (a clamp of 150 /m²;
///   this rule gives 75), relMSE 9.2e-5/1.09e-4 → 8.5e-5/1.05e-4;
/// - interior, 100k lights, 16 gather points, error 0.16 (128×96): divisor 10 → 25,
///   2.0e-3/2.1e-3 → 1.7e-3/1.7e-3, +8% time;
/// - many-light box, 1M lights, 64 gather points, error 0.16: divisor 32 → 80, 2.24e-4 →
///   2.18e-4.
///
/// Few lights are spaced far apart, and there a large divisor would clamp most of the
/// light: the quick suite's 500-light interior went from 3.8e-2 to 2.0e-1 at 32,
/// compensation's paths carrying nearly all of it.
pub fn compensated_clamp_divisor(lights: usize) -> f32 {
    (lights as f32 / 4_000.0).clamp(1.0, 80.0)
}

/// Lights the geometry clamp counts in the density (surface lights and emitter points).
fn clamped_lights(vls: &VirtualLights) -> usize {
    vls.lights
        .iter()
        .filter(|l| l.depth > 0 || l.kind == VlKind::Emitter)
        .count()
}

/// The contribution clamp that goes with a clamp setting: on unless clamping is off
/// (scale 4: a light may carry up to 4/√n of its gather point's total).
pub fn relative_clamp(setting: ClampSetting) -> Option<RelativeClamp> {
    match setting {
        ClampSetting::Off => None,
        _ => Some(RelativeClamp { scale: 4.0 }),
    }
}
