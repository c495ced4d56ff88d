//! The light tree of lightcuts (Walter et al. 2005): a binary hierarchy over the virtual
//! lights, one tree per kind of bound — oriented (cosine emitters: area-light points and
//! diffuse VPLs), omni (points, spots, glossy VPLs and VSLs) and directional — each node
//! holding its lights' total intensity, bounding box, cone of normals and a representative
//! chosen among its lights in proportion to intensity.
//!
//! Built top-down in O(n log n): each node splits its lights at the cheapest of 16 bins by
//! Walter's cluster metric I·(diag² + c²(1 − cos θ)²), along the widest axis of their
//! positions or (oriented trees) of their normals; nodes of ≤ 64 lights try every split
//! exactly. A node's cone is centred on its normals' mean direction, as wide as the
//! farthest. Subtrees are built in parallel. Nodes are 64 bytes ([`LtNode`], one cache line), stored depth first (the first child
//! follows its parent).

mod eval;

pub use eval::cluster_bound;

use crate::light::guide::{bin_index, BinSet, BINS};
use crate::math::{decode_octahedral, encode_octahedral, luminance, Bounds3, Rgb};
use crate::sampling::rng::hash3;
use crate::vpl::{LightCache, VirtualLights, VlKind};
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TreeKind {
    Oriented,
    Omni,
    Directional,
}

/// Light-tree node (64 bytes, aligned: one cache line).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct LtNode {
    /// Bounds of the lights' positions (directional: of their unit directions).
    pub bmin: [f32; 3],
    pub bmax: [f32; 3],
    /// Axis of the cone of normals (oriented trees), unit.
    pub axis: [f32; 3],
    /// Cosine of the cone's half angle (−1: any direction).
    pub cos_half: f32,
    /// Total intensity of the subtree's lights (see [`light_intensity`]).
    pub intensity: [f32; 3],
    /// Index (into the virtual lights) of the representative light.
    pub rep: u32,
    /// Index of the second child; `u32::MAX` for a leaf (then `rep` is the light).
    pub right: u32,
    /// Smallest and largest VSL radius below (two half floats; 0 for point lights).
    pub radii: u32,
}
const _: () = assert!(std::mem::size_of::<LtNode>() == 64);

impl LtNode {
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.right == u32::MAX
    }
    #[inline]
    pub fn bounds(&self) -> Bounds3 {
        Bounds3 {
            min: Vec3::from_array(self.bmin),
            max: Vec3::from_array(self.bmax),
        }
    }
    #[inline]
    pub fn intensity(&self) -> Rgb {
        Vec3::from_array(self.intensity)
    }
    #[inline]
    pub fn axis(&self) -> Vec3 {
        Vec3::from_array(self.axis)
    }
    /// A directional node's cone of travel directions, from the bounding sphere of its box
    /// of unit directions: (unit axis, cosine of the half angle; −1 when it holds them all).
    #[inline]
    pub fn direction_cone(&self) -> (Vec3, f32) {
        let b = self.bounds();
        let c = b.center();
        let len = c.length();
        let r = b.diagonal().length() * 0.5;
        if len > r && len > 0.0 {
            (c / len, (1.0 - (r / len) * (r / len)).max(0.0).sqrt())
        } else {
            (Vec3::Z, -1.0)
        }
    }
    pub fn radii(&self) -> (f32, f32) {
        (
            half::f16::from_bits((self.radii & 0xffff) as u16).to_f32(),
            half::f16::from_bits((self.radii >> 16) as u16).to_f32(),
        )
    }
}

/// Representatives per node beyond [`LtNode::rep`]: each chosen like it, among the
/// node's lights in proportion to intensity, and together with it a systematic sample of
/// them (see [`LightTree::rep`]).
pub const ALT_REPS: usize = 3;
// the offsets of `alt_reps` stratify [0, 1) only for a power of two of representatives
const _: () = assert!((1 + ALT_REPS).is_power_of_two());

#[derive(Clone, Debug)]
pub struct LightTree {
    pub kind: TreeKind,
    pub nodes: Vec<LtNode>,
    /// Per node, its other representatives (see `alt_reps`): for a leaf, its light.
    pub alt: Vec<[u32; ALT_REPS]>,
    /// Directional trees, per node: the sky guide's direction bins its lights come from
    /// (`light::guide::BinSet`; empty for the other trees).
    pub bins: Vec<BinSet>,
}

