//! Kollig & Keller's (2004) compensation of clamping: the transport the geometry bound b
//! removed is ∫ f_x(ω)|cos θ_x| L(y(ω)) max(0, 1 − b/G(x, y)) dω, estimated by sampling the
//! BSDF at x and, where the bound was hit, computing the radiance leaving y recursively —
//! clamped virtual lights plus compensation again. Clamped rendering plus compensation is
//! unbiased.

use crate::gather::{direct_light, GatherPoint, MAX_SPECULAR};
use crate::geometry::Ray;
use crate::material::TransportMode;
use crate::math::Rgb;
use crate::sampling::Pcg32;
use crate::solve::{PointSolver, Subset};
use crate::stats::RayStats;
use crate::vpl::{Columns, DirectMode};
use glam::Vec2;

/// Settings shared by the recursion.
pub struct Compensation<'a> {
    pub solver: &'a dyn PointSolver,
    pub direct: DirectMode,
    pub direct_samples: u32,
    /// Longest chain of compensation bounces.
    pub max_depth: u32,
}

impl Compensation<'_> {
    /// The missing transport at `gp` (visible energy the clamp removed, restored). `u`:
    /// the first BSDF sample's random numbers (lobe, direction), when the caller has
    /// stratified ones — a pixel's gather points from one sampler sequence share the
    /// hemisphere between them, where independent draws would cluster; `None` draws them
    /// from `rng`.
    #[allow(clippy::too_many_arguments)] // the shading state, each used
    pub fn estimate(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        subset: Subset,
        rng: &mut Pcg32,
        stats: &mut RayStats,
        depth: u32,
        u: Option<(f32, Vec2)>,
    ) -> Rgb {
        let b = cols.clamp.bound();
        if !b.is_finite() || depth >= self.max_depth {
            return Rgb::ZERO;
        }
        let (uc, u2) =
            u.unwrap_or_else(|| (rng.next_f32(), Vec2::new(rng.next_f32(), rng.next_f32())));
        let Some(bs) = gp.bsdf.sample(gp.wo, uc, u2, TransportMode::Radiance) else {
            return Rgb::ZERO;
        };
        if bs.delta {
            return Rgb::ZERO;
        }
        // G = cos θ_x cos θ_y / d² exceeds b only within d² < cos θ_x / b: a short ray
        // finds every hit that matters (at 100k lights the bound is ~4000/m², d < 1.6 cm)
        let cos_x = gp.shading_normal().dot(bs.wi).abs();
        if !(cos_x > 0.0) {
            return Rgb::ZERO;
        }
        let reach = (cos_x / b).sqrt() + 2.0 * gp.offset;
        let ray = Ray::new(gp.spawn_origin(bs.wi), bs.wi, reach * (1.0 + 1e-4));
        stats.closest_rays += 1;
        let Some(si) = cols.scene.intersect(&ray) else {
            return Rgb::ZERO;
        };
        let d2 = (si.p - gp.p).length_squared();
        let g = cos_x * si.sh.n.dot(bs.wi).abs() / d2;
        if !(g > b) {
            return Rgb::ZERO;
        }
        let factor = 1.0 - b / g;
        let bsdf = cols.scene.bsdf(&si);
        let mut l = Rgb::ZERO;
        if self.direct == DirectMode::Vpl {
            if let Some(id) = si.light {
                l += cols.scene.lights.le_area(id, &si);
            }
        }
        if !bsdf.bsdf.is_delta() && depth < MAX_SPECULAR {
            let mut y = GatherPoint::at(&si, bsdf, Rgb::ONE);
            if self.direct == DirectMode::Emitters {
                y.known = direct_light(cols.scene, &y, self.direct_samples, rng, stats);
                l += y.known;
            }
            l += self.solver.shade(cols, &y, subset, rng, stats).value;
            // Russian roulette on the recursion: continue in proportion to the factor
            let q = factor.clamp(0.05, 1.0);
            if rng.next_f32() < q {
                l += self.estimate(cols, &y, subset, rng, stats, depth + 1, None) / q;
            }
        }
        bs.weight * factor * l
    }
}
