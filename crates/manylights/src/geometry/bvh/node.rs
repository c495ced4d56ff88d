//! What a traversal tests: the triangle record and its intersection (Möller–Trumbore in
//! Embree's form), the CWBVH node test (scalar, and AVX2 where the CPU has it, agreeing
//! lane for lane), and the prefetch of the children a node test hits.

use crate::math::prefetch;
use glam::Vec3A;
use obvhs::cwbvh::node::CwBvhNode;

/// Precomputed triangle for intersection, in BVH order (64 bytes: the unnormalised normal is
/// kept, which saves a cross product per test — measured 8% more closest-hit rays/s).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(super) struct TriRecord {
    pub(super) v0: Vec3A,
    pub(super) e1: Vec3A,
    pub(super) e2: Vec3A,
    pub(super) ng: Vec3A,
}
const _: () = assert!(std::mem::size_of::<TriRecord>() == 64);

/// Möller–Trumbore in the form Embree uses. Returns (t, b1, b2) when `0 < t < tmax`.
#[inline(always)]
pub(super) fn intersect_tri(
    tri: &TriRecord,
    o: Vec3A,
    d: Vec3A,
    tmax: f32,
) -> Option<(f32, f32, f32)> {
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

/// A BLAS larger than the last-level cache (nodes and triangles) prefetches the children
/// its node tests hit. On a 1M-triangle mesh (84 MB) that is 1.4–1.5× the rays/s, closest
/// and any-hit. A BLAS the cache holds gains nothing: prefetching cost 2–3% of the
/// Cornell box's render, and on the 261k-triangle box (22 MB, on a 32 MB cache; the
/// threshold was a fixed 2 MB before) ten alternated renders each way took 1.66 s with
/// it and 1.65 s without.
pub(super) fn prefetch_bytes() -> usize {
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
pub(super) fn cache_size(s: &str) -> Option<usize> {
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
pub(super) fn prefetch_children(
    node: &CwBvhNode,
    hits: u32,
    nodes: &[CwBvhNode],
    tris: &[TriRecord],
) {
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
pub(super) fn node_hits(node: &CwBvhNode, o: Vec3A, inv_d: Vec3A, tmax: f32) -> (u32, [f32; 8]) {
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
pub(super) fn node_hits_scalar(
    node: &CwBvhNode,
    o: Vec3A,
    inv_d: Vec3A,
    tmax: f32,
) -> (u32, [f32; 8]) {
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
pub(super) unsafe fn node_hits_avx2(
    node: &CwBvhNode,
    o: Vec3A,
    inv_d: Vec3A,
    tmax: f32,
) -> (u32, [f32; 8]) {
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
