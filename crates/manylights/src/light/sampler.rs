//! Choosing which light to sample from a shading point.
//!
//! The default is a light BVH in the manner of pbrt-v4's `BVHLightSampler` (after Conty
//! Estevez & Kulla 2018): each node bounds its lights' positions, emission directions (a
//! cone) and power; a point descends by the ratio of the children's importance bounds, so a
//! sample costs O(log n) whatever the number of lights. Infinite lights are chosen beside
//! the tree with a fixed probability. `Power` (alias table) and `Uniform` are kept for
//! comparison.

use super::LightCtx;
use crate::geometry::LightId;
use crate::math::cone::{cos_sub, sin_sub, union_cos};
use crate::math::{safe_sqrt, sqr, Bounds3, PI};
use crate::sampling::AliasTable;
use glam::Vec3;

/// Spatial and directional bounds of some emitters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightBounds {
    pub bounds: Bounds3,
    /// Principal emission direction.
    pub w: Vec3,
    /// Scalar power.
    pub phi: f32,
    /// Cosine of the cone of normals around `w`.
    pub cos_theta_o: f32,
    /// Cosine of the extra spread of emission beyond the normals (π/2 for diffuse).
    pub cos_theta_e: f32,
    pub two_sided: bool,
}

impl LightBounds {
    /// Conservative importance of these lights at `p` with normal `n` (zero `n`: none).
    pub fn importance(&self, p: Vec3, n: Vec3) -> f32 {
        // (pbrt-v4 clamps the squared distance by half the diagonal's length, not its square)
        let pc = self.bounds.center();
        let d2 = (p - pc)
            .length_squared()
            .max(self.bounds.diagonal().length() * 0.5);
        let wi = (p - pc).normalize_or_zero();
        let mut cos_w = self.w.dot(wi);
        if self.two_sided {
            cos_w = cos_w.abs();
        }
        let sin_w = safe_sqrt(1.0 - cos_w * cos_w);
        // cone of directions the box subtends from p
        let (c, r) = self.bounds.bounding_sphere();
        let dc2 = (p - c).length_squared();
        let (cos_b, sin_b) = if dc2 < r * r {
            (-1.0, 0.0)
        } else {
            (safe_sqrt(1.0 - r * r / dc2), (r * r / dc2).sqrt())
        };
        let sin_o = safe_sqrt(1.0 - sqr(self.cos_theta_o));
        let cos_x = cos_sub(sin_w, cos_w, sin_o, self.cos_theta_o);
        let sin_x = sin_sub(sin_w, cos_w, sin_o, self.cos_theta_o);
        let cos_p = cos_sub(sin_x, cos_x, sin_b, cos_b);
        if cos_p <= self.cos_theta_e {
            return 0.0;
        }
        let mut imp = self.phi * cos_p / d2;
        if n != Vec3::ZERO {
            let cos_i = wi.dot(n).abs();
            let sin_i = safe_sqrt(1.0 - cos_i * cos_i);
            imp *= cos_sub(sin_i, cos_i, sin_b, cos_b);
        }
        imp.max(0.0)
    }

    pub fn union(&self, o: &LightBounds) -> LightBounds {
        if self.phi == 0.0 {
            return *o;
        }
        if o.phi == 0.0 {
            return *self;
        }
        let (w, cos_o) = union_cos(self.w, self.cos_theta_o, o.w, o.cos_theta_o);
        LightBounds {
            bounds: self.bounds.union(&o.bounds),
            w,
            phi: self.phi + o.phi,
            cos_theta_o: cos_o,
            cos_theta_e: self.cos_theta_e.min(o.cos_theta_e),
            two_sided: self.two_sided || o.two_sided,
        }
    }
}

/// Light-BVH node: what [`LightBounds::importance`] needs, precomputed. 64 bytes.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
struct LightNode {
    /// Centre of the bounding box.
    center: [f32; 3],
    /// Half the box diagonal's length (the distance clamp of the importance).
    half_diag: f32,
    /// Principal emission direction.
    w: [f32; 3],
    /// Squared radius of the box's bounding sphere.
    radius2: f32,
    phi: f32,
    cos_theta_o: f32,
    sin_theta_o: f32,
    cos_theta_e: f32,
    /// Leaf: the light index (a group leaf: the index of its first entry in
    /// [`LightSampler::groups`]); interior: index of the second child (the first follows).
    child_or_light: u32,
    /// bit 0: leaf; bit 1: two-sided; bits 8..: lights in a group leaf (0: a single light)
    flags: u32,
    _pad: [u32; 2],
}
const _: () = assert!(std::mem::size_of::<LightNode>() == 64);

