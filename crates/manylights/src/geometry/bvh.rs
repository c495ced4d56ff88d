//! Ray queries over triangles: an obvhs compressed wide BVH (CWBVH) per object, and a
//! top-level CWBVH over instances when the scene has any.
//!
//! Triangles are stored in BVH leaf order as `(v0, e1, e2)` so that the leaf test touches
//! one contiguous 48-byte record (measured ~15% faster than looking through
//! `primitive_indices` on the Cornell box and the bunny).

use super::pages::PagedSlice;
use crate::math::{prefetch, Bounds3, Transform};
use glam::{UVec2, Vec2, Vec3, Vec3A};
use obvhs::{
    aabb::Aabb,
    cwbvh::{node::CwBvhNode, CwBvh},
    ray::Ray as BvhRay,
    triangle::Triangle,
    BvhBuildParams,
};
use std::time::Duration;

/// A ray with origin, unit direction and maximum distance.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub tmax: f32,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3, tmax: f32) -> Ray {
        Ray { o, d, tmax }
    }
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Where a ray hit: which instance, mesh (index into the object's mesh list) and triangle,
/// with the barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub instance: u32,
    /// Global mesh index ([`super::Geometry::meshes`]).
    pub mesh: u32,
    pub tri: u32,
    pub b: Vec2,
    /// The triangle's place in its BLAS ([`Blas::triangle`]): the intersector's own copy of
    /// it, still in cache after the hit. `u32::MAX` where not set (occluder hits).
    pub prim: u32,
}

impl Hit {
    /// No hit yet, searching closer than `tmax` (`instance` is `u32::MAX` until one is found).
    pub fn none(tmax: f32) -> Hit {
        Hit {
            t: tmax,
            instance: u32::MAX,
            mesh: 0,
            tri: 0,
            b: Vec2::ZERO,
            prim: u32::MAX,
        }
    }
}

/// Precomputed triangle for intersection, in BVH order (64 bytes: the unnormalised normal is
/// kept, which saves a cross product per test — measured 8% more closest-hit rays/s).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct TriRecord {
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
    ng: Vec3A,
}
const _: () = assert!(std::mem::size_of::<TriRecord>() == 64);

/// Möller–Trumbore in the form Embree uses. Returns (t, b1, b2) when `0 < t < tmax`.
#[inline(always)]
fn intersect_tri(tri: &TriRecord, o: Vec3A, d: Vec3A, tmax: f32) -> Option<(f32, f32, f32)> {
    let ng = tri.ng;
    let c = tri.v0 - o;
    let r = c.cross(d);
    let det = -ng.dot(d);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let u = -r.dot(tri.e2) * inv;
    let v = r.dot(tri.e1) * inv;
    if u < 0.0 || v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = -ng.dot(c) * inv;
    if t > 0.0 && t < tmax {
        Some((t, u, v))
    } else {
        None
    }
}

/// Entries of the traversal stack. Each keeps its node's entry distance in the high half
/// (distances are ≥ 0, so their bits order as integers) above the node's index, so that
/// entries sort by distance and a popped node the ray can no longer reach closer than its
/// best hit is skipped without testing it.
const STACK_ENTRIES: usize = 128;

