//! A lightcut's record (its clusters and how each was seen), kept by full cuts so that
//! reconstruction cuts at the points between them can follow theirs
//! ([`super::reconstruct`]), and the constants cuts share.

use super::Shade;
use crate::geometry::patches::PatchKey;
use crate::geometry::Hit;
use crate::math::{luminance, Rgb};
use crate::stats::RayStats;
use glam::Vec3;

/// Share of the pixel error target each cluster's bound may take. Walter et al. stop when
/// every cluster's bound is below the target itself; cluster errors then add up to several
/// times the target (measured here: 6% worst-case and a quarter of the pixels beyond 2% on
/// the Cornell box). A quarter of it keeps ≥ 99% of the pixels within the target on every
/// test scene (see tests/lightcuts.rs).
pub const CLUSTER_SHARE: f32 = 0.25;

/// What the blocked test of lightcuts gives for a cluster two patches block together (a
/// room's corner), and a cut's record for a dark cluster no patch blocked.
pub(crate) const TWO_PATCHES: PatchKey = [u32::MAX; 3];

/// An [`Occluder`] index meaning that nothing blocks the representative.
pub const NO_OCCLUDER: u32 = u32::MAX;

/// What blocks a cluster's representative: a triangle its shadow ray meets, and the
/// ray's origin and length. A cluster all of whose lights lie behind the same opaque planar
/// patch (see [`crate::geometry::patches`]) — a directional cluster's whole cone of
/// directions, a positional cluster's whole box — is dark at the gather point: it is
/// resolved, exactly, without refining. The sun and sky behind a room's walls, and the
/// lights they leave outside, would otherwise keep bounds that ignore visibility, and fill
/// the cut.
#[derive(Clone, Copy)]
pub struct Occluder {
    pub(crate) hit: Hit,
    pub(crate) o: Vec3,
    pub(crate) tmax: f32,
}

/// The clusters of one gather point's cut: (tree << 32 | node) keys, sorted, and how the
/// cluster's representative was seen there: lit (a nonzero response with visibility), dark,
/// or dark with the whole cluster behind one opaque patch.
#[derive(Clone, Debug, Default)]
pub struct CutRecord {
    keys: Vec<u64>,
    pub(crate) seen: Vec<Seen>,
    /// The cut's own result.
    pub(crate) shade: Shade,
    pub(crate) stats: RayStats,
}

/// How a cut's cluster was seen: lit, dark, or blocked whole by one patch (the cluster's
/// lights all lie behind it: the blocked test of lightcuts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Seen {
    Lit,
    Dark,
    Behind(PatchKey),
}

/// Where a tree node lies relative to a sample's cut: the index of the sample's cluster it
/// is at or below, or [`ABOVE`] (the sample refined it). (An index, not the [`Seen`]
/// itself: the walk's stack copies four of these per node.)
pub(crate) type Side = u32;

pub(crate) const ABOVE: Side = u32::MAX;

impl CutRecord {
    /// Records a cluster of the cut, with its representative's `response` and, when it
    /// was resolved as blocked, the patch `behind` which it lies.
    pub(crate) fn push(&mut self, tree: u16, node: u32, response: Rgb, behind: Option<PatchKey>) {
        self.keys.push(key(tree, node));
        self.seen.push(match behind {
            Some(p) if p != TWO_PATCHES => Seen::Behind(p),
            _ if luminance(response) > 0.0 => Seen::Lit,
            _ => Seen::Dark,
        });
    }

    /// Sorts the clusters by key (after the cut is complete).
    pub(crate) fn finish(&mut self) {
        let mut order: Vec<u32> = (0..self.keys.len() as u32).collect();
        order.sort_unstable_by_key(|&i| self.keys[i as usize]);
        self.keys = order.iter().map(|&i| self.keys[i as usize]).collect();
        self.seen = order.iter().map(|&i| self.seen[i as usize]).collect();
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// `node` of `tree` as this cut sees it, given that its parent lay above the cut and
    /// that nodes are asked for in increasing key order (a preorder walk of the trees, in
    /// order): `cursor` is this cut's first cluster not yet met.
    #[inline]
    pub(crate) fn side(&self, tree: u16, node: u32, cursor: &mut usize) -> Side {
        let k = key(tree, node);
        // clusters of subtrees the walk did not enter lie behind it (for a subtree the
        // walk skips, no cut lay below its root: none do in practice)
        while self.keys.get(*cursor).is_some_and(|&c| c < k) {
            *cursor += 1;
        }
        match self.keys.get(*cursor) {
            Some(&c) if c == k => {
                *cursor += 1;
                (*cursor - 1) as Side
            }
            _ => ABOVE,
        }
    }
}

#[inline]
fn key(tree: u16, node: u32) -> u64 {
    (tree as u64) << 32 | node as u64
}
