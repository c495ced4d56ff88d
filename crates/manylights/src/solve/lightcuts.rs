//! Lightcuts (Walter et al. 2005) and stochastic lightcuts (Yuksel 2019).
//!
//! A cut through the light trees partitions the lights into clusters; each cluster is shaded
//! by its representative, scaled by the cluster's intensity. Starting from the roots, the
//! cluster with the largest upper bound on its error — intensity × material bound (the
//! receiver's BSDF over the cone towards the cluster, glossy or diffuse) × geometric bound
//! (1/d² to its box, and the cosine bound of its normals for oriented lights) — is replaced by
//! its children until every bound is below [`CLUSTER_SHARE`] × `error` × the total (`error`
//! is the per-pixel target, Weber's law: 2%) or the cut has `max_cut` clusters. One child keeps its parent's representative, whose evaluation is
//! reused: refining costs one new shadow ray.
//!
//! The stochastic variant forms the cut from the bounds alone and shades each cluster with
//! one light drawn from its subtree in proportion to the children's bounds, divided by its
//! probability: unbiased, free of the representatives' correlated structure, converging with
//! samples.
//!
//! Parameters: `error` (relative threshold, default 0.02), `max_cut` (default 1000).

use super::lighttree::{LightTrees, LtNode, TreeKind};
use super::reconstruct::CutRecord;
use super::{Shade, SolveCtx, Solver, Subset};
use crate::geometry::patches::{PatchKey, PyramidCache};
use crate::geometry::Hit;
use crate::material::bound::{cos_sub_clamped, max_cos_box};
use crate::math::{luminance, prefetch, Rgb};
use crate::render::RayStats;
use crate::sampling::Pcg32;
use crate::vpl::{diffuse_point_response, diffuse_point_value, element_response, GatherPoint};
use glam::Vec3;
use std::collections::BinaryHeap;

/// Share of the pixel error target each cluster's bound may take. Walter et al. stop when
/// every cluster's bound is below the target itself; cluster errors then add up to several
/// times the target (measured here: 6% worst-case and a quarter of the pixels beyond 2% on
/// the Cornell box). A quarter of it keeps ≥ 99% of the pixels within the target on every
/// test scene (see tests/lightcuts.rs).
pub const CLUSTER_SHARE: f32 = 0.25;

pub struct Lightcuts {
    pub trees: LightTrees,
    pub error: f32,
    pub max_cut: usize,
    pub stochastic: bool,
    /// Resolve directional clusters blocked by one wall without refining them (see
    /// [`Occluder`]); off only to measure what it saves.
    pub cull_blocked: bool,
}

#[derive(Clone, Copy)]
struct Entry {
    bound: f32,
    tree: u16,
    node: u32,
    /// Representative's response (contribution per unit intensity, with visibility); the
    /// cluster's estimate is its intensity ⊙ that response (recomputed when popped: a
    /// smaller entry moves faster through the heap).
    rep_value: Rgb,
    /// Directional clusters: what blocks the representative (an index into the shading's
    /// [`Occluder`]s), or `NO_OCCLUDER`.
    occ: u32,
}

const NO_OCCLUDER: u32 = u32::MAX;

/// What [`Lightcuts::blocked`] gives for a cluster two patches block together (a room's
/// corner), and a cut's record for a dark cluster no patch blocked.
pub(crate) const TWO_PATCHES: PatchKey = [u32::MAX; 3];

/// What blocks a cluster's representative: a triangle its shadow ray meets, and the
/// ray's origin and length. A cluster all of whose lights lie behind the same opaque planar
/// patch (see [`crate::geometry::patches`]) — a directional cluster's whole cone of
/// directions, a positional cluster's whole box — is dark at the gather point: it is
/// resolved, exactly, without refining. The sun and sky behind a room's walls, and the
/// lights they leave outside, would otherwise keep bounds that ignore visibility, and fill
/// the cut.
#[derive(Clone, Copy)]
pub(crate) struct Occluder {
    hit: Hit,
    o: Vec3,
    tmax: f32,
}

super::order_by_bound!(Entry);

/// A heap key: a cluster's bound and where its [`Entry`] is kept.
struct Key {
    bound: f32,
    slot: u32,
}

super::order_by_bound!(Key);