/// Walks a CWBVH front to back and calls `leaf(first, count, tmax)` for each leaf the ray
/// meets within `[0, tmax]`: `count` primitives from `first` in the BVH's primitive order.
/// `leaf` may shorten `tmax` (a closest hit) and returns `true` to end the walk (an any-hit
/// query), which `walk` then returns.
///
/// obvhs' own walk (`traverse!`) keeps groups of children on its stack, in the GPU form of
/// Ylitie et al.; this one, in the CPU form of Embree, pushes each inner child hit with its
/// distance, nearest on top, for closest-hit and any-hit queries alike (nearer boxes are
/// likelier to hold an occluder). It made closest-hit rays 1.4× as fast on `bench bvh`'s
/// 1M-triangle mesh and the Cornell box's render 6.4% fewer instructions.
///
/// obvhs' node test clamps the entry distance to 1e-4 world units, which drops boxes a ray
/// leaves within 0.1 mm of its origin — light leaks at the corners where walls meet. This
/// walk starts at t = 0 (ray origins are already pushed off their surfaces).
///
/// With `prefetch`, each node test also starts loading the children hit (inner nodes and
/// leaf triangles), whose cache misses otherwise stall traversal one after another (see
/// [`prefetch_bytes`]).
#[inline(always)]
fn walk(
    nodes: &[CwBvhNode],
    o: Vec3A,
    inv_d: Vec3A,
    tmax: &mut f32,
    prefetch: Option<&[TriRecord]>,
    mut leaf: impl FnMut(u32, u32, &mut f32) -> bool,
) -> bool {
    if nodes.is_empty() {
        return false;
    }
    let mut stack = [std::mem::MaybeUninit::<u64>::uninit(); STACK_ENTRIES];
    let mut sp = 0usize;
    let mut idx = 0u32;
    loop {
        let node = &nodes[idx as usize];
        let (hits, tn) = node_hits(node, o, inv_d, *tmax);
        if let Some(tris) = prefetch {
            prefetch_children(node, hits, nodes, tris);
        }
        let imask = node.imask as u32;
        let mut leaves = hits & !imask;
        while leaves != 0 {
            let c = leaves.trailing_zeros();
            leaves &= leaves - 1;
            // a leaf's metadata: its first primitive's offset, and its count in unary
            let meta = node.child_meta[c as usize] as u32;
            let first = node.primitive_base_idx + (meta & 0x1f);
            if leaf(first, (meta >> 5).count_ones(), tmax) {
                return true;
            }
        }
        let inner = hits & imask;
        // an inner child's node follows those of the inner children before it
        let child = |c: u32| node.child_base_idx + (imask & ((1 << c) - 1)).count_ones();
        if inner.is_power_of_two() {
            // one child hit: straight down, past the stack
            let c = inner.trailing_zeros();
            if tn[c as usize] <= *tmax {
                idx = child(c);
                continue;
            }
        } else if inner != 0 {
            let base = sp;
            let mut m = inner;
            while m != 0 {
                let c = m.trailing_zeros();
                m &= m - 1;
                let key = (u64::from(tn[c as usize].to_bits()) << 32) | u64::from(child(c));
                stack[sp].write(key);
                // a BVH too deep for the stack (a pathological one: more than 18 levels
                // of eight-way nodes) loses nodes rather than memory safety
                sp = (sp + 1).min(STACK_ENTRIES - 1);
            }
            // nearest last (on top): an insertion sort of the two to eight pushed
            for i in base + 1..sp {
                // SAFETY: entries below `sp` are written
                let key = unsafe { stack[i].assume_init() };
                let mut j = i;
                while j > base && unsafe { stack[j - 1].assume_init() } < key {
                    stack[j] = stack[j - 1];
                    j -= 1;
                }
                stack[j].write(key);
            }
        }
        loop {
            if sp == 0 {
                return false;
            }
            sp -= 1;
            // SAFETY: entries below the pushed count are written
            let e = unsafe { stack[sp].assume_init() };
            if f32::from_bits((e >> 32) as u32) <= *tmax {
                idx = e as u32;
                break;
            }
        }
    }
}

/// A BLAS larger than the last-level cache (nodes and triangles) prefetches the children
/// its node tests hit. On a 1M-triangle mesh (84 MB) that is 1.4–1.5× the rays/s, closest
/// and any-hit. A BLAS the cache holds gains nothing: prefetching cost 2–3% of the
/// Cornell box's render, and on the 261k-triangle box (22 MB, on a 32 MB cache; the
/// threshold was a fixed 2 MB before) ten alternated renders each way took 1.66 s with
/// it and 1.65 s without.
fn prefetch_bytes() -> usize {
    static BYTES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *BYTES.get_or_init(|| last_level_cache_bytes().unwrap_or(16 << 20))
}

/// The largest CPU cache the OS reports (Linux sysfs), in bytes.
fn last_level_cache_bytes() -> Option<usize> {
    std::fs::read_dir("/sys/devices/system/cpu/cpu0/cache")
        .ok()?
        .filter_map(|e| std::fs::read_to_string(e.ok()?.path().join("size")).ok())
        .filter_map(|s| cache_size(&s))
        .max()
}

/// A sysfs cache size ("32768K", "32M", "512").
fn cache_size(s: &str) -> Option<usize> {
    let s = s.trim();
    let (digits, unit) = match s.char_indices().find(|(_, c)| !c.is_ascii_digit()) {
        Some((i, _)) => s.split_at(i),
        None => (s, ""),
    };
    let n: usize = digits.parse().ok()?;
    let scale = match unit {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        _ => return None,
    };
    n.checked_mul(scale)
}

#[inline(always)]
fn prefetch_children(node: &CwBvhNode, hits: u32, nodes: &[CwBvhNode], tris: &[TriRecord]) {
    let imask = node.imask as u32;
    let mut inner = hits & imask;
    while inner != 0 {
        let c = inner.trailing_zeros();
        inner &= inner - 1;
        let i = node.child_base_idx + (imask & ((1u32 << c) - 1)).count_ones();
        // (an 80-byte node spans two cache lines)
        let p = nodes.as_ptr().wrapping_add(i as usize) as *const u8;
        prefetch(p);
        prefetch(p.wrapping_add(64));
    }
    let mut leaves = hits & !imask;
    while leaves != 0 {
        let c = leaves.trailing_zeros();
        leaves &= leaves - 1;
        let meta = node.child_meta[c as usize];
        let i = node.primitive_base_idx + (meta & 0x1f) as u32;
        let p = tris.as_ptr().wrapping_add(i as usize);
        // (the leaf's triangles, one cache line each: `meta`'s top bits count them)
        for k in 0..(meta >> 5).count_ones() as usize {
            prefetch(p.wrapping_add(k));
        }
    }
}