impl LightTree {
    /// Representative `k` (0 ..= [`ALT_REPS`]) of node `i`: 0 is the node's own.
    #[inline]
    pub fn rep(&self, i: usize, k: usize) -> u32 {
        if k == 0 {
            self.nodes[i].rep
        } else {
            self.alt[i][k - 1]
        }
    }
}

/// The other representatives of every node: with the first, a systematic sample of the
/// node's lights in proportion to intensity. Lights in depth-first order lay the node's
/// intensity out on [0, 1); the first representative sits at some t₀ there (uniform, as it
/// was drawn in proportion to intensity), representative k at t₀ plus the radical inverse
/// of k (mod 1; 1 + [`ALT_REPS`] a power of two). Each is drawn in proportion to intensity
/// like the first, but together they spread over the cluster (depth-first order keeps
/// neighbours together) instead of falling where they will: the cbox's further samples per
/// pair vary less.
fn alt_reps(nodes: &[LtNode], seed: u64) -> Vec<[u32; ALT_REPS]> {
    let share = |i: usize| {
        let n = &nodes[i];
        let (il, ir) = (
            luminance(nodes[i + 1].intensity()),
            luminance(nodes[n.right as usize].intensity()),
        );
        // as [`choose_rep`]: all to the first child when both are dark
        if il + ir <= 0.0 {
            1.0
        } else {
            il / (il + ir)
        }
    };
    // t₀ of every node, children before parents (nodes are stored depth first)
    let mut t0 = vec![0f32; nodes.len()];
    for i in (0..nodes.len()).rev() {
        let n = &nodes[i];
        t0[i] = if n.is_leaf() {
            (hash3(seed, n.rep as u64, 0x7a11) >> 40) as f32 / (1u64 << 24) as f32
        } else {
            let (a, b, p) = (i + 1, n.right as usize, share(i));
            if n.rep == nodes[a].rep {
                p * t0[a]
            } else {
                p + (1.0 - p) * t0[b]
            }
        };
    }
    let find = |mut i: usize, mut t: f32| {
        while !nodes[i].is_leaf() {
            let p = share(i);
            if t < p {
                t /= p;
                i += 1;
            } else {
                t = (t - p) / (1.0 - p);
                i = nodes[i].right as usize;
            }
            t = t.clamp(0.0, 1.0 - f32::EPSILON / 2.0);
        }
        nodes[i].rep
    };
    (0..nodes.len())
        .map(|i| {
            std::array::from_fn(|k| {
                // offsets in bit-reversed order (1/2, 1/4, 3/4, …): the first few are
                // stratified too, for pairs that take fewer samples
                let t = t0[i] + ((k as u32 + 1).reverse_bits() as f32 / 2f32.powi(32));
                find(i, t - t.floor())
            })
        })
        .collect()
}

/// The trees over one set of virtual lights, and each light's intensity.
#[derive(Clone, Debug, Default)]
pub struct LightTrees {
    pub trees: Vec<LightTree>,
    /// Per light: its intensity (the scale of its emission profile, per channel).
    pub intensity: Vec<Rgb>,
    /// Per light: its position and the emission normal the oriented tree bounds, together
    /// in 16 bytes (what a diffuse point VPL's response reads: one cache line, not three).
    pub point: Vec<LightPoint>,
    /// Per light: what turns its element into a response per unit intensity — 1 / its
    /// intensity for surface lights (whose colour is in their flux and lobe), 1 for the
    /// rest (see [`crate::vpl::element_response`]).
    pub response_scale: Vec<Rgb>,
    /// Per light, one bit: a diffuse point VPL (Φ·ρ/π·cos θ towards its `normal`), whose
    /// response [`crate::vpl::diffuse_point_response`] computes without its BSDF (see
    /// [`LightTrees::is_diffuse_point`]; bits, so that a million lights' flags stay in cache).
    pub diffuse_point: Vec<u64>,
    pub build_seconds: f64,
}

/// A light's position and octahedral normal.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
pub struct LightPoint {
    pub p: [f32; 3],
    pub normal: u32,
}

impl LightTrees {
    /// Whether light `j` is a diffuse point VPL (see [`LightTrees::diffuse_point`]).
    #[inline]
    pub fn is_diffuse_point(&self, j: usize) -> bool {
        (self.diffuse_point[j / 64] >> (j % 64)) & 1 != 0
    }

