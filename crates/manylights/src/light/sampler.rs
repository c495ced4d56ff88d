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
        Self::with_build(kind, bounds, powers, Build::DEFAULT)
    }

    /// [`LightSampler::new`] built as `build` says ([`Build::EARLIER`]: the benchmarks'
    /// baseline).
    #[doc(hidden)]
    pub fn with_build(
        kind: LightSamplerKind,
        bounds: &[Option<LightBounds>],
        powers: &[f32],
        build: Build,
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
            // (only power sampling draws from it)
            alias: if kind == LightSamplerKind::Power {
                AliasTable::new(powers)
            } else {
                AliasTable::default()
            },
            n_lights: n,
        };
        if kind == LightSamplerKind::Bvh {
            let mut items: Vec<(u32, LightBounds)> = bounds
                .iter()
                .enumerate()
                .filter_map(|(i, b)| b.filter(|b| b.phi > 0.0).map(|b| (i as u32, b)))
                .collect();
            if !items.is_empty() {
                let tree = Subtree::build(&mut items, 0, &build);
                s.nodes = tree.nodes;
                s.groups = tree.groups;
                s.set_trails();
            }
        }
        s
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Bytes held: nodes, group entries, trails, the power alias table (power sampling
    /// only).
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<LightNode>()
            + self.groups.len() * std::mem::size_of::<(LightId, f32)>()
            + self.trails.len() * 8
            + self.infinite.len() * 4
            + self.alias.memory_bytes()
    }

    /// Each light's path from the root (see `trails`).
    fn set_trails(&mut self) {
        let mut stack = vec![(0usize, 0u64, 0u32)];
        while let Some((i, trail, depth)) = stack.pop() {
            let node = &self.nodes[i];
            if node.is_leaf() {
                let k = node.child_or_light as usize;
                match node.group_len() {
                    0 => self.trails[k] = trail,
                    len => {
                        for &(id, _) in &self.groups[k..k + len] {
                            self.trails[id.0 as usize] = trail;
                        }
                    }
                }
            } else {
                stack.push((i + 1, trail, depth + 1));
                stack.push((
                    node.child_or_light as usize,
                    trail | (1u64 << depth),
                    depth + 1,
                ));
            }
        }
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
    b.phi * m_omega(b.cos_theta_o, b.cos_theta_e) * kr * b.bounds.surface_area().max(1e-12)
}

/// The solid-angle measure of an emission cone (normals within θo, emission θe beyond).
#[inline]
fn m_omega(cos_theta_o: f32, cos_theta_e: f32) -> f32 {
    // the common cones without their angles: one normal of diffuse emitters (π), and
    // every normal (4π, whatever θe)
    if cos_theta_o >= 1.0 && cos_theta_e == 0.0 {
        return PI;
    }
    if cos_theta_o <= -1.0 {
        return 4.0 * PI;
    }
    cone_measure(cos_theta_o, cos_theta_e)
}

/// [`m_omega`] in full (pbrt-v4's `EvaluateCost` without power and area).
fn cone_measure(cos_theta_o: f32, cos_theta_e: f32) -> f32 {
    let theta_o = cos_theta_o.clamp(-1.0, 1.0).acos();
    let theta_e = cos_theta_e.clamp(-1.0, 1.0).acos();
    let theta_w = (theta_o + theta_e).min(PI);
    let sin_o = theta_o.sin();
    2.0 * PI * (1.0 - cos_theta_o)
        + PI / 2.0
            * (2.0 * theta_w * sin_o - (theta_o - 2.0 * theta_w).cos() - 2.0 * theta_o * sin_o
                + cos_theta_o)
}

/// A light tree being built: its nodes in depth-first order (an interior node's first
/// child follows it; indices relative to the subtree's first node and first group entry).
#[derive(Default)]
struct Subtree {
    nodes: Vec<LightNode>,
    groups: Vec<(LightId, f32)>,
    bounds: Option<LightBounds>,
}

