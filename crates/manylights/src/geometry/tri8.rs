//! Triangles eight at a time, for BLASes too small to be worth a tree.
//!
//! A BLAS of a few dozen triangles (the Cornell box's walls and boxes, a small instanced
//! prop) is cheaper to test whole, eight triangles per AVX2 instruction, than to walk: the
//! walk's branches (which children a ray meets, whether it meets a leaf's triangle, how many
//! triangles a leaf holds) go one way or the other at random from ray to ray and are
//! mispredicted about half the time, and a 36-triangle box has a handful of them per ray.
//! Testing every block has no branch that depends on the data but the loop's.
//!
//! The test is Möller–Trumbore as in [`super::bvh`], with the distance and barycentrics
//! left scaled by the determinant (Embree's form): each lane keeps its nearest hit as a
//! fraction, and the one division is made at the end, for the eight lanes' nearest. The
//! results agree with the walk's to a few units in the last place.

/// Eight triangles in structure-of-arrays form: `v[k][lane]` for the components of vertex 0
/// (k = 0..3), edge 1 (3..6), edge 2 (6..9) and the unnormalised normal e1 × e2 (9..12).
/// Unused lanes are all zero, which no ray hits (its determinant is 0).
#[derive(Clone, Debug)]
#[repr(C, align(32))]
pub(crate) struct Block {
    v: [[f32; 8]; 12],
}

/// Packs `(v0, e1, e2, ng)` records into blocks of eight, in order: triangle `i` is lane
/// `i % 8` of block `i / 8`.
pub(crate) fn pack(tris: impl ExactSizeIterator<Item = [[f32; 3]; 4]>) -> Vec<Block> {
    let n = tris.len();
    let mut blocks = vec![Block { v: [[0.0; 8]; 12] }; n.div_ceil(8)];
    for (i, t) in tris.enumerate() {
        let b = &mut blocks[i / 8];
        for (k, c) in t.iter().flatten().enumerate() {
            b.v[k][i % 8] = *c;
        }
    }
    blocks
}

/// Whether this build can use blocks (AVX2 and FMA compiled in).
pub(crate) const AVAILABLE: bool = cfg!(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
));

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
mod avx2 {
    use super::Block;
    use std::arch::x86_64::*;