    pub fn node_count(&self) -> usize {
        self.trees.iter().map(|t| t.nodes.len()).sum()
    }
    pub fn bytes(&self) -> usize {
        self.node_count() * (std::mem::size_of::<LtNode>() + std::mem::size_of::<[u32; ALT_REPS]>())
            + self
                .trees
                .iter()
                .map(|t| t.bins.len() * std::mem::size_of::<BinSet>())
                .sum::<usize>()
    }
}

/// One light as the tree sees it.
#[derive(Clone, Copy, Debug)]
struct Item {
    light: u32,
    p: Vec3,
    n: Vec3,
    intensity: Rgb,
    radius: f32,
}

/// A light's intensity and tree: cosine emitters (oriented), or bounded by the peak of
/// their emission profile in every direction (omni).
fn classify(vls: &VirtualLights, cache: &LightCache, j: usize) -> (TreeKind, Rgb, Vec3) {
    let l = &vls.lights[j];
    match l.kind {
        VlKind::Emitter => {
            if l.two_sided() {
                (TreeKind::Omni, l.power(), l.normal())
            } else {
                (TreeKind::Oriented, l.power(), l.normal())
            }
        }
        VlKind::Omni | VlKind::Spot | VlKind::Profiled => (TreeKind::Omni, l.power(), Vec3::Z),
        VlKind::Directional => (TreeKind::Directional, l.power(), l.position()),
        VlKind::Surface => {
            let sb = cache.bsdfs[j].as_ref().expect("surface light has a BSDF");
            let wi = l.incident();
            match sb.bsdf {
                crate::material::Bsdf::Diffuse { reflectance } if l.vsl_radius() == 0.0 => {
                    // emission Φ·ρ/π·cos towards the side the light came from — two-sided
                    // too: a two-sided BSDF mirrors both directions together, so it never
                    // sends light through to the other side
                    let n = l.normal();
                    let n = if n.dot(wi) < 0.0 { -n } else { n };
                    let i = l.power() * reflectance * crate::math::FRAC_1_PI;
                    (TreeKind::Oriented, i, n)
                }
                _ => {
                    let lo = sb.frame.to_local(wi);
                    let lo = if sb.two_sided && lo.z < 0.0 { -lo } else { lo };
                    let peak = sb.bsdf.peak(lo);
                    (TreeKind::Omni, l.power() * peak, Vec3::Z)
                }
            }
        }
    }
}

/// Intensity of light `j` (as the trees use it).
pub fn light_intensity(vls: &VirtualLights, cache: &LightCache, j: usize) -> Rgb {
    classify(vls, cache, j).1
}

#[derive(Clone, Copy)]
struct Summary {
    b: Bounds3,
    axis: Vec3,
    half: f32,
    intensity: Rgb,
    rmin: f32,
    rmax: f32,
}

/// One pass's sums over some lights: what a [`Summary`] needs but the cone, whose axis is
/// the normals' mean direction.
#[derive(Clone, Copy)]
struct Acc {
    b: Bounds3,
    nsum: Vec3,
    intensity: Rgb,
    rmin: f32,
    rmax: f32,
    first_n: Vec3,
}

impl Acc {
    const EMPTY: Acc = Acc {
        b: Bounds3::EMPTY,
        nsum: Vec3::ZERO,
        intensity: Rgb::ZERO,
        rmin: f32::INFINITY,
        rmax: 0.0,
        first_n: Vec3::ZERO,
    };

    #[inline]
    fn add(&mut self, it: &Item) {
        if self.first_n == Vec3::ZERO {
            self.first_n = it.n;
        }
        self.b.extend(it.p);
        self.nsum += it.n;
        self.intensity += it.intensity;
        self.rmin = self.rmin.min(it.radius);
        self.rmax = self.rmax.max(it.radius);
    }

    /// The cone's axis: the normals' mean direction (the first normal where they cancel).
    fn axis(&self) -> Vec3 {
        self.nsum.try_normalize().unwrap_or(self.first_n)
    }

    /// The summary, given the smallest cosine between the axis and any normal.
    fn summary(&self, kind: TreeKind, min_cos: f32) -> Summary {
        let half = if kind == TreeKind::Oriented {
            // a hair wider than the widest normal, against rounding
            (min_cos.clamp(-1.0, 1.0).acos() * (1.0 + 1e-5) + 1e-5).min(std::f32::consts::PI)
        } else {
            std::f32::consts::PI
        };
        Summary {
            b: self.b,
            axis: self.axis(),
            half,
            intensity: self.intensity,
            rmin: self.rmin,
            rmax: self.rmax,
        }
    }
}