impl LightNode {
    fn new(lb: &LightBounds, child_or_light: u32, leaf: bool) -> LightNode {
        let (c, r) = lb.bounds.bounding_sphere();
        LightNode {
            center: c.to_array(),
            half_diag: lb.bounds.diagonal().length() * 0.5,
            w: lb.w.to_array(),
            radius2: r * r,
            phi: lb.phi,
            cos_theta_o: lb.cos_theta_o,
            sin_theta_o: safe_sqrt(1.0 - sqr(lb.cos_theta_o)),
            cos_theta_e: lb.cos_theta_e,
            child_or_light,
            flags: leaf as u32 | ((lb.two_sided as u32) << 1),
            _pad: [0; 2],
        }
    }

    /// Same value as [`LightBounds::importance`] of the node's bounds (tested).
    #[inline]
    fn importance(&self, p: Vec3, n: Vec3) -> f32 {
        let d = p - Vec3::from_array(self.center);
        let dist2 = d.length_squared();
        let d2 = dist2.max(self.half_diag);
        let wi = if dist2 > 0.0 {
            d * (1.0 / dist2.sqrt())
        } else {
            Vec3::ZERO
        };
        let mut cos_w = Vec3::from_array(self.w).dot(wi);
        if self.flags & 2 != 0 {
            cos_w = cos_w.abs();
        }
        let sin_w = safe_sqrt(1.0 - cos_w * cos_w);
        let (cos_b, sin_b) = if dist2 < self.radius2 {
            (-1.0, 0.0)
        } else {
            let s2 = self.radius2 / dist2;
            (safe_sqrt(1.0 - s2), s2.sqrt())
        };
        let cos_x = cos_sub(sin_w, cos_w, self.sin_theta_o, self.cos_theta_o);
        let sin_x = sin_sub(sin_w, cos_w, self.sin_theta_o, self.cos_theta_o);
        let cos_p = cos_sub(sin_x, cos_x, sin_b, cos_b);
        if cos_p <= self.cos_theta_e {
            return 0.0;
        }
        let mut imp = self.phi * cos_p / d2;
        if n != Vec3::ZERO {
            let cos_i = wi.dot(n).abs();
            let sin_i = safe_sqrt(1.0 - cos_i * cos_i);
            imp *= cos_sub(sin_i, cos_i, sin_b, cos_b);
        }
        imp.max(0.0)
    }

    #[inline]
    fn is_leaf(&self) -> bool {
        self.flags & 1 != 0
    }

    /// Lights in a group leaf; 0 for a single-light leaf or an interior node.
    #[inline]
    fn group_len(&self) -> usize {
        (self.flags >> 8) as usize
    }
}

/// Most lights one group leaf holds.
const GROUP_MAX: usize = 8;