/// How the tree is built (the constants below; [`Build::EARLIER`] for comparison).
#[doc(hidden)]
#[derive(Clone, Copy, Debug)]
pub struct Build {
    /// Nodes of up to this many lights cost their splits with exact cone unions.
    pub exact_max: usize,
    /// Nodes of more than four times this many cost their splits on this many.
    pub sample: usize,
    /// Nodes of at least this many build their two subtrees in parallel.
    pub parallel_min: usize,
}

impl Build {
    pub const DEFAULT: Build = Build {
        exact_max: EXACT_MAX,
        sample: SPLIT_SAMPLE,
        parallel_min: 1 << 16,
    };
    /// The build before issue 34: exact unions, every light costed, one thread.
    pub const EARLIER: Build = Build {
        exact_max: usize::MAX,
        sample: usize::MAX / 8,
        parallel_min: usize::MAX,
    };
}

impl Subtree {
    /// The tree over `items` (reordered) at `depth`.
    fn build(items: &mut [(u32, LightBounds)], depth: u32, b: &Build) -> Subtree {
        let mut t = Subtree::default();
        if items.len() < b.parallel_min {
            t.bounds = Some(t.push(items, depth, b));
            return t;
        }
        let split = Self::split(items, depth, b);
        let (left, right) = items.split_at_mut(split);
        let (l, r) = rayon::join(
            || Subtree::build(left, depth + 1, b),
            || Subtree::build(right, depth + 1, b),
        );
        let (lb, rb) = (l.bounds.expect("built"), r.bounds.expect("built"));
        let u = lb.union(&rb);
        let second = 1 + l.nodes.len() as u32;
        t.nodes.reserve(1 + l.nodes.len() + r.nodes.len());
        t.nodes.push(LightNode::new(&u, second, false));
        t.append(l);
        t.append(r);
        t.bounds = Some(u);
        t
    }

    /// Appends `o` after the nodes here, moving its relative indices.
    fn append(&mut self, o: Subtree) {
        let (node_off, group_off) = (self.nodes.len() as u32, self.groups.len() as u32);
        self.nodes.extend(o.nodes.into_iter().map(|mut n| {
            if !n.is_leaf() {
                n.child_or_light += node_off;
            } else if n.group_len() > 0 {
                n.child_or_light += group_off;
            }
            n
        }));
        self.groups.extend(o.groups);
    }

    /// Where to split `items` (reordered): trails hold 64 levels, so past depth 40 at the
    /// median, which bounds the depth by 40 + log2(n) whatever the cost function does with
    /// degenerate input.
    fn split(items: &mut [(u32, LightBounds)], depth: u32, b: &Build) -> usize {
        if depth >= 40 {
            items.len() / 2
        } else {
            best_split(items, b)
        }
    }

    /// Builds the subtree of `items` at the current end of `nodes`; returns its bounds.
    fn push(&mut self, items: &mut [(u32, LightBounds)], depth: u32, b: &Build) -> LightBounds {
        if items.len() == 1 {
            let (id, lb) = items[0];
            self.nodes.push(LightNode::new(&lb, id, true));
            return lb;
        }
        if groupable(items) {
            let u = items[1..].iter().fold(items[0].1, |u, (_, b)| u.union(b));
            let start = self.groups.len() as u32;
            for &(id, b) in items.iter() {
                self.groups.push((LightId(id), b.phi / u.phi));
            }
            let mut node = LightNode::new(&u, start, true);
            node.flags |= (items.len() as u32) << 8;
            self.nodes.push(node);
            return u;
        }
        let split = Self::split(items, depth, b);
        let me = self.nodes.len();
        self.nodes.push(LightNode::new(&items[0].1, 0, false)); // placeholder
        let (left, right) = items.split_at_mut(split);
        let lb = self.push(left, depth + 1, b);
        let second = self.nodes.len() as u32;
        let rb = self.push(right, depth + 1, b);
        let u = lb.union(&rb);
        self.nodes[me] = LightNode::new(&u, second, false);
        u
    }
}

/// Buckets per axis of a split.
const BUCKETS: usize = 12;

/// Lights a large node's split cost is estimated from (nodes of more than four times as
/// many are sampled).
const SPLIT_SAMPLE: usize = 4096;

