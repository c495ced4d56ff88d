//! Randomised Halton points (radical inverse in the first prime bases, each dimension
//! Cranley–Patterson rotated by a seeded offset). Keller's instant radiosity traces its
//! light particles along a Halton sequence; the rotation makes every set of virtual lights an
//! unbiased, independent draw, so averaging sets converges.

use super::rng::{hash3, Pcg32};

const PRIMES: [u32; 32] = [
    2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97,
    101, 103, 107, 109, 113, 127, 131,
];

/// Number of dimensions available.
pub const HALTON_DIMS: usize = PRIMES.len();

/// Radical inverse of `i` in base `b`.
#[inline]
pub fn radical_inverse(mut i: u64, b: u32) -> f64 {
    let inv = 1.0 / b as f64;
    let mut f = inv;
    let mut r = 0.0;
    while i > 0 {
        r += (i % b as u64) as f64 * f;
        i /= b as u64;
        f *= inv;
    }
    r
}

/// A Halton sequence with one random rotation per dimension.
#[derive(Clone, Debug)]
pub struct Halton {
    offsets: [f64; HALTON_DIMS],
}

impl Halton {
    pub fn new(seed: u64) -> Halton {
        let mut rng = Pcg32::new(hash3(seed, 0x4a17, 1), 3);
        let mut offsets = [0.0; HALTON_DIMS];
        for o in offsets.iter_mut() {
            *o = if seed == 0 { 0.0 } else { rng.next_f64() };
        }
        Halton { offsets }
    }

    /// Dimension `dim` of point `i` in [0, 1). Dimensions past the table wrap around with a
    /// different rotation (they are rarely used: deep bounces of long particle paths).
    #[inline]
    pub fn get(&self, i: u64, dim: usize) -> f32 {
        let d = dim % HALTON_DIMS;
        let extra = (dim / HALTON_DIMS) as f64 * 0.618_033_988_749_894_9;
        let v = radical_inverse(i, PRIMES[d]) + self.offsets[d] + extra;
        let v = v - v.floor();
        (v as f32).min(1.0 - f32::EPSILON / 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radical_inverse_values() {
        assert_eq!(radical_inverse(1, 2), 0.5);
        assert_eq!(radical_inverse(3, 2), 0.75);
        assert!((radical_inverse(5, 3) - (2.0 / 3.0 + 1.0 / 9.0)).abs() < 1e-12);
    }

    #[test]
    fn rotated_points_are_uniform_in_each_dimension() {
        let h = Halton::new(9);
        for d in 0..8 {
            let n = 3000;
            let mut bins = [0usize; 10];
            for i in 0..n {
                bins[(h.get(i, d) * 10.0) as usize] += 1;
            }
            assert!(
                bins.iter().all(|&b| (b as i64 - 300).abs() < 20),
                "dim {d}: {bins:?}"
            );
        }
    }
}