/// Whether these lights may share one leaf, chosen among by power. When their bounds agree
/// (box within 1e-4 of its diagonal, one emission cone, the same spread and sidedness), the
/// importance of each is its power times one common factor, so descending to each through
/// interior nodes would pick it with its power share anyway; the leaf saves those
/// importance tests. The two triangles of an axis-aligned rectangular emitter are the common
/// case. (Where every importance is zero the tree picks none and the leaf still picks one;
/// such a light gives nothing there, and `pmf` agrees with `sample` either way.)
fn groupable(items: &[(u32, LightBounds)]) -> bool {
    if items.len() < 2 || items.len() > GROUP_MAX {
        return false;
    }
    let a = &items[0].1;
    let tol = a.bounds.diagonal().length() * 1e-4;
    items[1..].iter().all(|(_, b)| {
        (b.bounds.min - a.bounds.min).abs().max_element() <= tol
            && (b.bounds.max - a.bounds.max).abs().max_element() <= tol
            && b.w.dot(a.w) >= 1.0 - 1e-6
            && (b.cos_theta_o - a.cos_theta_o).abs() <= 1e-6
            && (b.cos_theta_e - a.cos_theta_e).abs() <= 1e-6
            && b.two_sided == a.two_sided
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LightSamplerKind {
    Uniform,
    Power,
    #[default]
    Bvh,
}

#[derive(Clone, Debug, Default)]
pub struct LightSampler {
    pub kind: LightSamplerKind,
    nodes: Vec<LightNode>,
    /// Entries of the group leaves: a light and its share of its group's power.
    groups: Vec<(LightId, f32)>,
    /// Per light: path from the root (bit k = went to the second child at depth k), or
    /// u64::MAX if the light is not in the tree.
    trails: Vec<u64>,
    infinite: Vec<LightId>,
    alias: AliasTable,
    n_lights: usize,
}

impl LightSampler {
    /// `bounds[i]` is None for infinite lights.
    pub fn new(
        kind: LightSamplerKind,
        bounds: &[Option<LightBounds>],
        powers: &[f32],
    ) -> LightSampler {
        let n = bounds.len();
        let infinite: Vec<LightId> = (0..n)
            .filter(|&i| bounds[i].is_none() && powers[i] > 0.0)
            .map(|i| LightId(i as u32))
            .collect();
        let mut s = LightSampler {
            kind,
            nodes: Vec::new(),
            groups: Vec::new(),
            trails: vec![u64::MAX; n],
            infinite,
            alias: AliasTable::new(powers),
            n_lights: n,
        };
        if kind == LightSamplerKind::Bvh {
            let mut items: Vec<(u32, LightBounds)> = bounds
                .iter()
                .enumerate()
                .filter_map(|(i, b)| b.filter(|b| b.phi > 0.0).map(|b| (i as u32, b)))
                .collect();
            if !items.is_empty() {
                s.build(&mut items, 0, 0);
            }
        }
        s
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Builds the subtree of `items` at the current end of `nodes`; returns its bounds.
    fn build(&mut self, items: &mut [(u32, LightBounds)], trail: u64, depth: u32) -> LightBounds {
        if items.len() == 1 {
            let (id, lb) = items[0];
            self.nodes.push(LightNode::new(&lb, id, true));
            self.trails[id as usize] = trail;
            return lb;
        }
        if groupable(items) {
            let u = items[1..].iter().fold(items[0].1, |u, (_, b)| u.union(b));
            let start = self.groups.len() as u32;
            for &(id, b) in items.iter() {
                self.groups.push((LightId(id), b.phi / u.phi));
                self.trails[id as usize] = trail;
            }
            let mut node = LightNode::new(&u, start, true);
            node.flags |= (items.len() as u32) << 8;
            self.nodes.push(node);
            return u;
        }
        // trails hold 64 levels: past depth 40 split at the median, which bounds the depth
        // by 40 + log2(n) whatever the cost function does with degenerate input
        let split = if depth >= 40 {
            items.len() / 2
        } else {
            best_split(items)
        };
        let me = self.nodes.len();
        self.nodes.push(LightNode::new(&items[0].1, 0, false)); // placeholder
        let (left, right) = items.split_at_mut(split);
        let lb = self.build(left, trail, depth + 1);
        let second = self.nodes.len() as u32;
        let rb = self.build(right, trail | (1u64 << depth), depth + 1);
        let u = lb.union(&rb);
        self.nodes[me] = LightNode::new(&u, second, false);
        u
    }

    fn p_infinite(&self) -> f32 {
        let ni = self.infinite.len() as f32;
        if ni == 0.0 {
            0.0
        } else if self.nodes.is_empty() {
            1.0
        } else {
            ni / (ni + 1.0)
        }
    }

    /// Chooses a light for `ctx`; returns it with its probability.
    #[inline]
    pub fn sample(&self, ctx: &LightCtx, u: f32) -> Option<(LightId, f32)> {
        match self.kind {
            LightSamplerKind::Uniform => {
                if self.n_lights == 0 {
                    return None;
                }
                let i = ((u * self.n_lights as f32) as usize).min(self.n_lights - 1);
                Some((LightId(i as u32), 1.0 / self.n_lights as f32))
            }
            LightSamplerKind::Power => {
                if self.alias.is_empty() {
                    return None;
                }
                let (i, p, _) = self.alias.sample(u);
                (p > 0.0).then_some((LightId(i as u32), p))
            }
            LightSamplerKind::Bvh => {
                let pinf = self.p_infinite();
                if u < pinf {
                    let k = self.infinite.len();
                    let i = ((u / pinf * k as f32) as usize).min(k - 1);
                    return Some((self.infinite[i], pinf / k as f32));
                }
                if self.nodes.is_empty() {
                    return None;
                }
                // (without infinite lights u is already what the tree needs: the division
                // was a dependency on the path of every light choice)
                let mut u = if pinf > 0.0 {
                    ((u - pinf) / (1.0 - pinf)).min(1.0 - f32::EPSILON)
                } else {
                    u.min(1.0 - f32::EPSILON)
                };
                let mut pmf = 1.0 - pinf;
                let mut i = 0usize;
                loop {
                    let node = &self.nodes[i];
                    if node.is_leaf() {
                        return Some(self.pick_in_leaf(node, u, pmf));
                    }
                    let (a, b) = (i + 1, node.child_or_light as usize);
                    let ia = self.nodes[a].importance(ctx.p, ctx.n);
                    let ib = self.nodes[b].importance(ctx.p, ctx.n);
                    if ia == 0.0 && ib == 0.0 {
                        return None;
                    }
                    let pa = ia / (ia + ib);
                    if u < pa {
                        pmf *= pa;
                        u = (u / pa).min(1.0 - f32::EPSILON);
                        i = a;
                    } else {
                        pmf *= 1.0 - pa;
                        u = ((u - pa) / (1.0 - pa)).min(1.0 - f32::EPSILON);
                        i = b;
                    }
                }
            }
        }
    }

    /// Probability that [`Self::sample`] picks `id` from `ctx`.
    #[inline]
    pub fn pmf(&self, ctx: &LightCtx, id: LightId) -> f32 {
        match self.kind {
            LightSamplerKind::Uniform => 1.0 / self.n_lights.max(1) as f32,
            LightSamplerKind::Power => self.alias.pmf(id.0 as usize),
            LightSamplerKind::Bvh => {
                let trail = self.trails[id.0 as usize];
                if trail == u64::MAX {
                    return if self.infinite.contains(&id) {
                        self.p_infinite() / self.infinite.len() as f32
                    } else {
                        0.0
                    };
                }
                let mut pmf = 1.0 - self.p_infinite();
                let mut i = 0usize;
                let mut depth = 0;
                while !self.nodes[i].is_leaf() {
                    let (a, b) = (i + 1, self.nodes[i].child_or_light as usize);
                    let ia = self.nodes[a].importance(ctx.p, ctx.n);
                    let ib = self.nodes[b].importance(ctx.p, ctx.n);
                    if ia + ib == 0.0 {
                        return 0.0;
                    }
                    if trail & (1u64 << depth) != 0 {
                        pmf *= ib / (ia + ib);
                        i = b;
                    } else {
                        pmf *= ia / (ia + ib);
                        i = a;
                    }
                    depth += 1;
                }
                let node = &self.nodes[i];
                match node.group_len() {
                    0 => pmf,
                    n => self.groups[node.child_or_light as usize..][..n]
                        .iter()
                        .find(|(l, _)| *l == id)
                        .map_or(0.0, |(_, share)| pmf * share),
                }
            }
        }
    }

    /// The light a leaf gives for `u` (a group leaf: by power share), and its probability.
    #[inline]
    fn pick_in_leaf(&self, node: &LightNode, u: f32, pmf: f32) -> (LightId, f32) {
        let n = node.group_len();
        if n == 0 {
            return (LightId(node.child_or_light), pmf);
        }
        let group = &self.groups[node.child_or_light as usize..][..n];
        let mut acc = 0.0;
        for &(id, share) in &group[..n - 1] {
            acc += share;
            if u < acc {
                return (id, pmf * share);
            }
        }
        let (id, share) = group[n - 1];
        (id, pmf * share)
    }
}

/// Orientation-aware cost of a cluster (pbrt-v4's `EvaluateCost`): power × the solid angle
/// measure of its emission cone × its surface area.
fn cluster_cost(b: &LightBounds, kr: f32) -> f32 {
    let theta_o = b.cos_theta_o.clamp(-1.0, 1.0).acos();
    let theta_e = b.cos_theta_e.clamp(-1.0, 1.0).acos();
    let theta_w = (theta_o + theta_e).min(PI);
    let sin_o = theta_o.sin();
    let m_omega = 2.0 * PI * (1.0 - b.cos_theta_o)
        + PI / 2.0
            * (2.0 * theta_w * sin_o - (theta_o - 2.0 * theta_w).cos() - 2.0 * theta_o * sin_o
                + b.cos_theta_o);
    b.phi * m_omega * kr * b.bounds.surface_area().max(1e-12)
}

/// Index at which to split `items` (reordered in place): the cheapest of 12 buckets along
/// each axis, or the median when every light sits at one point.
fn best_split(items: &mut [(u32, LightBounds)]) -> usize {
    const BUCKETS: usize = 12;
    let mut cb = Bounds3::EMPTY;
    let mut total = items[0].1;
    for (k, (_, b)) in items.iter().enumerate() {
        cb.extend(b.bounds.center());
        if k > 0 {
            total = total.union(b);
        }
    }
    let diag = total.bounds.diagonal();
    let mut best = (f32::INFINITY, 0usize, 0usize); // cost, dim, bucket
    for dim in 0..3 {
        let ext = cb.max[dim] - cb.min[dim];
        if !(ext > 0.0) {
            continue;
        }
        let mut bk: Vec<Option<LightBounds>> = vec![None; BUCKETS];
        for (_, b) in items.iter() {
            let t = ((b.bounds.center()[dim] - cb.min[dim]) / ext * BUCKETS as f32) as usize;
            let t = t.min(BUCKETS - 1);
            bk[t] = Some(match bk[t] {
                None => *b,
                Some(x) => x.union(b),
            });
        }
        let kr = diag.max_element() / diag[dim].max(1e-12);
        for split in 1..BUCKETS {
            let fold = |r: std::ops::Range<usize>| -> Option<LightBounds> {
                bk[r]
                    .iter()
                    .flatten()
                    .fold(None, |acc: Option<LightBounds>, b| {
                        Some(match acc {
                            None => *b,
                            Some(a) => a.union(b),
                        })
                    })
            };
            let (Some(l), Some(r)) = (fold(0..split), fold(split..BUCKETS)) else {
                continue;
            };
            let cost = cluster_cost(&l, kr) + cluster_cost(&r, kr);
            if cost < best.0 {
                best = (cost, dim, split);
            }
        }
    }
    if best.0.is_infinite() {
        return items.len() / 2;
    }
    let (_, dim, split) = best;
    let ext = cb.max[dim] - cb.min[dim];
    let bucket_of = |b: &LightBounds| {
        (((b.bounds.center()[dim] - cb.min[dim]) / ext * BUCKETS as f32) as usize).min(BUCKETS - 1)
    };
    // partition
    let mut i = 0;
    for j in 0..items.len() {
        if bucket_of(&items[j].1) < split {
            items.swap(i, j);
            i += 1;
        }
    }
    if i == 0 || i == items.len() {
        items.len() / 2
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    #[test]
    fn node_importance_equals_bounds_importance() {
        let mut rng = Pcg32::new(1, 1);
        let mut r = || rng.next_f32();
        for _ in 0..2000 {
            let lo = Vec3::new(r(), r(), r()) * 4.0 - 2.0;
            let lb = LightBounds {
                bounds: Bounds3 {
                    min: lo,
                    max: lo + Vec3::new(r(), r(), r()),
                },
                w: Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5).normalize(),
                phi: r() * 10.0,
                cos_theta_o: r() * 2.0 - 1.0,
                cos_theta_e: r() * 0.5,
                two_sided: r() < 0.3,
            };
            let node = LightNode::new(&lb, 0, true);
            let p = Vec3::new(r(), r(), r()) * 6.0 - 3.0;
            let n = if r() < 0.5 {
                Vec3::ZERO
            } else {
                Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5).normalize()
            };
            let (a, b) = (lb.importance(p, n), node.importance(p, n));
            assert!((a - b).abs() <= 1e-4 * a.max(b) + 1e-7, "{a} vs {b}");
        }
    }
}