/// Which of a node's eight children the ray meets within `[0, tmax]` (child c at bit c;
/// empty slots never), and the distance at which it enters each (at least 0).
#[inline(always)]
fn node_hits(node: &CwBvhNode, o: Vec3A, inv_d: Vec3A, tmax: f32) -> (u32, [f32; 8]) {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    {
        // SAFETY: the target features this block needs are enabled at compile time.
        unsafe { node_hits_avx2(node, o, inv_d, tmax) }
    }
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )))]
    {
        node_hits_scalar(node, o, inv_d, tmax)
    }
}

/// Plain version of the node test (the reference the SIMD one is tested against).
#[inline(always)]
#[cfg_attr(
    all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ),
    allow(dead_code)
)]
fn node_hits_scalar(node: &CwBvhNode, o: Vec3A, inv_d: Vec3A, tmax: f32) -> (u32, [f32; 8]) {
    let adj_inv = node.compute_extent() * inv_d;
    let adj_o = (Vec3A::from(node.p) - o) * inv_d;
    let pick = |neg: bool, lo: &[u8; 8], hi: &[u8; 8]| if neg { (*hi, *lo) } else { (*lo, *hi) };
    let (x0, x1) = pick(inv_d.x < 0.0, &node.child_min_x, &node.child_max_x);
    let (y0, y1) = pick(inv_d.y < 0.0, &node.child_min_y, &node.child_max_y);
    let (z0, z1) = pick(inv_d.z < 0.0, &node.child_min_z, &node.child_max_z);
    let mut hits = 0u32;
    let mut near = [0.0; 8];
    for c in 0..8 {
        let tn = (x0[c] as f32 * adj_inv.x + adj_o.x)
            .max(y0[c] as f32 * adj_inv.y + adj_o.y)
            .max(z0[c] as f32 * adj_inv.z + adj_o.z)
            .max(0.0);
        let tf = (x1[c] as f32 * adj_inv.x + adj_o.x)
            .min(y1[c] as f32 * adj_inv.y + adj_o.y)
            .min(z1[c] as f32 * adj_inv.z + adj_o.z)
            .min(tmax);
        // (a slot in use has metadata bit 5 set: a leaf's count or an inner child's tag)
        if tn <= tf && node.child_meta[c] & 0x20 != 0 {
            hits |= 1 << c;
        }
        near[c] = tn;
    }
    (hits, near)
}

/// The node test on all eight children at once (AVX2 + FMA).
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
unsafe fn node_hits_avx2(node: &CwBvhNode, o: Vec3A, inv_d: Vec3A, tmax: f32) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    let adj_inv = node.compute_extent() * inv_d;
    let adj_o = (Vec3A::from(node.p) - o) * inv_d;
    #[inline(always)]
    unsafe fn planes(b: &[u8; 8]) -> __m256 {
        _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
            b.as_ptr() as *const __m128i
        )))
    }
    #[inline(always)]
    unsafe fn axis(lo: &[u8; 8], hi: &[u8; 8], neg: bool, inv: f32, org: f32) -> (__m256, __m256) {
        let (a, b) = if neg { (hi, lo) } else { (lo, hi) };
        let (vi, vo) = (_mm256_set1_ps(inv), _mm256_set1_ps(org));
        (
            _mm256_fmadd_ps(planes(a), vi, vo),
            _mm256_fmadd_ps(planes(b), vi, vo),
        )
    }
    let (tx0, tx1) = axis(
        &node.child_min_x,
        &node.child_max_x,
        inv_d.x < 0.0,
        adj_inv.x,
        adj_o.x,
    );
    let (ty0, ty1) = axis(
        &node.child_min_y,
        &node.child_max_y,
        inv_d.y < 0.0,
        adj_inv.y,
        adj_o.y,
    );
    let (tz0, tz1) = axis(
        &node.child_min_z,
        &node.child_max_z,
        inv_d.z < 0.0,
        adj_inv.z,
        adj_o.z,
    );
    let tn = _mm256_max_ps(
        _mm256_max_ps(tx0, ty0),
        _mm256_max_ps(tz0, _mm256_setzero_ps()),
    );
    let tf = _mm256_min_ps(
        _mm256_min_ps(tx1, ty1),
        _mm256_min_ps(tz1, _mm256_set1_ps(tmax)),
    );
    let hit = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf)) as u32;
    // slots in use have metadata bit 5 set; shifted up two, it is each byte's sign bit
    let meta = _mm_loadl_epi64(node.child_meta.as_ptr() as *const __m128i);
    let used = _mm_movemask_epi8(_mm_slli_epi16::<2>(meta)) as u32 & 0xff;
    let mut near = [0.0; 8];
    _mm256_storeu_ps(near.as_mut_ptr(), tn);
    (hit & used, near)
}