/// Bounds, total intensity and cone of normals of `items`: the cone around the normals'
/// mean direction, as wide as the farthest normal. Two passes, one `acos`: an incremental
/// union of cones costs three per light, and took most of a million-light build.
fn summarise(items: &[Item], kind: TreeKind) -> Summary {
    let mut acc = Acc::EMPTY;
    for it in items {
        acc.add(it);
    }
    let axis = acc.axis();
    let min_cos = if kind == TreeKind::Oriented {
        items.iter().map(|it| it.n.dot(axis)).fold(1.0f32, f32::min)
    } else {
        -1.0
    };
    acc.summary(kind, min_cos)
}

/// The smallest summary covering two (the cones by [`crate::math::cone::union`]).
fn merge(kind: TreeKind, a: &Summary, b: &Summary) -> Summary {
    let (axis, half) = if kind == TreeKind::Oriented {
        crate::math::cone::union(a.axis, a.half, b.axis, b.half)
    } else {
        (a.axis, std::f32::consts::PI)
    };
    Summary {
        b: a.b.union(&b.b),
        axis,
        half,
        intensity: a.intensity + b.intensity,
        rmin: a.rmin.min(b.rmin),
        rmax: a.rmax.max(b.rmax),
    }
}

/// Walter's cluster metric: intensity × (diagonal² + c²(1 − cos θ)²).
fn metric(s: &Summary, c2: f32) -> f32 {
    let d = s.b.diagonal().length_squared();
    let one_minus = 1.0 - s.half.cos();
    luminance(s.intensity).max(1e-30) * (d + c2 * one_minus * one_minus)
}

fn make_node(s: &Summary, rep: u32, right: u32) -> LtNode {
    let h = |v: f32| half::f16::from_f32(v).to_bits() as u32;
    LtNode {
        bmin: s.b.min.to_array(),
        bmax: s.b.max.to_array(),
        axis: s.axis.normalize_or_zero().to_array(),
        cos_half: if s.half >= std::f32::consts::PI {
            -1.0
        } else {
            s.half.cos()
        },
        intensity: s.intensity.to_array(),
        rep,
        right,
        radii: h(if s.rmin.is_finite() { s.rmin } else { 0.0 }) | (h(s.rmax) << 16),
    }
}

/// Builds the subtree over `items` into `out` (its 2·len − 1 nodes, depth first: the left
/// subtree follows its parent, the right one after it), whose first node has index `base`
/// in the tree.
fn build(
    items: &mut [Item],
    out: &mut [LtNode],
    base: u32,
    kind: TreeKind,
    c2: f32,
    seed: u64,
    depth: u32,
) {
    debug_assert_eq!(out.len(), 2 * items.len() - 1);
    let s = summarise(items, kind);
    if items.len() == 1 {
        out[0] = make_node(&s, items[0].light, u32::MAX);
        return;
    }
    let split = best_split(items, kind, c2, depth);
    let (l, r) = items.split_at_mut(split);
    let (node, rest) = out.split_at_mut(1);
    let (lo, ro) = rest.split_at_mut(2 * split - 1);
    let right = base + 2 * split as u32;
    if l.len() + r.len() > 4096 {
        rayon::join(
            || build(l, lo, base + 1, kind, c2, seed, depth + 1),
            || build(r, ro, right, kind, c2, seed, depth + 1),
        );
    } else {
        build(l, lo, base + 1, kind, c2, seed, depth + 1);
        build(r, ro, right, kind, c2, seed, depth + 1);
    }
    let (ln, rn) = (&lo[0], &ro[0]);
    let rep = choose_rep(seed, ln, rn, ln.rep, rn.rep);
    node[0] = make_node(&s, rep, right);
}

/// A parent's representative from its children's (`a` of node `l`, `b` of node `r`): `a`
/// with probability I_l / (I_l + I_r), by a hash of `seed` and both.
fn choose_rep(seed: u64, l: &LtNode, r: &LtNode, a: u32, b: u32) -> u32 {
    let (il, ir) = (luminance(l.intensity()), luminance(r.intensity()));
    let u = (hash3(seed, a as u64, b as u64) >> 40) as f32 / (1u64 << 24) as f32;
    if il + ir <= 0.0 || u * (il + ir) < il {
        a
    } else {
        b
    }
}