/// Lights above which a split's buckets gather their bounds by [`Gather`] instead of exact
/// cone unions (the cost of a split is a heuristic: it need not bound anything; the nodes'
/// own bounds are exact unions of their children's).
pub const EXACT_MAX: usize = 16;

/// A bucket's lights summarised cheaply: their box, power, the box of their emission axes
/// and their widest emission cone, from which a cone around the axes is made at the end
/// (8 angles per split candidate instead of one cone union per light).
#[derive(Clone, Copy)]
struct Gather {
    bounds: Bounds3,
    wmin: Vec3,
    wmax: Vec3,
    /// The widest cone's cosine.
    cos_o: f32,
    cos_e: f32,
    phi: f32,
    two_sided: bool,
    any: bool,
}

impl Gather {
    const EMPTY: Gather = Gather {
        bounds: Bounds3::EMPTY,
        wmin: Vec3::splat(f32::INFINITY),
        wmax: Vec3::splat(f32::NEG_INFINITY),
        cos_o: 1.0,
        cos_e: 1.0,
        phi: 0.0,
        two_sided: false,
        any: false,
    };

    /// One light's gather.
    #[inline]
    fn of(b: &LightBounds) -> Gather {
        Gather {
            bounds: b.bounds,
            wmin: b.w,
            wmax: b.w,
            cos_o: b.cos_theta_o,
            cos_e: b.cos_theta_e,
            phi: b.phi,
            two_sided: b.two_sided,
            any: true,
        }
    }

    #[inline]
    fn merge(&self, o: &Gather) -> Gather {
        Gather {
            bounds: self.bounds.union(&o.bounds),
            wmin: self.wmin.min(o.wmin),
            wmax: self.wmax.max(o.wmax),
            cos_o: self.cos_o.min(o.cos_o),
            cos_e: self.cos_e.min(o.cos_e),
            phi: self.phi + o.phi,
            two_sided: self.two_sided || o.two_sided,
            any: self.any || o.any,
        }
    }

    /// Bounds with a cone around the axes' box: its centre's direction, opened to the
    /// box's farthest corner plus the widest cone (the whole sphere where the box holds
    /// the origin or the corners are a right angle apart) — in cosines, without angles.
    fn bounds(&self) -> LightBounds {
        let c = 0.5 * (self.wmin + self.wmax);
        let (w, cos_theta_o) = if c.length_squared() > 1e-12 && self.cos_o > -1.0 {
            let axis = c.normalize();
            let mut cos_w = 1f32;
            for k in 0..8 {
                let corner = Vec3::new(
                    if k & 1 == 0 { self.wmin.x } else { self.wmax.x },
                    if k & 2 == 0 { self.wmin.y } else { self.wmax.y },
                    if k & 4 == 0 { self.wmin.z } else { self.wmax.z },
                );
                cos_w = cos_w.min(axis.dot(corner.normalize_or_zero()));
            }
            if cos_w > 0.0 {
                // cos(θw + θo), or the sphere past π
                let (sin_w, sin_o) = (
                    safe_sqrt(1.0 - cos_w * cos_w),
                    safe_sqrt(1.0 - sqr(self.cos_o)),
                );
                let cos = cos_w * self.cos_o - sin_w * sin_o;
                let past_pi = cos_w < -self.cos_o; // θw > π − θo
                (axis, if past_pi { -1.0 } else { cos })
            } else {
                (axis, -1.0)
            }
        } else {
            (Vec3::Z, -1.0)
        };
        LightBounds {
            bounds: self.bounds,
            w,
            phi: self.phi,
            cos_theta_o,
            cos_theta_e: self.cos_e,
            two_sided: self.two_sided,
        }
    }
}

/// Each split's two sides (split k: buckets below k, and the rest), where both hold lights.
type Sides = [Option<(LightBounds, LightBounds)>; BUCKETS];

