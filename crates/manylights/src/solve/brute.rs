//! The oracle: every gather point sums every virtual light, each with a shadow ray.

use super::{PointSolver, Shade, Subset};
use crate::gather::GatherPoint;
use crate::math::Rgb;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::{element, Columns};

#[derive(Clone, Debug, Default)]
pub struct Brute;

impl Brute {
    /// The full row of the matrix for one gather point: each light's contribution with
    /// visibility (what matrix methods sample).
    pub fn row(&self, cols: &Columns, gp: &GatherPoint, stats: &mut RayStats) -> Vec<Rgb> {
        (0..cols.vls.len())
            .map(|j| match element(cols, gp, j) {
                None => Rgb::ZERO,
                Some(e) => {
                    stats.shadow_rays += 1;
                    if cols.scene.occluded(&e.shadow) {
                        Rgb::ZERO
                    } else {
                        e.value
                    }
                }
            })
            .collect()
    }
}

impl PointSolver for Brute {
    fn name(&self) -> String {
        "brute".into()
    }

    fn shade(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        subset: Subset,
        _rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade {
        thread_local! {
            static VALUES: std::cell::RefCell<Vec<Rgb>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        let mut s = Shade::default();
        let n = cols.vls.len();
        let mut j = subset.k as usize;
        let step = subset.n.max(1) as usize;
        VALUES.with_borrow_mut(|values| {
            values.clear();
            while j < n {
                if let Some(e) = element(cols, gp, j) {
                    s.evaluated += 1;
                    stats.shadow_rays += 1;
                    if !cols.scene.occluded(&e.shadow) {
                        s.clamped_away += e.clamped_away;
                        // only point VPLs have the glossy spikes the share clamp is for:
                        // emitters are bounded by the geometry clamp, spheres have none
                        if cols.relative_clamp.is_some() && cols.vls.lights[j].is_point_vpl() {
                            values.push(e.value);
                        } else {
                            s.value += e.value;
                        }
                    }
                }
                j += step;
            }
            if let Some(rc) = cols.relative_clamp {
                // the bound counts every light the point sums, visible or not
                values.resize(s.evaluated.max(values.len() as u32) as usize, Rgb::ZERO);
                let (sum, removed) = rc.apply(values);
                s.value += sum;
                s.clamped_away += removed;
            }
        });
        let scale = step as f32;
        s.value *= scale;
        s.clamped_away *= scale;
        s
    }
}