/// Where to split `items`: the cheapest split by Walter's metric among binned positions
/// along the widest axis of their box and — for oriented lights, Walter's 6D box of position
/// and direction — along the widest axis of their normals' box (lights on both faces of a
/// wall share positions; only their normals tell them apart). Reorders `items` so the left
/// child is `items[..split]`.
fn best_split(items: &mut [Item], kind: TreeKind, c2: f32, depth: u32) -> usize {
    const BINS: usize = 16;
    let (mut pb, mut nb) = (Bounds3::EMPTY, Bounds3::EMPTY);
    for it in items.iter() {
        pb.extend(it.p);
        nb.extend(it.n);
    }
    let widest = |e: Vec3| {
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    };
    // candidate keys: 0–2 a position coordinate, 3–5 a normal's
    let key = |it: &Item, k: usize| if k < 3 { it.p[k] } else { it.n[k - 3] };
    let mut cands: Vec<(usize, f32, f32)> = Vec::with_capacity(2);
    let pa = widest(pb.diagonal());
    if pb.diagonal()[pa] > 0.0 {
        cands.push((pa, pb.min[pa], pb.diagonal()[pa]));
    }
    if kind == TreeKind::Oriented {
        let na = widest(nb.diagonal());
        if nb.diagonal()[na] > 1e-4 {
            cands.push((3 + na, nb.min[na], nb.diagonal()[na]));
        }
    }
    if cands.is_empty() || depth > 48 {
        // coincident lights (or a pathologically deep tree): split the list in half
        return items.len() / 2;
    }
    let single = |it: &Item| {
        let mut a = Acc::EMPTY;
        a.add(it);
        a.summary(kind, 1.0)
    };
    if items.len() <= 64 {
        // small: evaluate every split position along each candidate exactly, the two
        // sides' summaries grown one light at a time from either end
        let n = items.len();
        let mut best = (f32::INFINITY, cands[0].0, n / 2);
        let mut right_cost = [0.0f32; 64];
        for &(k, _, _) in &cands {
            items.sort_by(|a, b| key(a, k).total_cmp(&key(b, k)));
            let mut acc = single(&items[n - 1]);
            for i in (1..n).rev() {
                if i < n - 1 {
                    acc = merge(kind, &single(&items[i]), &acc);
                }
                right_cost[i] = metric(&acc, c2);
            }
            let mut acc = single(&items[0]);
            for i in 1..n {
                if i > 1 {
                    acc = merge(kind, &acc, &single(&items[i - 1]));
                }
                let c = metric(&acc, c2) + right_cost[i];
                if c < best.0 {
                    best = (c, k, i);
                }
            }
        }
        items.sort_by(|a, b| key(a, best.1).total_cmp(&key(b, best.1)));
        return best.2;
    }
    let bin_of = |it: &Item, (k, lo, ext): (usize, f32, f32)| {
        (((key(it, k) - lo) / ext * BINS as f32) as usize).min(BINS - 1)
    };
    let mut best = (f32::INFINITY, cands[0], 0usize);
    for &cand in &cands {
        let mut acc = [Acc::EMPTY; BINS];
        for it in items.iter() {
            acc[bin_of(it, cand)].add(it);
        }
        let axes = acc.map(|a| a.axis());
        let mut min_cos = [1.0f32; BINS];
        if kind == TreeKind::Oriented {
            for it in items.iter() {
                let b = bin_of(it, cand);
                min_cos[b] = min_cos[b].min(it.n.dot(axes[b]));
            }
        }
        let sums: Vec<Option<Summary>> = (0..BINS)
            .map(|k| (acc[k].b.min.x <= acc[k].b.max.x).then(|| acc[k].summary(kind, min_cos[k])))
            .collect();
        let grow = |acc: Option<Summary>, s: &Option<Summary>| match (acc, s) {
            (Some(a), Some(s)) => Some(merge(kind, &a, s)),
            (a, s) => a.or(*s),
        };
        let mut left: Vec<Option<Summary>> = Vec::with_capacity(BINS);
        let mut a: Option<Summary> = None;
        for sm in &sums {
            a = grow(a, sm);
            left.push(a);
        }
        let mut right: Vec<Option<Summary>> = vec![None; BINS];
        let mut a: Option<Summary> = None;
        for k in (0..BINS).rev() {
            a = grow(a, &sums[k]);
            right[k] = a;
        }
        for k in 1..BINS {
            if let (Some(l), Some(r)) = (&left[k - 1], &right[k]) {
                let c = metric(l, c2) + metric(r, c2);
                if c < best.0 {
                    best = (c, cand, k);
                }
            }
        }
    }
    if best.2 == 0 {
        return items.len() / 2;
    }
    // partition in place: bins below the split first
    let mut split = 0;
    for i in 0..items.len() {
        if bin_of(&items[i], best.1) < best.2 {
            items.swap(i, split);
            split += 1;
        }
    }
    split
}