/// Keeps a cluster in `slots` and its key in the heap.
#[inline]
fn push_cluster(
    heap: &mut BinaryHeap<Key>,
    slots: &mut Vec<Entry>,
    bound: f32,
    tree: u16,
    node: u32,
    rep_value: Rgb,
    occ: u32,
) {
    heap.push(Key {
        bound,
        slot: slots.len() as u32,
    });
    slots.push(Entry {
        bound,
        tree,
        node,
        rep_value,
        occ,
    });
}

impl Lightcuts {
    /// Deterministic lightcuts over `trees` with blocked clusters culled.
    pub fn new(trees: LightTrees, error: f32, max_cut: usize) -> Lightcuts {
        Lightcuts {
            trees,
            error,
            max_cut,
            stochastic: false,
            cull_blocked: true,
        }
    }

    /// Upper bound (luminance) on the contribution of any light of `n` to `gp`.
    pub fn bound(&self, gp: &GatherPoint, kind: TreeKind, n: &LtNode, clamp_bound: f32) -> f32 {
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

    /// Response of light `j` per unit of its intensity, with visibility (the contribution is
    /// intensity ⊙ response): (response, clamped-away response).
    #[inline]
    pub fn eval(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        j: usize,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> (Rgb, Rgb) {
        let (v, c, _) = self.eval_facing(ctx, gp, j, rng, stats);
        (v, c)
    }

    /// Starts loading what [`Self::element`] reads first of light `j`.
    #[inline]
    pub(crate) fn prefetch_light(&self, ctx: &SolveCtx, j: usize) {
        if self.trees.is_diffuse_point(j) {
            prefetch(self.trees.point.as_ptr().wrapping_add(j));
        } else {
            prefetch(ctx.vls.lights.as_ptr().wrapping_add(j));
        }
    }

    /// Light `j`'s unshadowed element at `gp` per unit of its intensity, and the factor
    /// that turns it into a response (see [`LightTrees::response_scale`]).
    #[inline]
    pub(crate) fn element(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        j: usize,
        rng: &mut Pcg32,
    ) -> Option<(crate::vpl::Element, Rgb)> {
        if self.trees.is_diffuse_point(j) {
            let lp = self.trees.point[j];
            let n = crate::math::decode_octahedral(lp.normal);
            diffuse_point_response(gp, Vec3::from_array(lp.p), n, ctx.clamp).map(|e| (e, Rgb::ONE))
        } else {
            element_response(
                ctx.scene, ctx.vls, ctx.cache, gp, j, ctx.clamp, ctx.vsl, rng,
            )
            .map(|e| (e, self.trees.response_scale[j]))
        }
    }

    /// [`Self::element`]'s response and clamped-away response per unit intensity, without
    /// its shadow ray (for a diffuse point light, not even built).
    #[inline]
    pub(crate) fn response(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        j: usize,
        rng: &mut Pcg32,
    ) -> Option<(Rgb, Rgb)> {
        if self.trees.is_diffuse_point(j) {
            let lp = self.trees.point[j];
            let n = crate::math::decode_octahedral(lp.normal);
            diffuse_point_value(gp, Vec3::from_array(lp.p), n, ctx.clamp).map(|(v, c, _)| (v, c))
        } else {
            let (e, r) = self.element(ctx, gp, j, rng)?;
            Some((e.value * r, e.clamped_away * r))
        }
    }

    /// [`Self::eval`], and whether the light faces the point at all (visible or not: what
    /// brute force's share bound counts).
    #[inline]
    fn eval_facing(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        j: usize,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> (Rgb, Rgb, bool) {
        let (v, c, facing, _) = self.shadowed(ctx, gp, j, rng, stats, None);
        (v, c, facing)
    }

    /// A representative's response and clamped-away response, and what blocks it: with
    /// `cull_blocked`, for a cluster that is not a `leaf`, the triangle its shadow ray
    /// meets is kept in `occluders` (the index returned; `NO_OCCLUDER` when nothing blocks
    /// it).
    #[inline]
    #[allow(clippy::too_many_arguments)] // the shading state, each used
    fn eval_rep(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        j: usize,
        rng: &mut Pcg32,
        stats: &mut RayStats,
        occluders: &mut Vec<Occluder>,
        leaf: bool,
    ) -> (Rgb, Rgb, u32) {
        let keep = (self.cull_blocked && !leaf).then_some(occluders);
        let (v, c, _, occ) = self.shadowed(ctx, gp, j, rng, stats, keep);
        (v, c, occ)
    }

    /// Light `j`'s response and clamped-away response at `gp` with visibility, whether it
    /// faces the point, and — when `occluders` is given — what blocks it (pushed there;
    /// its index, else `NO_OCCLUDER`). The same any-hit shadow ray either way.
    #[inline]
    pub(crate) fn shadowed(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        j: usize,
        rng: &mut Pcg32,
        stats: &mut RayStats,
        occluders: Option<&mut Vec<Occluder>>,
    ) -> (Rgb, Rgb, bool, u32) {
        let Some((e, r)) = self.element(ctx, gp, j, rng) else {
            return (Rgb::ZERO, Rgb::ZERO, false, NO_OCCLUDER);
        };
        stats.shadow_rays += 1;
        let occ = match occluders {
            None => ctx.scene.occluded(&e.shadow).then_some(NO_OCCLUDER),
            Some(list) => ctx.scene.geometry.occluder(&e.shadow).map(|hit| {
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

    /// Whether every light of cluster `n` is blocked at `gp` by what blocks its
    /// representative. Seen from the representative's shadow-ray origin, the lights must
    /// meet the occluder's patch before they arrive: a directional cluster's cone of
    /// incident directions lies inside the patch; a positional cluster's box lies inside
    /// it and beyond its plane. Lights on the other side of the surface leave from another
    /// origin: the cluster must lie on the representative's side, unless the surface only
    /// reflects and shades with its geometric normal (then those lights add nothing).
    /// Gives the patch that blocks it ([`TWO_PATCHES`] when a directional cluster's cone
    /// needs two), `None` if it is not blocked.
    fn blocked(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        kind: TreeKind,
        n: &LtNode,
        occ: &Occluder,
        cache: &mut PyramidCache,
    ) -> Option<PatchKey> {
        let side = if (occ.o - gp.p).dot(gp.ng) >= 0.0 {
            gp.ng
        } else {
            -gp.ng
        };
        let geometry = &ctx.scene.geometry;
        let one_sided = gp.offset == 0.0
            || (!gp.bsdf.bsdf.transmits() && gp.bsdf.frame.n.dot(gp.ng).abs() > 1.0 - 1e-6);
        if kind == TreeKind::Directional {
            let (dir, cos_half) = n.direction_cone();
            let wi = -dir;
            let sin_half = (1.0 - cos_half * cos_half).max(0.0).sqrt();
            if !(cos_half > 0.0 && (one_sided || wi.dot(side) >= sin_half + 1e-5)) {
                return None;
            }
            match geometry.cone_meets_patches(cache, &occ.hit, occ.o, wi, cos_half, occ.tmax) {
                0 => None,
                1 => Some(geometry.patch_key(&occ.hit)),
                _ => Some(TWO_PATCHES),
            }
        } else {
            let b = n.bounds();
            // the box's nearest point to the tangent plane, on the origin's side
            let near = Vec3::select(side.cmpge(Vec3::ZERO), b.min, b.max);
            ((one_sided || (near - gp.p).dot(side) > 0.0)
                && geometry.box_behind_patch(cache, &occ.hit, occ.o, b.min, b.max))
            .then(|| geometry.patch_key(&occ.hit))
        }
    }

    /// The deterministic cut; with `record`, its clusters are kept there (see
    /// [`super::reconstruct::CutRecord`]) for reconstruction cuts at nearby gather points.
    pub(crate) fn shade_deterministic(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        rng: &mut Pcg32,
        stats: &mut RayStats,
        record: Option<&mut CutRecord>,
    ) -> Shade {
        let roots: Vec<(u16, u32)> = (0..self.trees.trees.len() as u16).map(|t| (t, 0)).collect();
        self.refine_from(ctx, gp, &roots, rng, stats, record)
    }

    /// The deterministic cut refined from the clusters `start` (tree, node): the trees'
    /// roots, or any other cut through them (a reconstruction cut's guess).
    pub(crate) fn refine_from(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        start: &[(u16, u32)],
        rng: &mut Pcg32,
        stats: &mut RayStats,
        mut record: Option<&mut CutRecord>,
    ) -> Shade {
        // the heap orders (bound, slot) pairs; the clusters live in `slots` (a small heap
        // entry moves faster)
        let mut heap = BinaryHeap::new();
        let mut slots: Vec<Entry> = Vec::with_capacity(2 * self.max_cut.min(4096));
        let mut total = Rgb::ZERO;
        let mut clamped = Rgb::ZERO;
        let mut exact = 0u32; // clusters resolved to single lights, or blocked
        let mut occluders: Vec<Occluder> = Vec::new();
        let mut cache = PyramidCache::default();
        for &(ti, ni) in start {
            let t = &self.trees.trees[ti as usize];
            let root = &t.nodes[ni as usize];
            let (v, c, occ) = self.eval_rep(
                ctx,
                gp,
                root.rep as usize,
                rng,
                stats,
                &mut occluders,
                root.is_leaf(),
            );
            clamped += c * root.intensity();
            let est = v * root.intensity();
            total += est;
            let by = (!root.is_leaf() && occ != NO_OCCLUDER)
                .then(|| self.blocked(ctx, gp, t.kind, root, &occluders[occ as usize], &mut cache))
                .flatten();
            if root.is_leaf() || by.is_some() {
                exact += 1;
                if let Some(r) = record.as_deref_mut() {
                    r.push(ti, ni, v, by);
                }
                continue;
            }
            let bound = self.bound(gp, t.kind, root, ctx.clamp.bound());
            push_cluster(&mut heap, &mut slots, bound, ti, ni, v, occ);
        }
        let mut cut = heap.len() as u32 + exact;
        let eps = self.error * CLUSTER_SHARE;
        while let Some(top) = heap.peek() {
            if top.bound <= eps * luminance(total + gp.known) || cut as usize >= self.max_cut {
                break;
            }
            let e = slots[heap.pop().unwrap().slot as usize];
            let t = &self.trees.trees[e.tree as usize];
            let n = &t.nodes[e.node as usize];
            total -= e.rep_value * n.intensity();
            cut += 1;
            for ci in [e.node as usize + 1, n.right as usize] {
                let c = &t.nodes[ci];
                let (v, occ) = if c.rep == n.rep {
                    (e.rep_value, e.occ)
                } else {
                    let (v, cl, occ) = self.eval_rep(
                        ctx,
                        gp,
                        c.rep as usize,
                        rng,
                        stats,
                        &mut occluders,
                        c.is_leaf(),
                    );
                    if cl != Rgb::ZERO {
                        // (rarely: the intensity is another cache miss)
                        clamped += cl * self.trees.intensity[c.rep as usize];
                    }
                    (v, occ)
                };
                let est = v * c.intensity();
                total += est;
                let by = (!c.is_leaf() && occ != NO_OCCLUDER)
                    .then(|| self.blocked(ctx, gp, t.kind, c, &occluders[occ as usize], &mut cache))
                    .flatten();
                if !c.is_leaf() && by.is_none() {
                    let bound = self.bound(gp, t.kind, c, ctx.clamp.bound());
                    push_cluster(&mut heap, &mut slots, bound, e.tree, ci as u32, v, occ);
                    // (its children are read if it is refined: start loading them now)
                    prefetch(t.nodes.as_ptr().wrapping_add(ci + 1));
                    prefetch(t.nodes.as_ptr().wrapping_add(c.right as usize));
                } else if let Some(r) = record.as_deref_mut() {
                    r.push(e.tree, ci as u32, v, by);
                }
            }
        }
        if let Some(r) = record {
            for k in heap.iter() {
                let e = &slots[k.slot as usize];
                r.push(e.tree, e.node, e.rep_value, None);
            }
            r.finish();
        }
        Shade {
            value: total,
            clamped_away: clamped,
            evaluated: cut,
        }
    }

    fn shade_stochastic(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade {
        // cut from the bounds alone; a cluster whose bound is infinite (its box holds the
        // point, at a receiver the geometry clamp cannot cap) is always split, and the
        // threshold comes from the finite bounds — else an infinite total would stop the
        // cut at once and leave huge clusters to one sample each (fireflies)
        let mut heap = BinaryHeap::new();
        let mut cut: Vec<(u16, u32)> = Vec::new();
        // (radiance the point has from elsewhere counts in the total: see
        // [`GatherPoint::known`])
        let mut total_bound = luminance(gp.known);
        let finite = |b: f32| if b.is_finite() { b } else { 0.0 };
        for (ti, t) in self.trees.trees.iter().enumerate() {
            let b = self.bound(gp, t.kind, &t.nodes[0], ctx.clamp.bound());
            total_bound += finite(b);
            heap.push(Entry {
                bound: b,
                tree: ti as u16,
                node: 0,
                rep_value: Rgb::ZERO,
                occ: NO_OCCLUDER,
            });
        }
        while let Some(top) = heap.peek() {
            let leaf = self.trees.trees[top.tree as usize].nodes[top.node as usize].is_leaf();
            if leaf
                || (top.bound.is_finite() && top.bound <= self.error * CLUSTER_SHARE * total_bound)
                || cut.len() + heap.len() >= self.max_cut
            {
                let e = heap.pop().unwrap();
                cut.push((e.tree, e.node));
                continue;
            }
            let e = heap.pop().unwrap();
            let t = &self.trees.trees[e.tree as usize];
            let n = &t.nodes[e.node as usize];
            total_bound -= finite(e.bound);
            for ci in [e.node as usize + 1, n.right as usize] {
                let b = self.bound(gp, t.kind, &t.nodes[ci], ctx.clamp.bound());
                total_bound += finite(b);
                heap.push(Entry {
                    bound: b,
                    tree: e.tree,
                    node: ci as u32,
                    rep_value: Rgb::ZERO,
                    occ: NO_OCCLUDER,
                });
            }
        }
        let mut total = Rgb::ZERO;
        let mut clamped = Rgb::ZERO;
        // for the share clamp: the point VPLs drawn, (value, 1/p), and Σ 1/p over the lights
        // drawn that face the point (an unbiased count of those brute force sums)
        let mut spiky = Vec::new();
        let mut count = 0f64;
        for &(ti, ni) in &cut {
            let t = &self.trees.trees[ti as usize];
            let mut i = ni as usize;
            let mut p = 1.0f32;
            // descend: children chosen in proportion to their bounds (intensity if both 0)
            while !t.nodes[i].is_leaf() {
                let (a, b) = (i + 1, t.nodes[i].right as usize);
                let mut wa = self.bound(gp, t.kind, &t.nodes[a], ctx.clamp.bound());
                let mut wb = self.bound(gp, t.kind, &t.nodes[b], ctx.clamp.bound());
                if !(wa.is_finite() && wb.is_finite()) || wa + wb <= 0.0 {
                    wa = luminance(t.nodes[a].intensity());
                    wb = luminance(t.nodes[b].intensity());
                }
                if wa + wb <= 0.0 {
                    p = 0.0;
                    break;
                }
                let pa = wa / (wa + wb);
                if rng.next_f32() < pa {
                    p *= pa;
                    i = a;
                } else {
                    p *= 1.0 - pa;
                    i = b;
                }
            }
            if p > 0.0 {
                let j = t.nodes[i].rep as usize;
                let (v, c, facing) = self.eval_facing(ctx, gp, j, rng, stats);
                let int = self.trees.intensity[j];
                total += v * int / p;
                clamped += c * int / p;
                if facing {
                    count += 1.0 / p as f64;
                }
                if ctx.relative_clamp.is_some() && v != Rgb::ZERO {
                    let point = super::is_point_vpl(ctx, j);
                    if point || p < 1.0 {
                        spiky.push((v * int, 1.0 / p, point));
                    }
                }
            }
        }
        // as brute force cuts each light's share and the matrix methods each
        // representative's: a glossy VPL drawn with a small probability is a firefly
        let before = total;
        total = super::share_clamp(ctx, total, &spiky, count, cut.len());
        clamped += before - total;
        Shade {
            value: total,
            clamped_away: clamped,
            evaluated: cut.len() as u32,
        }
    }
}

impl Solver for Lightcuts {
    fn name(&self) -> String {
        if self.stochastic {
            "slc".into()
        } else {
            "lightcuts".into()
        }
    }

    fn shade(
        &self,
        ctx: &SolveCtx,
        gp: &GatherPoint,
        _subset: Subset,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade {
        if self.stochastic {
            self.shade_stochastic(ctx, gp, rng, stats)
        } else {
            self.shade_deterministic(ctx, gp, rng, stats, None)
        }
    }
}