    /// The test of one block, without a division: `(hit mask, T, |det|, U, V)`, where the
    /// distance and barycentrics of a lane are T/|det|, U/|det| and V/|det|. A lane hits when
    /// those lie in the triangle and its distance is under `tmax_t / tmax_det` (per lane:
    /// each keeps its own nearest hit as a fraction, compared by cross-multiplying).
    #[inline(always)]
    unsafe fn test(
        b: &Block,
        o: [__m256; 3],
        d: [__m256; 3],
        tmax_t: __m256,
        tmax_det: __m256,
    ) -> [__m256; 5] {
        let l = |k: usize| _mm256_load_ps(b.v[k].as_ptr());
        let dot = |a: [__m256; 3], b: [__m256; 3]| {
            _mm256_fmadd_ps(
                a[0],
                b[0],
                _mm256_fmadd_ps(a[1], b[1], _mm256_mul_ps(a[2], b[2])),
            )
        };
        let sign = _mm256_set1_ps(-0.0);
        let c = [
            _mm256_sub_ps(l(0), o[0]),
            _mm256_sub_ps(l(1), o[1]),
            _mm256_sub_ps(l(2), o[2]),
        ];
        let r = [
            _mm256_fmsub_ps(c[1], d[2], _mm256_mul_ps(c[2], d[1])),
            _mm256_fmsub_ps(c[2], d[0], _mm256_mul_ps(c[0], d[2])),
            _mm256_fmsub_ps(c[0], d[1], _mm256_mul_ps(c[1], d[0])),
        ];
        let e1 = [l(3), l(4), l(5)];
        let e2 = [l(6), l(7), l(8)];
        let ng = [l(9), l(10), l(11)];
        // det = −ng·d; scaled by it, u = −r·e2, v = r·e1, t = −ng·c. With s the sign of
        // −det (the sign bit of ng·d), each of them times sign(det) is its dot product
        // with the sign bit flipped by s or not.
        let nd = dot(ng, d);
        let s = _mm256_and_ps(nd, sign);
        let abs_det = _mm256_andnot_ps(sign, nd);
        let flip = _mm256_xor_ps(s, sign);
        let u = _mm256_xor_ps(dot(r, e2), s);
        let v = _mm256_xor_ps(dot(r, e1), flip);
        let t = _mm256_xor_ps(dot(ng, c), s);
        // ordered comparisons: a zero determinant (or the NaNs of an infinite `tmax` times
        // zero) fails one of them
        let zero = _mm256_setzero_ps();
        let ok = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(u, zero),
                _mm256_cmp_ps::<_CMP_GE_OQ>(v, zero),
            ),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_add_ps(u, v), abs_det),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GT_OQ>(t, zero),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(
                        _mm256_mul_ps(t, tmax_det),
                        _mm256_mul_ps(tmax_t, abs_det),
                    ),
                ),
            ),
        );
        [ok, t, abs_det, u, v]
    }

    #[inline(always)]
    unsafe fn splat(p: glam::Vec3A) -> [__m256; 3] {
        [
            _mm256_set1_ps(p.x),
            _mm256_set1_ps(p.y),
            _mm256_set1_ps(p.z),
        ]
    }

    /// The nearest hit within `(0, tmax)`: (triangle, t, b1, b2). Each lane keeps its own
    /// nearest over the blocks (blends, no branches); the nearest of the eight is taken once.
    #[inline(always)]
    pub(crate) fn closest(
        blocks: &[Block],
        o: glam::Vec3A,
        d: glam::Vec3A,
        tmax: f32,
    ) -> Option<(u32, f32, f32, f32)> {
        // SAFETY: this module is compiled only where AVX2 and FMA are enabled.
        unsafe {
            let (o, d) = (splat(o), splat(d));
            let mut best_t = _mm256_set1_ps(tmax);
            let mut best_det = _mm256_set1_ps(1.0);
            let mut best_i = _mm256_set1_epi32(-1);
            let (mut best_u, mut best_v) = (_mm256_setzero_ps(), _mm256_setzero_ps());
            let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            for (k, b) in blocks.iter().enumerate() {
                let [ok, t, det, u, v] = test(b, o, d, best_t, best_det);
                best_t = _mm256_blendv_ps(best_t, t, ok);
                best_det = _mm256_blendv_ps(best_det, det, ok);
                best_u = _mm256_blendv_ps(best_u, u, ok);
                best_v = _mm256_blendv_ps(best_v, v, ok);
                let idx = _mm256_add_epi32(lanes, _mm256_set1_epi32(8 * k as i32));
                best_i = _mm256_castps_si256(_mm256_blendv_ps(
                    _mm256_castsi256_ps(best_i),
                    _mm256_castsi256_ps(idx),
                    ok,
                ));
            }
            // the one division: each lane's nearest distance
            let inv = _mm256_div_ps(_mm256_set1_ps(1.0), best_det);
            let dist = _mm256_mul_ps(best_t, inv);
            // the nearest lane (on a tie, as on a shared edge, the lowest)
            let mut m = _mm256_min_ps(dist, _mm256_permute_ps::<0b10_11_00_01>(dist));
            m = _mm256_min_ps(m, _mm256_permute_ps::<0b01_00_11_10>(m));
            m = _mm256_min_ps(m, _mm256_permute2f128_ps::<1>(m, m));
            let at_min = _mm256_cmp_ps::<_CMP_EQ_OQ>(dist, m);
            let hit = _mm256_andnot_ps(
                _mm256_castsi256_ps(_mm256_cmpeq_epi32(best_i, _mm256_set1_epi32(-1))),
                at_min,
            );
            let mask = _mm256_movemask_ps(hit) as u32;
            if mask == 0 {
                return None;
            }
            let lane = mask.trailing_zeros() as usize;
            let (mut t, mut i, mut u, mut v) = ([0f32; 8], [0i32; 8], [0f32; 8], [0f32; 8]);
            _mm256_storeu_ps(t.as_mut_ptr(), dist);
            _mm256_storeu_si256(i.as_mut_ptr() as *mut __m256i, best_i);
            _mm256_storeu_ps(u.as_mut_ptr(), _mm256_mul_ps(best_u, inv));
            _mm256_storeu_ps(v.as_mut_ptr(), _mm256_mul_ps(best_v, inv));
            // (a distance rounded to `tmax` or past it is no hit under `tmax`)
            (t[lane] < tmax).then(|| (i[lane] as u32, t[lane], u[lane], v[lane]))
        }
    }

    /// The first triangle (in block order) hit within `(0, tmax)`.
    #[inline(always)]
    pub(crate) fn any(blocks: &[Block], o: glam::Vec3A, d: glam::Vec3A, tmax: f32) -> Option<u32> {
        // SAFETY: this module is compiled only where AVX2 and FMA are enabled.
        unsafe {
            let (o, d) = (splat(o), splat(d));
            let (tmax, one) = (_mm256_set1_ps(tmax), _mm256_set1_ps(1.0));
            for (k, b) in blocks.iter().enumerate() {
                let [ok, ..] = test(b, o, d, tmax, one);
                let mask = _mm256_movemask_ps(ok) as u32;
                if mask != 0 {
                    return Some(8 * k as u32 + mask.trailing_zeros());
                }
            }
            None
        }
    }
}

/// Where AVX2 is not compiled in, queries never reach the blocks ([`AVAILABLE`] is false, so
/// no BLAS has any).
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
)))]
mod fallback {
    use super::Block;

    pub(crate) fn closest(
        _: &[Block],
        _: glam::Vec3A,
        _: glam::Vec3A,
        _: f32,
    ) -> Option<(u32, f32, f32, f32)> {
        unreachable!("triangle blocks need AVX2")
    }

    pub(crate) fn any(_: &[Block], _: glam::Vec3A, _: glam::Vec3A, _: f32) -> Option<u32> {
        unreachable!("triangle blocks need AVX2")
    }
}

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
pub(crate) use avx2::{any, closest};
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
)))]
pub(crate) use fallback::{any, closest};