/// Bottom-level acceleration structure over the triangles of some meshes.
#[derive(Clone, Debug, Default)]
pub struct Blas {
    /// The CWBVH's nodes (obvhs' build, without its primitive indices, which `tris` and
    /// `prims` have applied), and the triangles in its order: on huge pages when large
    /// (see [`super::pages`]).
    nodes: PagedSlice<CwBvhNode>,
    tris: PagedSlice<TriRecord>,
    /// (global mesh index, triangle index) per BVH-ordered triangle
    prims: Vec<UVec2>,
    pub bounds: Bounds3,
    /// Some of its meshes are cut out (alpha-tested): traversal asks the filter about
    /// each triangle hit. Off for every other BLAS, whose loop stays the plain one.
    pub alpha_tested: bool,
    /// Prefetch in traversal: the BLAS is over [`prefetch_bytes`].
    prefetch: bool,
    /// A BLAS of at most [`SMALL_BLAS`] triangles: all of them (`tris` in order) in blocks
    /// of eight, which queries test whole instead of walking the tree ([`super::tri8`]).
    blocks: Vec<super::tri8::Block>,
}

/// The most triangles a BLAS tests whole rather than walks (see [`super::tri8`]): eight
/// blocks. Renders of the Cornell box (36 triangles) took 0.89× the time with blocks; with
/// a sphere of 24 triangles added (60), 0.95–0.97×; with one of 48 (84), 1.16×; of 80
/// (116), 1.4×: past a few blocks, testing everything costs more than the walk's culling
/// saves.
const SMALL_BLAS: usize = 64;

impl Blas {
    /// Builds over `meshes`, whose global indices are `mesh_ids`.
    pub fn build(meshes: &[(&super::Mesh, u32)]) -> Blas {
        let mut tris = Vec::new();
        let mut prims = Vec::new();
        let mut bounds = Bounds3::EMPTY;
        for (m, id) in meshes {
            for (t, idx) in m.indices.iter().enumerate() {
                let [a, b, c] = idx.map(|i| m.positions[i as usize]);
                bounds.extend(a);
                bounds.extend(b);
                bounds.extend(c);
                tris.push(Triangle {
                    v0: a.into(),
                    v1: b.into(),
                    v2: c.into(),
                });
                prims.push(UVec2::new(*id, t as u32));
            }
        }
        if tris.is_empty() {
            return Blas::default();
        }
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let records = PagedSlice::collect(bvh.primitive_indices.iter().map(|&i| {
            let t = &tris[i as usize];
            let (e1, e2) = (t.v1 - t.v0, t.v2 - t.v0);
            TriRecord {
                v0: t.v0,
                e1,
                e2,
                ng: e1.cross(e2),
            }
        }));
        let prims = bvh
            .primitive_indices
            .iter()
            .map(|&i| prims[i as usize])
            .collect();
        let mut blas = Blas {
            nodes: PagedSlice::collect(bvh.nodes.iter().copied()),
            tris: records,
            prims,
            bounds,
            alpha_tested: false,
            prefetch: false,
            blocks: Vec::new(),
        };
        if super::tri8::AVAILABLE && blas.tris.len() <= SMALL_BLAS {
            blas.blocks = super::tri8::pack(
                blas.tris
                    .iter()
                    .map(|t| [t.v0, t.e1, t.e2, t.ng].map(|v| v.to_array())),
            );
        }
        blas.prefetch = blas.memory_bytes() > prefetch_bytes();
        blas
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<CwBvhNode>()
            + self.tris.len() * std::mem::size_of::<TriRecord>()
            + self.prims.len() * 8
            + self.blocks.len() * std::mem::size_of::<super::tri8::Block>()
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Closest hit along `ray` closer than `hit.t`; updates `hit` and returns whether it did.
    #[inline]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, hit: &mut Hit, instance: u32) -> bool {
        self.intersect_filtered(o, d, hit, instance, &|_, _| true)
    }

