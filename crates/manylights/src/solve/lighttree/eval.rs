//! Light-tree clusters evaluated at a gather point: the upper bound of a cluster's
//! contribution (what cuts refine by) and a representative's response with visibility —
//! shared by lightcuts, stochastic lightcuts, reconstruction cuts and MDLC.

use super::{LightTrees, LtNode, TreeKind};
use crate::gather::GatherPoint;
use crate::material::bound::max_cos_box;
use crate::math::cone::cos_sub_clamped;
use crate::math::{luminance, prefetch, Rgb};
use crate::solve::cut::{Occluder, NO_OCCLUDER};
use crate::stats::RayStats;
use crate::vpl::{diffuse_point_response, diffuse_point_value, element_response, Columns};
use glam::Vec3;

/// Upper bound (luminance) on the contribution of any light of cluster `n` (in a tree of
/// `kind`) to `gp`, with geometry clamp `clamp_bound`: intensity × the receiver's BSDF
/// bound over the cluster × the geometric bound (1/d² to its box, and the cosine bound of
/// its normals for oriented lights).
pub fn cluster_bound(gp: &GatherPoint, kind: TreeKind, n: &LtNode, clamp_bound: f32) -> f32 {
    let i = n.intensity();
    if kind == TreeKind::Directional {
        let (axis, cos_half) = n.direction_cone();
        let m = gp.bsdf.bound_over_cone(gp.wo, -axis, cos_half);
        return luminance(i * m);
    }
    let b = n.bounds();
    let d2 = b.distance_squared(gp.p);
    let (rmin, rmax) = if kind == TreeKind::Omni {
        n.radii()
    } else {
        (0.0, 0.0)
    };
    let rv = Vec3::splat(rmax);
    let m = if let crate::material::Bsdf::Diffuse { reflectance } = gp.bsdf.bsdf {
        // diffuse receivers need only the box (no cone towards it)
        gp.bsdf
            .diffuse_bound_towards_box(reflectance, gp.wo, gp.p, b.min - rv, b.max + rv)
    } else {
        let (c, r0) = b.bounding_sphere();
        let r = r0 + rmax;
        let to = c - gp.p;
        let d = to.length();
        let (axis, cos_half) = if d > r && d > 0.0 {
            (to / d, (1.0 - (r / d) * (r / d)).max(0.0).sqrt())
        } else {
            (Vec3::Z, -1.0)
        };
        gp.bsdf
            .bound_towards_box(gp.wo, gp.p, b.min - rv, b.max + rv, axis, cos_half)
    };
    let lm = luminance(i * m);
    if lm == 0.0 {
        return 0.0;
    }
    let mut g = if rmax > 0.0 {
        crate::vpl::vsl_geometry_bound(d2, rmin, rmax)
    } else if d2 > 0.0 {
        1.0 / d2
    } else {
        f32::INFINITY
    };
    if kind == TreeKind::Oriented {
        // emission cosine: normals within the node's cone, towards the gather point from
        // anywhere in the box — the box bound of the angle to the axis, less the cone
        let w = n.axis();
        let c = max_cos_box(w, gp.p - b.max, gp.p - b.min);
        g *= cos_sub_clamped(c, n.cos_half.clamp(-1.0, 1.0));
    }
    let mut v = lm * g;
    // clamped elements are at most I·f·b (the value with G replaced by the bound b):
    // for a diffuse receiver f ≤ ρ/π, which caps the bound of nearby clusters
    if let crate::material::Bsdf::Diffuse { reflectance } = gp.bsdf.bsdf {
        let b = clamp_bound;
        if b.is_finite() {
            v = v.min(luminance(i * reflectance) * crate::math::FRAC_1_PI * b);
        }
    }
    if v.is_nan() {
        f32::INFINITY
    } else {
        v
    }
}

impl LightTrees {
    /// Response of light `j` per unit of its intensity, with visibility (the contribution is
    /// intensity ⊙ response): (response, clamped-away response).
    #[inline]
    pub fn eval(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        j: usize,
        stats: &mut RayStats,
    ) -> (Rgb, Rgb) {
        let (v, c, _) = self.eval_facing(cols, gp, j, stats);
        (v, c)
    }

    /// Starts loading what [`Self::element`] reads first of light `j`.
    #[inline]
    pub fn prefetch_light(&self, cols: &Columns, j: usize) {
        if self.is_diffuse_point(j) {
            prefetch(self.point.as_ptr().wrapping_add(j));
        } else {
            prefetch(cols.vls.lights.as_ptr().wrapping_add(j));
        }
    }

    /// Light `j`'s unshadowed element at `gp` per unit of its intensity, and the factor
    /// that turns it into a response (see [`LightTrees::response_scale`]).
    #[inline]
    pub fn element(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        j: usize,
    ) -> Option<(crate::vpl::Element, Rgb)> {
        if self.is_diffuse_point(j) {
            let lp = self.point[j];
            let n = crate::math::decode_octahedral(lp.normal);
            diffuse_point_response(gp, Vec3::from_array(lp.p), n, cols.clamp).map(|e| (e, Rgb::ONE))
        } else {
            element_response(cols, gp, j).map(|e| (e, self.response_scale[j]))
        }
    }

    /// [`Self::element`]'s response and clamped-away response per unit intensity, without
    /// its shadow ray (for a diffuse point light, not even built).
    #[inline]
    pub fn response(&self, cols: &Columns, gp: &GatherPoint, j: usize) -> Option<(Rgb, Rgb)> {
        if self.is_diffuse_point(j) {
            let lp = self.point[j];
            let n = crate::math::decode_octahedral(lp.normal);
            diffuse_point_value(gp, Vec3::from_array(lp.p), n, cols.clamp).map(|(v, c, _)| (v, c))
        } else {
            let (e, r) = self.element(cols, gp, j)?;
            Some((e.value * r, e.clamped_away * r))
        }
    }

    /// [`Self::eval`], and whether the light faces the point at all (visible or not: what
    /// brute force's share bound counts).
    #[inline]
    pub fn eval_facing(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        j: usize,
        stats: &mut RayStats,
    ) -> (Rgb, Rgb, bool) {
        let (v, c, facing, _) = self.shadowed(cols, gp, j, stats, None);
        (v, c, facing)
    }

    /// Light `j`'s response and clamped-away response at `gp` with visibility, whether it
    /// faces the point, and — when `occluders` is given — what blocks it (pushed there;
    /// its index, else `NO_OCCLUDER`). The same any-hit shadow ray either way.
    #[inline]
    pub fn shadowed(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        j: usize,
        stats: &mut RayStats,
        occluders: Option<&mut Vec<Occluder>>,
    ) -> (Rgb, Rgb, bool, u32) {
        let Some((e, r)) = self.element(cols, gp, j) else {
            return (Rgb::ZERO, Rgb::ZERO, false, NO_OCCLUDER);
        };
        stats.shadow_rays += 1;
        let occ = match occluders {
            None => cols.scene.occluded(&e.shadow).then_some(NO_OCCLUDER),
            Some(list) => cols.scene.geometry.occluder(&e.shadow).map(|hit| {
                list.push(Occluder {
                    hit,
                    o: e.shadow.o,
                    tmax: e.shadow.tmax,
                });
                (list.len() - 1) as u32
            }),
        };
        match occ {
            Some(occ) => (Rgb::ZERO, Rgb::ZERO, true, occ),
            // (a surface light's colour is in its flux and lobe: its intensity is divided
            // out)
            None => (e.value * r, e.clamped_away * r, true, NO_OCCLUDER),
        }
    }
}