/// Per-channel 1 / `i`, with a luminance fallback for channels without energy.
fn per_unit(i: Rgb) -> Rgb {
    let l = luminance(i);
    let s = if l > 0.0 { 1.0 / l } else { 0.0 };
    Rgb::new(
        if i.x > 1e-30 { 1.0 / i.x } else { s },
        if i.y > 1e-30 { 1.0 / i.y } else { s },
        if i.z > 1e-30 { 1.0 / i.z } else { s },
    )
}

const PLACEHOLDER: LtNode = LtNode {
    bmin: [0.0; 3],
    bmax: [0.0; 3],
    axis: [0.0; 3],
    cos_half: -1.0,
    intensity: [0.0; 3],
    rep: u32::MAX,
    right: u32::MAX,
    radii: 0,
};

/// Per node of a directional tree, the bins (of the sky guide's grid) of the directions
/// towards its lights: a leaf's own, a parent's its children's (which follow it in the
/// depth-first order).
fn direction_bins(nodes: &[LtNode], vls: &VirtualLights) -> Vec<BinSet> {
    let mut bins: Vec<BinSet> = vec![[0; BINS / 64]; nodes.len()];
    for i in (0..nodes.len()).rev() {
        let n = &nodes[i];
        if n.is_leaf() {
            let b = bin_index(-vls.lights[n.rep as usize].position().normalize_or_zero());
            bins[i][b / 64] |= 1 << (b % 64);
        } else {
            let (a, c) = (bins[i + 1], bins[n.right as usize]);
            for (w, (x, y)) in bins[i].iter_mut().zip(a.iter().zip(&c)) {
                *w = x | y;
            }
        }
    }
    bins
}