    /// [`Blas::intersect`] where, if this BLAS holds alpha-tested meshes, a triangle hit
    /// counts only when `filter((mesh, triangle), barycentrics)` says the surface is there.
    /// A BLAS without them never calls `filter` (its loop is the plain one).
    #[inline]
    pub fn intersect_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        hit: &mut Hit,
        instance: u32,
        filter: &F,
    ) -> bool {
        if self.alpha_tested {
            self.intersect_impl::<true, F>(o, d, hit, instance, filter)
        } else {
            self.intersect_impl::<false, F>(o, d, hit, instance, filter)
        }
    }

    #[inline(always)]
    fn intersect_impl<const ALPHA: bool, F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        hit: &mut Hit,
        instance: u32,
        filter: &F,
    ) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        if !ALPHA && !self.blocks.is_empty() {
            let Some((i, t, u, v)) = super::tri8::closest(&self.blocks, o, d, hit.t) else {
                return false;
            };
            let p = self.prims[i as usize];
            *hit = Hit {
                t,
                instance,
                mesh: p.x,
                tri: p.y,
                b: Vec2::new(u, v),
                prim: i,
            };
            return true;
        }
        let inv_d = BvhRay::new(o, d, 0.0, hit.t).inv_direction;
        let mut tmax = hit.t;
        let mut best = u32::MAX;
        let mut bary = Vec2::ZERO;
        let fetch = self.prefetch.then_some(&self.tris[..]);
        walk(&self.nodes, o, inv_d, &mut tmax, fetch, |first, n, tmax| {
            for i in first as usize..(first + n) as usize {
                if let Some((t, u, v)) = intersect_tri(&self.tris[i], o, d, *tmax) {
                    if !ALPHA || filter(self.prims[i], Vec2::new(u, v)) {
                        *tmax = t;
                        best = i as u32;
                        bary = Vec2::new(u, v);
                    }
                }
            }
            false
        });
        if best == u32::MAX {
            return false;
        }
        let p = self.prims[best as usize];
        *hit = Hit {
            t: tmax,
            instance,
            mesh: p.x,
            tri: p.y,
            b: bary,
            prim: best,
        };
        true
    }

    /// Triangle `prim` (a [`Hit::prim`]) as the intersector holds it, in object space:
    /// vertex 0, the edges to vertices 1 and 2, and their cross product.
    #[inline]
    pub fn triangle(&self, prim: u32) -> [Vec3A; 4] {
        let t = &self.tris[prim as usize];
        [t.v0, t.e1, t.e2, t.ng]
    }

    /// Whether anything lies along `ray` before `tmax`.
    #[inline]
    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmax: f32) -> bool {
        self.occluded_filtered(o, d, tmax, &|_, _| true)
    }

    /// [`Blas::occluded`] with the alpha filter of [`Blas::intersect_filtered`].
    #[inline]
    pub fn occluded_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        filter: &F,
    ) -> bool {
        self.occluder_filtered(o, d, tmax, filter).is_some()
    }

    /// The first triangle traversal finds along the ray before `tmax` (any one, not the
    /// closest): its (mesh, triangle).
    #[inline]
    pub fn occluder_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        filter: &F,
    ) -> Option<UVec2> {
        if self.alpha_tested {
            self.occluded_impl::<true, F>(o, d, tmax, filter)
        } else {
            self.occluded_impl::<false, F>(o, d, tmax, filter)
        }
    }

    #[inline(always)]
    fn occluded_impl<const ALPHA: bool, F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        filter: &F,
    ) -> Option<UVec2> {
        if self.tris.is_empty() {
            return None;
        }
        if !ALPHA && !self.blocks.is_empty() {
            return super::tri8::any(&self.blocks, o, d, tmax).map(|i| self.prims[i as usize]);
        }
        let inv_d = BvhRay::new(o, d, 0.0, tmax).inv_direction;
        let mut hit = None;
        let fetch = self.prefetch.then_some(&self.tris[..]);
        walk(
            &self.nodes,
            o,
            inv_d,
            &mut { tmax },
            fetch,
            |first, n, _| {
                for i in first as usize..(first + n) as usize {
                    if let Some((_, u, v)) = intersect_tri(&self.tris[i], o, d, tmax) {
                        if !ALPHA || filter(self.prims[i], Vec2::new(u, v)) {
                            hit = Some(self.prims[i]);
                            return true;
                        }
                    }
                }
                false
            },
        );
        hit
    }
}

/// One placed copy of an object's BLAS.
#[derive(Clone, Debug)]
pub struct InstanceRecord {
    pub blas: u32,
    pub to_world: Transform,
    pub identity: bool,
}

/// The scene's acceleration structure: objects (BLAS) and their instances.
#[derive(Clone, Debug, Default)]
pub struct Accel {
    pub blas: Vec<Blas>,
    pub instances: Vec<InstanceRecord>,
    tlas: Option<CwBvh>,
    /// Instance index of each TLAS primitive.
    placed: Vec<u32>,
}