/// [`Sides`] from buckets of `B` (exact [`LightBounds`] or cheap [`Gather`]s), swept from
/// both ends: 2·BUCKETS merges per axis rather than one per bucket per split.
fn sweep<B: Copy>(
    buckets: &[Option<B>; BUCKETS],
    merge: impl Fn(&B, &B) -> B,
    finish: impl Fn(&B) -> LightBounds,
) -> Sides {
    let (mut lefts, mut rights) = ([None; BUCKETS], [None; BUCKETS]);
    let (mut l, mut r): (Option<B>, Option<B>) = (None, None);
    let join = |acc: Option<B>, b: &Option<B>| match (acc, b) {
        (Some(a), Some(b)) => Some(merge(&a, b)),
        (a, b) => a.or(*b),
    };
    for k in 0..BUCKETS {
        l = join(l, &buckets[k]);
        lefts[k] = l;
        r = join(r, &buckets[BUCKETS - 1 - k]);
        rights[BUCKETS - 1 - k] = r;
    }
    let mut sides = [None; BUCKETS];
    for k in 1..BUCKETS {
        if let (Some(l), Some(r)) = (&lefts[k - 1], &rights[k]) {
            sides[k] = Some((finish(l), finish(r)));
        }
    }
    sides
}

/// [`Sides`] from exact cone unions of the buckets' lights.
fn exact_sides(items: &[(u32, LightBounds)], bucket: impl Fn(&LightBounds) -> usize) -> Sides {
    let mut bk: [Option<LightBounds>; BUCKETS] = [None; BUCKETS];
    for (_, b) in items.iter() {
        let t = bucket(b);
        bk[t] = Some(match bk[t] {
            None => *b,
            Some(x) => x.union(b),
        });
    }
    sweep(&bk, |a, b| a.union(b), |b| *b)
}

/// [`Sides`] from [`Gather`]ed buckets.
fn gathered_sides(items: &[(u32, LightBounds)], bucket: impl Fn(&LightBounds) -> usize) -> Sides {
    let mut g = [Gather::EMPTY; BUCKETS];
    for (_, b) in items.iter() {
        let k = bucket(b);
        g[k] = g[k].merge(&Gather::of(b));
    }
    sweep(
        &g.map(|g| g.any.then_some(g)),
        Gather::merge,
        Gather::bounds,
    )
}

/// Index at which to split `items` (reordered in place): the cheapest of [`BUCKETS`]
/// buckets along each axis, or the median when every light sits at one point.
fn best_split(items: &mut [(u32, LightBounds)], build: &Build) -> usize {
    if items.len() == 2 {
        return 1; // (every split of two is this one)
    }
    // a large node's split is costed on an even sample of its lights (they lie in the
    // order the splits above left them, roughly by place), then all are partitioned: one
    // pass over them per level instead of five
    let sampled: Vec<(u32, LightBounds)>;
    let costed: &[(u32, LightBounds)] = if items.len() > 4 * build.sample {
        let stride = items.len() / build.sample;
        sampled = items.iter().step_by(stride).copied().collect();
        &sampled
    } else {
        items
    };
    let mut cb = Bounds3::EMPTY;
    let mut total = Bounds3::EMPTY;
    for (_, b) in costed.iter() {
        cb.extend(b.bounds.center());
        total = total.union(&b.bounds);
    }
    let diag = total.diagonal();
    let mut best = (f32::INFINITY, 0usize, 0usize); // cost, dim, bucket
    for dim in 0..3 {
        let ext = cb.max[dim] - cb.min[dim];
        if !(ext > 0.0) {
            continue;
        }
        let bucket = |b: &LightBounds| {
            (((b.bounds.center()[dim] - cb.min[dim]) / ext * BUCKETS as f32) as usize)
                .min(BUCKETS - 1)
        };
        let sides = if costed.len() <= build.exact_max {
            exact_sides(costed, bucket)
        } else {
            gathered_sides(costed, bucket)
        };
        let kr = diag.max_element() / diag[dim].max(1e-12);
        for (split, (l, r)) in sides
            .iter()
            .enumerate()
            .filter_map(|(k, s)| Some((k, (*s)?)))
        {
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
    // (lights outside the sample's range clamp to the end buckets)
    let bucket_of = |b: &LightBounds| {
        (((b.bounds.center()[dim] - cb.min[dim]) / ext * BUCKETS as f32).max(0.0) as usize)
            .min(BUCKETS - 1)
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