/// Builds the trees over a set of virtual lights. `scene_diag` sets Walter's c.
pub fn build_trees(
    vls: &VirtualLights,
    cache: &LightCache,
    scene_diag: f32,
    seed: u64,
) -> LightTrees {
    let t0 = std::time::Instant::now();
    let mut by_kind: [Vec<Item>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut intensity = Vec::with_capacity(vls.len());
    let mut point = Vec::with_capacity(vls.len());
    for j in 0..vls.len() {
        let (kind, i, n) = classify(vls, cache, j);
        intensity.push(i);
        point.push(LightPoint {
            p: vls.lights[j].position().to_array(),
            normal: encode_octahedral(n),
        });
        if !(luminance(i) > 0.0) || !i.is_finite() {
            continue;
        }
        let l = &vls.lights[j];
        let k = match kind {
            TreeKind::Oriented => 0,
            TreeKind::Omni => 1,
            TreeKind::Directional => 2,
        };
        by_kind[k].push(Item {
            light: j as u32,
            p: l.position(),
            n,
            intensity: i,
            radius: l.vsl_radius(),
        });
    }
    let c2 = scene_diag * scene_diag;
    let mut trees = Vec::new();
    for (k, kind) in [TreeKind::Oriented, TreeKind::Omni, TreeKind::Directional]
        .into_iter()
        .enumerate()
    {
        let items = &mut by_kind[k];
        if items.is_empty() {
            continue;
        }
        // directional lights: the metric's distance term is meaningless; c² weighs angles
        let c = if kind == TreeKind::Directional {
            1.0
        } else {
            c2
        };
        let mut nodes = vec![PLACEHOLDER; 2 * items.len() - 1];
        build(items, &mut nodes, 0, kind, c, seed ^ k as u64, 0);
        let alt = alt_reps(&nodes, seed ^ k as u64);
        let bins = if kind == TreeKind::Directional {
            direction_bins(&nodes, vls)
        } else {
            Vec::new()
        };
        trees.push(LightTree {
            kind,
            nodes,
            alt,
            bins,
        });
    }
    let response_scale = (0..vls.len())
        .map(|j| {
            if vls.lights[j].kind == VlKind::Surface {
                per_unit(intensity[j])
            } else {
                Rgb::ONE
            }
        })
        .collect();
    let mut diffuse_point = vec![0u64; vls.len().div_ceil(64)];
    for j in 0..vls.len() {
        if crate::vpl::diffuse_point(vls, cache, j).is_some() {
            diffuse_point[j / 64] |= 1 << (j % 64);
        }
    }
    LightTrees {
        trees,
        intensity,
        point,
        response_scale,
        diffuse_point,
        build_seconds: t0.elapsed().as_secs_f64(),
    }
}

impl LightTrees {
    /// Checks the invariants: children partition their parent's lights, intensities add up,
    /// bounds contain children, representatives lie in their subtree, each light appears
    /// once. Returns a description of the first violation.
    pub fn validate(&self, vls: &VirtualLights) -> Result<(), String> {
        let mut seen = vec![false; vls.len()];
        for t in &self.trees {
            fn walk(
                t: &LightTree,
                i: usize,
                seen: &mut [bool],
                vls: &VirtualLights,
                lt: &LightTrees,
            ) -> Result<Vec<u32>, String> {
                let n = &t.nodes[i];
                if n.is_leaf() {
                    let j = n.rep as usize;
                    if j >= seen.len() {
                        return Err(format!("leaf {i} names light {j} of {}", seen.len()));
                    }
                    if seen[j] {
                        return Err(format!("light {j} appears twice"));
                    }
                    seen[j] = true;
                    if !n.bounds().contains(vls.lights[j].position()) {
                        return Err(format!("leaf {i} bounds miss its light"));
                    }
                    let d = (n.intensity() - lt.intensity[j]).abs().max_element();
                    if d > 1e-5 * lt.intensity[j].max_element().max(1e-12) {
                        return Err(format!("leaf {i} intensity differs from its light's"));
                    }
                    if t.alt[i] != [n.rep; ALT_REPS] {
                        return Err(format!("leaf {i}: a representative is not its light"));
                    }
                    return Ok(vec![n.rep]);
                }
                let (a, b) = (i + 1, n.right as usize);
                if b <= a || b >= t.nodes.len() {
                    return Err(format!("node {i}: bad child index {b}"));
                }
                let mut la = walk(t, a, seen, vls, lt)?;
                let lb = walk(t, b, seen, vls, lt)?;
                let sum = t.nodes[a].intensity() + t.nodes[b].intensity();
                if (sum - n.intensity()).abs().max_element()
                    > 1e-3 * n.intensity().max_element().max(1e-12)
                {
                    return Err(format!(
                        "node {i}: intensity is not the sum of its children"
                    ));
                }
                for c in [a, b] {
                    let cb = t.nodes[c].bounds();
                    let pb = n.bounds();
                    if !(pb.contains(cb.min) && pb.contains(cb.max)) {
                        return Err(format!("node {i}: bounds do not contain child {c}"));
                    }
                }
                la.extend(lb);
                if t.kind == TreeKind::Oriented {
                    // the cone must hold every normal below it (octahedral error ≈ 1e-4 rad)
                    let ax = n.axis();
                    let half = n.cos_half.clamp(-1.0, 1.0).acos();
                    for &j in &la {
                        let d = ax
                            .dot(decode_octahedral(lt.point[j as usize].normal))
                            .clamp(-1.0, 1.0)
                            .acos();
                        if d > half + 1e-3 {
                            return Err(format!("node {i}: cone misses the normal of light {j}"));
                        }
                    }
                }
                for k in 0..=ALT_REPS {
                    let r = t.rep(i, k);
                    if !la.contains(&r) {
                        return Err(format!(
                            "node {i}: representative {k} ({r}) is not below it"
                        ));
                    }
                }
                Ok(la)
            }
            walk(t, 0, &mut seen, vls, self)?;
        }
        for (j, s) in seen.iter().enumerate() {
            if !s && luminance(self.intensity[j]) > 0.0 && self.intensity[j].is_finite() {
                return Err(format!("light {j} is in no tree"));
            }
        }
        Ok(())
    }
}