struct InstanceBox(Aabb);
impl obvhs::Boundable for InstanceBox {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

impl Accel {
    pub fn new(blas: Vec<Blas>, instances: Vec<InstanceRecord>) -> Accel {
        // the TLAS holds the instances of non-empty objects only, each box padded where it
        // is flat: a TLAS over an empty world object's inverted box and one flat instance's
        // box made obvhs' builder index out of bounds (which of the two did it was not
        // isolated; `normal_map_under_mirroring_transforms` builds that scene)
        let placed: Vec<u32> = (0..instances.len() as u32)
            .filter(|&i| !blas[instances[i as usize].blas as usize].tris.is_empty())
            .collect();
        let tlas = if placed.len() > 1 {
            let boxes: Vec<InstanceBox> = placed
                .iter()
                .map(|&i| {
                    let i = &instances[i as usize];
                    let b = blas[i.blas as usize].bounds.transformed(&i.to_world);
                    let pad = (b.max - b.min).max_element().max(1e-6) * 1e-6;
                    let flat = (b.max - b.min).cmple(Vec3::ZERO);
                    let d = Vec3::select(flat, Vec3::splat(pad), Vec3::ZERO);
                    // an instance placed absurdly far (a transform scaling to 1e19) would
                    // overflow the builder's surface areas as a far vertex does (see
                    // `MAX_COORDINATE`): its box is cut there, and what lies beyond is unseen
                    let m = Vec3::splat(super::mesh::MAX_COORDINATE);
                    InstanceBox(Aabb::new(
                        (b.min - d).clamp(-m, m).into(),
                        (b.max + d).clamp(-m, m).into(),
                    ))
                })
                .collect();
            Some(obvhs::cwbvh::builder::build_cwbvh(
                &boxes,
                BvhBuildParams::medium_build(),
                &mut Duration::default(),
            ))
        } else {
            None
        };
        Accel {
            blas,
            instances,
            tlas,
            placed,
        }
    }

    #[inline]
    fn instance_ray(inst: &InstanceRecord, o: Vec3, d: Vec3) -> (Vec3A, Vec3A) {
        if inst.identity {
            (o.into(), d.into())
        } else {
            // Directions are transformed without normalising so that t stays in world units.
            (
                inst.to_world.inv.transform_point3(o).into(),
                inst.to_world.inv.transform_vector3(d).into(),
            )
        }
    }

    #[inline(always)]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.intersect_filtered(ray, &|_, _| true)
    }

    /// The triangle of a closest hit as its BLAS holds it ([`Blas::triangle`], object space);
    /// `None` for a hit without one ([`Hit::prim`] unset).
    #[inline]
    pub fn triangle(&self, instance: u32, prim: u32) -> Option<[Vec3A; 4]> {
        if prim == u32::MAX {
            return None;
        }
        let inst = self.instances.get(instance as usize)?;
        Some(self.blas[inst.blas as usize].triangle(prim))
    }

    /// Closest hit, skipping triangles of alpha-tested BLASes that `filter` rejects (see
    /// [`Blas::intersect_filtered`]).
    #[inline(always)]
    pub fn intersect_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        ray: &Ray,
        filter: &F,
    ) -> Option<Hit> {
        let mut hit = Hit::none(ray.tmax);
        match &self.tlas {
            None => {
                // one placed instance (or none)
                let idx = *self.placed.first()?;
                let (blas, o, d) = self.placed_ray(idx, ray);
                blas.intersect_filtered(o, d, &mut hit, idx, filter);
            }
            Some(tlas) => {
                self.walk_tlas(tlas, ray, |idx, blas, o, d, tmax| {
                    blas.intersect_filtered(o, d, &mut hit, idx, filter);
                    *tmax = hit.t;
                    false
                });
            }
        }
        (hit.instance != u32::MAX).then_some(hit)
    }

    pub fn occluded(&self, ray: &Ray) -> bool {
        self.occluded_filtered(ray, &|_, _| true)
    }

    /// Occlusion with the alpha filter of [`Accel::intersect_filtered`].
    pub fn occluded_filtered<F: Fn(UVec2, Vec2) -> bool>(&self, ray: &Ray, filter: &F) -> bool {
        self.occluder_filtered(ray, filter).is_some()
    }

    /// A triangle that blocks `ray` (the first traversal finds, not the closest), as a
    /// [`Hit`] whose `t` and barycentrics are not set.
    pub fn occluder_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        ray: &Ray,
        filter: &F,
    ) -> Option<Hit> {
        let found = |idx: u32, p: UVec2| Hit {
            t: 0.0,
            instance: idx,
            mesh: p.x,
            tri: p.y,
            b: Vec2::ZERO,
            prim: u32::MAX,
        };
        match &self.tlas {
            None => {
                let &idx = self.placed.first()?;
                let (blas, o, d) = self.placed_ray(idx, ray);
                blas.occluder_filtered(o, d, ray.tmax, filter)
                    .map(|p| found(idx, p))
            }
            Some(tlas) => {
                let mut blocked = None;
                self.walk_tlas(tlas, ray, |idx, blas, o, d, _| {
                    blocked = blas
                        .occluder_filtered(o, d, ray.tmax, filter)
                        .map(|p| found(idx, p));
                    blocked.is_some()
                });
                blocked
            }
        }
    }

    /// Instance `idx`'s BLAS and `ray` in its object space.
    #[inline(always)]
    fn placed_ray(&self, idx: u32, ray: &Ray) -> (&Blas, Vec3A, Vec3A) {
        let inst = &self.instances[idx as usize];
        let (o, d) = Self::instance_ray(inst, ray.o, ray.d);
        (&self.blas[inst.blas as usize], o, d)
    }

    /// Walks the TLAS and calls `visit(instance, its BLAS, the ray in its object space,
    /// tmax)` for each instance whose box the ray meets within `tmax`, until `visit`
    /// returns `true`, which this then returns. `visit` may shorten `tmax`, as a closest
    /// hit does. (The scene without a TLAS, one placed instance, stays with each caller:
    /// a `visit` called from two places was no longer inlined, which cost the Cornell box
    /// 3.4% more instructions.)
    #[inline(always)]
    fn walk_tlas(
        &self,
        tlas: &CwBvh,
        ray: &Ray,
        mut visit: impl FnMut(u32, &Blas, Vec3A, Vec3A, &mut f32) -> bool,
    ) -> bool {
        let r = BvhRay::new(ray.o.into(), ray.d.into(), 0.0, ray.tmax);
        walk(
            &tlas.nodes,
            r.origin,
            r.inv_direction,
            &mut { ray.tmax },
            None,
            |first, n, tmax| {
                (first..first + n).any(|p| {
                    let idx = self.placed[tlas.primitive_indices[p as usize] as usize];
                    let (blas, o, d) = self.placed_ray(idx, ray);
                    visit(idx, blas, o, d, tmax)
                })
            },
        )
    }

    pub fn memory_bytes(&self) -> usize {
        self.blas.iter().map(|b| b.memory_bytes()).sum::<usize>()
            + self
                .tlas
                .as_ref()
                .map_or(0, |t| t.nodes.len() * 80 + t.primitive_indices.len() * 4)
    }
}

