//! Lightcuts (Walter et al. 2005): a cut through the light trees per gather point, its
//! error bounded.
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
//! A cluster whose lights all lie behind the wall its representative's shadow ray hit (a
//! planar patch of the scene, [`crate::geometry::patches`]) is resolved as dark instead of
//! refined. A directional cluster (sun and sky) whose lights all come from directions
//! outside the openings through which the gather point's region sees the sky (the scene's
//! sky guide, [`crate::light::guide`]) keeps its representative's estimate unrefined. The
//! stochastic variant is [`super::slc`].
//!
//! Parameters: `error` (relative threshold, default 0.02), `max_cut` (default 1000).

use super::cut::{CutRecord, Occluder, CLUSTER_SHARE, NO_OCCLUDER, TWO_PATCHES};
use super::lighttree::{cluster_bound, LightTrees, LtNode, TreeKind};
use super::{PointSolver, Shade, Subset};
use crate::gather::GatherPoint;
use crate::geometry::patches::{PatchKey, PyramidCache};
use crate::light::guide::BinSet;
use crate::light::LightCtx;
use crate::math::{luminance, prefetch, Rgb};
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use glam::Vec3;
use std::collections::BinaryHeap;

/// Whether node `i` of a directional tree (whose per-node bins are `bins`) has no light in
/// the `open` bins (false for the other trees, which keep no bins).
#[inline]
fn outside(bins: &[BinSet], i: usize, open: &BinSet) -> bool {
    bins.get(i)
        .is_some_and(|b| b.iter().zip(open).all(|(x, y)| x & y == 0))
}

#[derive(Clone)]
pub struct Lightcuts {
    pub trees: LightTrees,
    pub error: f32,
    pub max_cut: usize,
    /// Resolve directional clusters blocked by one wall (see [`Occluder`]), or lying
    /// wholly outside the openings through which the gather point's region sees the sky
    /// (the scene's sky guide, `crate::light::guide`), without refining them; off only
    /// to measure what it saves.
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
            cull_blocked: true,
        }
    }

    /// A representative's response and clamped-away response, and what blocks it: with
    /// `cull_blocked`, for a cluster that is not a `leaf`, the triangle its shadow ray
    /// meets is kept in `occluders` (the index returned; `NO_OCCLUDER` when nothing blocks
    /// it).
    #[inline]
    #[allow(clippy::too_many_arguments)] // the shading state, each used
    fn eval_rep(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        j: usize,
        stats: &mut RayStats,
        occluders: &mut Vec<Occluder>,
        leaf: bool,
    ) -> (Rgb, Rgb, u32) {
        let keep = (self.cull_blocked && !leaf).then_some(occluders);
        let (v, c, _, occ) = self.trees.shadowed(cols, gp, j, stats, keep);
        (v, c, occ)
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
        cols: &Columns,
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
        let geometry = &cols.scene.geometry;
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
    /// [`CutRecord`]) for reconstruction cuts at nearby gather points.
    pub(crate) fn shade_deterministic(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        stats: &mut RayStats,
        record: Option<&mut CutRecord>,
    ) -> Shade {
        let roots: Vec<(u16, u32)> = (0..self.trees.trees.len() as u16).map(|t| (t, 0)).collect();
        self.refine_from(cols, gp, &roots, stats, record)
    }

    /// The deterministic cut refined from the clusters `start` (tree, node): the trees'
    /// roots, or any other cut through them (a reconstruction cut's guess).
    pub(crate) fn refine_from(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        start: &[(u16, u32)],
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
        // the bins through which this point's region sees the sky, where a guide knows
        let open = self
            .cull_blocked
            .then(|| cols.scene.lights.guided())
            .flatten()
            .and_then(|g| {
                g.open_bins(&LightCtx::at_surface(
                    gp.p,
                    gp.shading_normal(),
                    gp.bsdf.bsdf.transmits(),
                ))
            });
        for &(ti, ni) in start {
            let t = &self.trees.trees[ti as usize];
            let root = &t.nodes[ni as usize];
            let (v, c, occ) = self.eval_rep(
                cols,
                gp,
                root.rep as usize,
                stats,
                &mut occluders,
                root.is_leaf(),
            );
            clamped += c * root.intensity();
            let est = v * root.intensity();
            total += est;
            let by = (!root.is_leaf() && occ != NO_OCCLUDER)
                .then(|| self.blocked(cols, gp, t.kind, root, &occluders[occ as usize], &mut cache))
                .flatten();
            if root.is_leaf() || by.is_some() {
                exact += 1;
                if let Some(r) = record.as_deref_mut() {
                    r.push(ti, ni, v, by);
                }
                continue;
            }
            let bound = cluster_bound(gp, t.kind, root, cols.clamp.bound());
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
                    let (v, cl, occ) =
                        self.eval_rep(cols, gp, c.rep as usize, stats, &mut occluders, c.is_leaf());
                    if cl != Rgb::ZERO {
                        // (rarely: the intensity is another cache miss)
                        clamped += cl * self.trees.intensity[c.rep as usize];
                    }
                    (v, occ)
                };
                let est = v * c.intensity();
                total += est;
                let by = (!c.is_leaf() && occ != NO_OCCLUDER)
                    .then(|| {
                        self.blocked(cols, gp, t.kind, c, &occluders[occ as usize], &mut cache)
                    })
                    .flatten();
                // (a directional cluster outside the region's openings is taken as dark
                // there: its representative's estimate stands, unrefined)
                let closed =
                    by.is_none() && !c.is_leaf() && open.is_some_and(|o| outside(&t.bins, ci, o));
                if !c.is_leaf() && by.is_none() && !closed {
                    let bound = cluster_bound(gp, t.kind, c, cols.clamp.bound());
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
}

impl PointSolver for Lightcuts {
    fn name(&self) -> String {
        "lightcuts".into()
    }

    fn shade(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        _subset: Subset,
        _rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade {
        self.shade_deterministic(cols, gp, stats, None)
    }
}