// UVec2 is used only as a compact pair here.
const _: () = assert!(std::mem::size_of::<UVec2>() == 8);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    /// A ray from the cube [-2, 2]³ in a random direction.
    fn random_ray(rng: &mut Pcg32) -> (Vec3A, Vec3A) {
        let mut v = || rng.next_f32();
        let o = Vec3A::new(v() * 4.0 - 2.0, v() * 4.0 - 2.0, v() * 4.0 - 2.0);
        let d = Vec3A::new(v() - 0.5, v() - 0.5, v() - 0.5).normalize();
        (o, d)
    }

    /// Prefetching (on for large BLASes only) changes no query's answer.
    #[test]
    fn prefetching_traversal_finds_the_same_hits() {
        let m = crate::geometry::shapes::sphere(Vec3::ZERO, 1.0, 64);
        let plain = Blas::build(&[(&m, 0)]);
        assert!(
            !plain.prefetch,
            "a small BLAS traverses without prefetching"
        );
        let fetching = Blas {
            prefetch: true,
            ..plain.clone()
        };
        let mut rng = Pcg32::new(3, 9);
        let (mut hits, mut blocked) = (0, 0);
        for _ in 0..20_000 {
            let (o, d) = random_ray(&mut rng);
            let tmax = rng.next_f32() * 3.0;
            let miss = Hit::none(f32::INFINITY);
            let (mut a, mut b) = (miss, miss);
            let found = plain.intersect(o, d, &mut a, 0);
            assert_eq!(found, fetching.intersect(o, d, &mut b, 0));
            assert_eq!(a, b);
            let occluded = plain.occluded(o, d, tmax);
            assert_eq!(occluded, fetching.occluded(o, d, tmax));
            hits += found as u32;
            blocked += occluded as u32;
        }
        assert!(
            hits > 2000 && blocked > 1000,
            "{hits} hits, {blocked} blocked"
        );
    }

    #[test]
    fn cache_sizes_parse() {
        assert_eq!(cache_size("32768K\n"), Some(32 << 20));
        assert_eq!(cache_size("32M"), Some(32 << 20));
        assert_eq!(cache_size("512"), Some(512));
        assert_eq!(cache_size("12X"), None);
        assert_eq!(cache_size(""), None);
        assert!(prefetch_bytes() >= 1 << 20);
    }

    /// The SIMD node test agrees with the scalar one on random rays through a real BVH.
    #[test]
    fn simd_node_test_matches_scalar() {
        let m = crate::geometry::shapes::sphere(Vec3::ZERO, 1.0, 24);
        let b = Blas::build(&[(&m, 0)]);
        let mut rng = Pcg32::new(7, 7);
        let mut checked = 0;
        for _ in 0..20_000 {
            let (o, d) = random_ray(&mut rng);
            let r = BvhRay::new(o, d, 0.0, rng.next_f32() * 5.0);
            for node in b.nodes.iter() {
                let (h, near) = node_hits(node, o, r.inv_direction, r.tmax);
                let (hs, near_s) = node_hits_scalar(node, o, r.inv_direction, r.tmax);
                assert_eq!(h, hs);
                for c in 0..8 {
                    if h & (1 << c) != 0 {
                        assert!((near[c] - near_s[c]).abs() <= 1e-5 * near_s[c].abs().max(1.0));
                    }
                }
                checked += 1;
            }
        }
        assert!(checked > 20_000);
    }

    /// The walk finds what testing every triangle finds: the same closest hit (distance
    /// and, but for ties, triangle) and the same occlusion answer, on a mesh deep enough
    /// for several levels, through a TLAS of transformed instances as well.
    #[test]
    fn walk_agrees_with_brute_force() {
        let m = crate::geometry::shapes::sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 48);
        let blas = Blas::build(&[(&m, 0)]);
        assert!(blas.node_count() > 9, "{} nodes", blas.node_count());
        assert!(blas.blocks.is_empty());
        queries_agree_with_brute_force(blas, 0.0);
    }

    /// A BLAS small enough to be tested whole, in blocks of eight ([`super::super::tri8`]),
    /// answers as the brute-force loop does: the same triangles, distances and barycentrics
    /// within rounding (its test divides once, at the end).
    #[test]
    fn blocks_agree_with_brute_force() {
        // 56 triangles (seven blocks); a degenerate one (a point) and a duplicate, whose
        // ties the blocks must break as well as the loop does
        let mut m = crate::geometry::shapes::sphere(Vec3::new(0.3, -0.2, 0.1), 1.0, 4);
        let n = m.positions.len() as u32;
        m.positions.push(Vec3::ZERO);
        m.indices.push([n, n, n]);
        m.indices.push(m.indices[5]);
        let blas = Blas::build(&[(&m, 0)]);
        assert_eq!(blas.blocks.is_empty(), !super::super::tri8::AVAILABLE);
        assert!(
            blas.triangle_count() <= SMALL_BLAS,
            "{}",
            blas.triangle_count()
        );
        queries_agree_with_brute_force(blas, 1e-5);
    }

    /// Closest hits and occlusion against testing every triangle with [`intersect_tri`], on
    /// `blas` and on a TLAS of two instances of it; distances and barycentrics agree to
    /// within `tol` relative (0: bit for bit).
    fn queries_agree_with_brute_force(blas: Blas, tol: f32) {
        let near = |a: f32, b: f32| (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0);
        let brute = |o: Vec3A, d: Vec3A, tmax: f32| {
            let mut best: Option<(f32, usize)> = None;
            for (i, tri) in blas.tris.iter().enumerate() {
                if let Some((t, _, _)) = intersect_tri(tri, o, d, best.map_or(tmax, |b| b.0)) {
                    best = Some((t, i));
                }
            }
            best
        };
        let shift = Transform::translate(Vec3::new(2.5, 0.0, 0.0));
        let accel = Accel::new(
            vec![blas.clone()],
            vec![
                InstanceRecord {
                    blas: 0,
                    to_world: Transform::IDENTITY,
                    identity: true,
                },
                InstanceRecord {
                    blas: 0,
                    to_world: shift,
                    identity: false,
                },
            ],
        );
        let mut rng = Pcg32::new(11, 5);
        let (mut hits, mut blocked) = (0, 0);
        for _ in 0..20_000 {
            let (o, d) = random_ray(&mut rng);
            let tmax = rng.next_f32() * 4.0;
            let mut h = Hit::none(tmax);
            let found = blas.intersect(o, d, &mut h, 0);
            let want = brute(o, d, tmax);
            assert_eq!(found, want.is_some());
            if let Some((t, i)) = want {
                assert!(near(h.t, t), "{} vs {t}", h.t);
                let (_, u, v) = intersect_tri(&blas.tris[h.prim as usize], o, d, f32::INFINITY)
                    .expect("the triangle hit");
                assert!(near(h.b.x, u) && near(h.b.y, v), "{} vs {u}, {v}", h.b);
                assert!(h.prim == i as u32 || blas.tris[h.prim as usize].ng != blas.tris[i].ng);
                hits += 1;
            }
            assert_eq!(blas.occluded(o, d, tmax), want.is_some());
            blocked += want.is_some() as u32;
            // the TLAS: the nearer of the two instances' answers
            let there = brute(o - Vec3A::new(2.5, 0.0, 0.0), d, tmax);
            let ray = Ray::new(o.into(), d.into(), tmax);
            let nearest = match (want, there) {
                (Some(a), Some(b)) => Some(a.0.min(b.0)),
                (a, b) => a.or(b).map(|x| x.0),
            };
            let got = accel.intersect(&ray);
            assert_eq!(got.is_some(), nearest.is_some());
            if let (Some(h), Some(t)) = (got, nearest) {
                assert!(near(h.t, t), "{} vs {t}", h.t);
            }
            assert_eq!(accel.occluded(&ray), nearest.is_some());
        }
        assert!(
            hits > 2000 && blocked > 2000,
            "{hits} hits, {blocked} blocked"
        );
    }
}
