//! Owen-scrambled Sobol points, padded by shuffling (Burley 2020, "Practical Hash-based Owen
//! Scrambling", JCGT 9(4)).
//!
//! Each sample draws dimensions four at a time from the first four Sobol dimensions. Every
//! group of four gets its own seed, which both Owen-scrambles the values and shuffles the
//! sample index, so that groups are decorrelated from one another while each group keeps
//! Sobol's (0,2)-sequence stratification in its first two dimensions.

/// Direction numbers for the first four Sobol dimensions (Joe & Kuo), generated at compile time.
const DIRECTIONS: [[u32; 32]; 4] = directions();

const fn directions() -> [[u32; 32]; 4] {
    let mut v = [[0u32; 32]; 4];
    // dimension 0: van der Corput
    let mut i = 0;
    while i < 32 {
        v[0][i] = 1u32 << (31 - i);
        i += 1;
    }
    // (degree s, coefficients a, initial m) of the primitive polynomials for dimensions 1..3
    let params: [(usize, u32, [u32; 3]); 3] =
        [(1, 0, [1, 0, 0]), (2, 1, [1, 3, 0]), (3, 1, [1, 3, 1])];
    let mut d = 0;
    while d < 3 {
        let (s, a, m) = params[d];
        let mut k = 0;
        while k < 32 {
            if k < s {
                v[d + 1][k] = m[k] << (31 - k);
            } else {
                let mut x = v[d + 1][k - s] ^ (v[d + 1][k - s] >> s);
                let mut j = 1;
                while j < s {
                    if (a >> (s - 1 - j)) & 1 == 1 {
                        x ^= v[d + 1][k - j];
                    }
                    j += 1;
                }
                v[d + 1][k] = x;
            }
            k += 1;
        }
        d += 1;
    }
    v
}

/// Per dimension and index byte, the XOR of the direction numbers that byte selects: a
/// Sobol value is four table lookups instead of a loop over 32 bits (16 KiB, fits L1).
static BYTE_TABLES: [[[u32; 256]; 4]; 4] = byte_tables(false);

/// The same tables in the bit-reversed domain Owen scrambling works in: indexed by the
/// bytes of the reversed index, holding reversed values. Scrambling then needs one bit
/// reversal per value instead of three (see [`sobol4`]).
#[cfg(test)]
static REVERSED_TABLES: [[[u32; 256]; 4]; 4] = byte_tables(true);

/// The reversed byte tables with the four dimensions side by side, so that one 16-byte load per
/// index byte gives all four (the sampler evaluates a group of four dimensions at once).
static REVERSED_TABLES_4: [[[u32; 4]; 256]; 4] = interleave(&byte_tables(true));

const fn interleave(t: &[[[u32; 256]; 4]; 4]) -> [[[u32; 4]; 256]; 4] {
    let mut out = [[[0u32; 4]; 256]; 4];
    let mut byte = 0;
    while byte < 4 {
        let mut v = 0;
        while v < 256 {
            let mut d = 0;
            while d < 4 {
                out[byte][v][d] = t[d][byte][v];
                d += 1;
            }
            v += 1;
        }
        byte += 1;
    }
    out
}

const fn reverse8(v: usize) -> usize {
    let mut r = 0;
    let mut i = 0;
    while i < 8 {
        if (v >> i) & 1 == 1 {
            r |= 1 << (7 - i);
        }
        i += 1;
    }
    r
}

const fn byte_tables(reversed: bool) -> [[[u32; 256]; 4]; 4] {
    let mut t = [[[0u32; 256]; 4]; 4];
    let mut d = 0;
    while d < 4 {
        let mut byte = 0;
        while byte < 4 {
            let mut v = 0;
            while v < 256 {
                // reversed: byte k of the reversed index is byte 3-k of the index, bit-reversed
                let (src_byte, src_v) = if reversed {
                    (3 - byte, reverse8(v))
                } else {
                    (byte, v)
                };
                let mut x = 0u32;
                let mut bit = 0;
                while bit < 8 {
                    if (src_v >> bit) & 1 == 1 {
                        x ^= DIRECTIONS[d][src_byte * 8 + bit];
                    }
                    bit += 1;
                }
                t[d][byte][v] = if reversed { x.reverse_bits() } else { x };
                v += 1;
            }
            byte += 1;
        }
        d += 1;
    }
    t
}

#[inline]
fn lookup(t: &[[u32; 256]; 4], index: u32) -> u32 {
    t[0][(index & 0xff) as usize]
        ^ t[1][((index >> 8) & 0xff) as usize]
        ^ t[2][((index >> 16) & 0xff) as usize]
        ^ t[3][(index >> 24) as usize]
}

/// Unscrambled Sobol value of `index` in dimension `dim` (< 4), as 32 fixed-point bits.
#[inline]
pub fn sobol_u32(index: u32, dim: usize) -> u32 {
    lookup(&BYTE_TABLES[dim], index)
}

/// Owen-scrambled value in dimension `dim` of the sample whose *reversed* shuffled index is
/// `rev_index`, for a dimension seed: equal to
/// `nested_uniform_scramble(sobol_u32(reverse(rev_index), dim), seed)`.
#[cfg(test)]
fn scrambled_from_reversed(rev_index: u32, dim: usize, seed: u32) -> u32 {
    laine_karras_permutation(lookup(&REVERSED_TABLES[dim], rev_index), seed).reverse_bits()
}

/// `G` groups of four dimensions at once: `[g][d]` is
/// `scrambled_from_reversed(rev_index[g], d, dim_seed[g][d])`, as a unit float (the
/// dimension seeds are [`dimension_seeds`] of the group's seed).
/// Written lane-wise over arrays so that it compiles to 8-wide SIMD (bit reversal included).
/// Inlined, so that its values go to the sampler's cache from registers.
#[inline(always)]
fn groups_from_reversed<const G: usize>(
    rev_index: [u32; G],
    dim_seed: &[[u32; 4]; G],
) -> [[f32; 4]; G] {
    let t = &REVERSED_TABLES_4;
    let mut v = [[0u32; 4]; G];
    for g in 0..G {
        let b = rev_index[g].to_le_bytes();
        let rows = [
            t[0][b[0] as usize],
            t[1][b[1] as usize],
            t[2][b[2] as usize],
            t[3][b[3] as usize],
        ];
        for d in 0..4 {
            v[g][d] = rows[0][d] ^ rows[1][d] ^ rows[2][d] ^ rows[3][d];
        }
    }
    let mut x = [[0f32; 4]; G];
    for g in 0..G {
        for d in 0..4 {
            x[g][d] = crate::sampling::rng::u32_to_unit(
                laine_karras_permutation(v[g][d], dim_seed[g][d]).reverse_bits(),
            );
        }
    }
    x
}

/// The Owen-scrambling seeds of a group's four dimensions, from the group's seed.
#[inline]
fn dimension_seeds(set_seed: u32) -> [u32; 4] {
    [0, 1, 2, 3].map(|d| hash_combine(set_seed, d))
}

#[inline]
fn laine_karras_permutation(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Nested uniform (Owen) scramble of 32 fixed-point bits.
#[inline]
pub fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras_permutation(x.reverse_bits(), seed).reverse_bits()
}

#[inline]
fn hash_combine(seed: u32, v: u32) -> u32 {
    seed ^ (v
        .wrapping_add(seed << 6)
        .wrapping_add(seed >> 2)
        .wrapping_add(0x9e37_79b9))
}

#[inline]
fn hash_u32(mut x: u32) -> u32 {
    // lowbias32 (Wellons)
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
}

/// Four shuffled, Owen-scrambled Sobol dimensions of sample `index` for a given `seed`.
#[inline]
pub fn sobol4(index: u32, seed: u32) -> [f32; 4] {
    let shuffled = nested_uniform_scramble(index, seed);
    let mut out = [0.0f32; 4];
    for (d, o) in out.iter_mut().enumerate() {
        let x = nested_uniform_scramble(sobol_u32(shuffled, d), hash_combine(seed, d as u32));
        *o = crate::sampling::rng::u32_to_unit(x);
    }
    out
}

/// The block of four groups of four that holds dimension `dim`: block b is groups 4b − 1 to
/// 4b + 2, so that it holds two bounces' eight dimensions each (`reference::bounce_dim`;
/// block 0 holds the camera's group and the first bounce).
#[inline]
fn block_of(dim: u32) -> u32 {
    (dim + 4) >> 4
}

/// Where dimension `dim` sits in its block's sixteen cached values.
#[inline]
fn lane_of(dim: u32) -> usize {
    ((dim + 4) & 15) as usize
}

/// Blocks whose group seeds a sampler keeps for its pixel ([`Sampler::start`]): the first
/// four hold the camera and eight bounces, which most paths do not outlive.
const SEEDED_BLOCKS: usize = 4;

/// Per-sample source of well-distributed numbers.
///
/// The integrator positions the stream with [`Sampler::set_dimension`] at fixed offsets (the
/// camera uses dimensions 0–3, bounce `k` a fixed block after it), so that the same dimension
/// is used for the same decision in every sample of a pixel.
#[derive(Clone, Debug)]
pub struct Sampler {
    kind: SamplerKind,
    /// The (seed, stream) of the pixel being sampled, and its hash.
    stream: Option<(u64, u64)>,
    stream_hash: u64,
    index: u32,
    dim: u32,
    /// The block of groups of four dimensions last computed ([`block_of`]), and its values.
    /// Two bounces at a time: the two computations overlap, and the call is made half as
    /// often (the Cornell box rendered 3% faster than with one bounce at a time, and 3%
    /// slower with four, most of whose values a path ends before using).
    cache_block: u32,
    cache: [f32; 16],
    /// Per block below [`SEEDED_BLOCKS`]: its groups' seeds and their dimension seeds,
    /// which depend on the pixel only and so are hashed once for all its samples; bit `b`
    /// of `seeded` says block `b`'s are set for the current pixel.
    group_seeds: [[u32; 4]; SEEDED_BLOCKS],
    dim_seeds: [[[u32; 4]; 4]; SEEDED_BLOCKS],
    seeded: u32,
    rng: crate::sampling::rng::Pcg32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerKind {
    /// Owen-scrambled Sobol (default).
    Sobol,
    /// Independent uniform random numbers (PCG32), for comparisons.
    Independent,
}

impl SamplerKind {
    /// The name the CLI and the image metadata give it.
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Sobol => "sobol",
            SamplerKind::Independent => "independent",
        }
    }
}

impl Sampler {
    pub fn new(kind: SamplerKind) -> Sampler {
        Sampler {
            kind,
            stream: None,
            stream_hash: 0,
            index: 0,
            dim: 0,
            cache_block: u32::MAX,
            cache: [0.0; 16],
            group_seeds: [[0; 4]; SEEDED_BLOCKS],
            dim_seeds: [[[0; 4]; 4]; SEEDED_BLOCKS],
            seeded: 0,
            rng: crate::sampling::rng::Pcg32::new(0, 0),
        }
    }

    /// Starts sample `index` of the pixel (or other stream) identified by `stream` under `seed`.
    pub fn start(&mut self, seed: u64, stream: u64, index: u32) {
        if self.stream != Some((seed, stream)) {
            self.stream_hash = crate::sampling::rng::hash3(seed, stream, 0x5eed);
            self.stream = Some((seed, stream));
            self.seeded = 0;
        }
        self.index = index;
        self.dim = 0;
        self.cache_block = u32::MAX;
        if self.kind == SamplerKind::Independent {
            self.rng = crate::sampling::rng::Pcg32::new(self.stream_hash, index as u64);
        }
    }

    /// Jumps to dimension `d` of the current sample.
    #[inline]
    pub fn set_dimension(&mut self, d: u32) {
        self.dim = d;
    }

    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        if self.kind == SamplerKind::Sobol && block_of(self.dim) == self.cache_block {
            let v = self.cache[lane_of(self.dim)];
            self.dim += 1;
            return v;
        }
        self.next_1d_uncached()
    }

    #[inline(never)]
    fn next_1d_uncached(&mut self) -> f32 {
        match self.kind {
            SamplerKind::Independent => self.rng.next_f32(),
            SamplerKind::Sobol => {
                self.fill_block(block_of(self.dim));
                let v = self.cache[lane_of(self.dim)];
                self.dim += 1;
                v
            }
        }
    }

    /// Computes block `block` of the current sample into the cache.
    #[inline(always)]
    fn fill_block(&mut self, block: u32) {
        // per group of four: its seed and the shuffled index (kept bit-reversed); for
        // block 0 the first group (number -1) is computed and never read
        let (seeds, dim_seeds) = self.seeds_of(block);
        let rev = self.index.reverse_bits();
        let shuffled = seeds.map(|seed| laine_karras_permutation(rev, seed));
        self.cache
            .copy_from_slice(groups_from_reversed(shuffled, &dim_seeds).as_flattened());
        self.cache_block = block;
    }

    /// The current pixel's seed, from which its groups' seeds are hashed.
    #[inline(always)]
    fn pixel_seed(&self) -> u32 {
        self.stream_hash as u32
    }

    /// The seeds of block `block`'s four groups and of their dimensions: kept for the
    /// pixel (hashed on first use) below [`SEEDED_BLOCKS`], hashed each time past it.
    #[inline(always)]
    fn seeds_of(&mut self, block: u32) -> ([u32; 4], [[u32; 4]; 4]) {
        let first = (4 * block).wrapping_sub(1);
        let seed = self.pixel_seed();
        let hash = || {
            let s = [0, 1, 2, 3].map(|k| hash_u32(seed ^ hash_u32(first.wrapping_add(k))));
            (s, s.map(dimension_seeds))
        };
        let b = block as usize;
        if b >= SEEDED_BLOCKS {
            return hash();
        }
        if self.seeded & (1 << b) == 0 {
            (self.group_seeds[b], self.dim_seeds[b]) = hash();
            self.seeded |= 1 << b;
        }
        (self.group_seeds[b], self.dim_seeds[b])
    }

    /// Dimensions `d` to `d + 7` of the current sample, where `d` is a bounce's first
    /// dimension (4 + 8k, `reference::bounce_dim`): one block holds all eight, so one check
    /// replaces eight [`Sampler::get_1d`]s. The independent sampler draws eight numbers.
    #[inline]
    pub fn get_8(&mut self, d: u32) -> [f32; 8] {
        debug_assert_eq!(d % 8, 4, "not a bounce's first dimension");
        if self.kind == SamplerKind::Independent {
            return [(); 8].map(|_| self.rng.next_f32());
        }
        let block = block_of(d);
        if block != self.cache_block {
            self.fill_block_cold(block);
        }
        self.dim = d + 8;
        let lane = lane_of(d);
        let mut out = [0.0; 8];
        out.copy_from_slice(&self.cache[lane..lane + 8]);
        out
    }

    #[inline(never)]
    fn fill_block_cold(&mut self, block: u32) {
        self.fill_block(block)
    }

    /// Dimension `d` of the current sample.
    #[inline]
    pub fn get_1d(&mut self, d: u32) -> f32 {
        self.dim = d;
        self.next_1d()
    }

    /// Dimensions `d` and `d + 1` of the current sample (`d` even keeps them in one
    /// stratified group of four).
    #[inline]
    pub fn get_2d(&mut self, d: u32) -> glam::Vec2 {
        self.dim = d;
        let x = self.next_1d();
        let y = self.next_1d();
        glam::Vec2::new(x, y)
    }

    #[inline]
    pub fn next_2d(&mut self) -> glam::Vec2 {
        // keep pairs inside one group of four so both come from the stratified dimensions
        if self.kind == SamplerKind::Sobol && self.dim & 1 == 1 {
            self.dim += 1;
        }
        let x = self.next_1d();
        let y = self.next_1d();
        glam::Vec2::new(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_dimensions_match_sobol() {
        let d1: Vec<f32> = (0..8)
            .map(|i| sobol_u32(i, 1) as f32 / 4294967296.0)
            .collect();
        assert_eq!(d1, vec![0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875]);
        let d2: Vec<f32> = (0..5)
            .map(|i| sobol_u32(i, 2) as f32 / 4294967296.0)
            .collect();
        assert_eq!(d2, vec![0.0, 0.5, 0.75, 0.25, 0.375]);
    }

    /// Every dyadic elementary interval of area 1/N holds exactly one point (the (0,2) property
    /// of dimensions 0 and 1) — and scrambling must keep it.
    #[test]
    fn scrambled_pairs_are_0_2_nets() {
        for seed in [1u32, 77, 123456] {
            for log_n in [4u32, 6] {
                let n = 1u32 << log_n;
                let pts: Vec<[f32; 4]> = (0..n).map(|i| sobol4(i, seed)).collect();
                for log_x in 0..=log_n {
                    let (nx, ny) = (1u32 << log_x, 1u32 << (log_n - log_x));
                    let mut count = vec![0u32; (nx * ny) as usize];
                    for p in &pts {
                        let cx = (p[0] * nx as f32) as u32;
                        let cy = (p[1] * ny as f32) as u32;
                        count[(cy * nx + cx) as usize] += 1;
                    }
                    assert!(count.iter().all(|&c| c == 1), "seed {seed} n {n} nx {nx}");
                }
            }
        }
    }

    #[test]
    fn reversed_tables_agree_with_plain_scrambling() {
        let mut rng = crate::sampling::Pcg32::new(3, 3);
        for _ in 0..10_000 {
            let (idx, seed) = (rng.next_u32(), rng.next_u32());
            for d in 0..4 {
                let rev = laine_karras_permutation(idx.reverse_bits(), seed);
                let shuffled = nested_uniform_scramble(idx, seed);
                assert_eq!(rev.reverse_bits(), shuffled);
                let a = scrambled_from_reversed(rev, d, seed ^ 77);
                let b = nested_uniform_scramble(sobol_u32(shuffled, d), seed ^ 77);
                assert_eq!(a, b);
            }
        }
        for _ in 0..1000 {
            let rev = [rng.next_u32(), rng.next_u32()];
            let seed = [rng.next_u32(), rng.next_u32()];
            let g = groups_from_reversed(rev, &seed.map(dimension_seeds));
            for (k, g) in g.iter().flatten().enumerate() {
                let (i, d) = (k / 4, k % 4);
                let x = scrambled_from_reversed(rev[i], d, hash_combine(seed[i], d as u32));
                assert_eq!(*g, crate::sampling::rng::u32_to_unit(x));
            }
        }
        // and the sampler produces exactly sobol4's values
        let mut s = Sampler::new(SamplerKind::Sobol);
        s.start(1, 2, 37);
        let seed = hash_u32(s.pixel_seed() ^ hash_u32(0));
        let want = sobol4(37, seed);
        for (d, w) in want.iter().enumerate() {
            assert_eq!(s.get_1d(d as u32), *w);
        }
        // in every group, whatever order the dimensions are asked for in
        for d in [13u32, 5, 22, 4, 0, 31, 12, 7, 17, 2, 40, 9] {
            let seed = hash_u32(s.pixel_seed() ^ hash_u32(d / 4));
            assert_eq!(
                s.get_1d(d),
                sobol4(37, seed)[d as usize % 4],
                "dimension {d}"
            );
        }
    }

    /// `get_8` gives what eight `get_1d`s give, and the seeds a sampler keeps per pixel
    /// give what a fresh sampler computes, whatever pixels came before.
    #[test]
    fn bounce_fetch_and_kept_seeds_agree_with_fresh_values() {
        let fresh = |stream: u64, index: u32, d: u32| {
            let mut s = Sampler::new(SamplerKind::Sobol);
            s.start(9, stream, index);
            s.get_1d(d)
        };
        let mut s = Sampler::new(SamplerKind::Sobol);
        for (stream, index) in [(5u64, 0u32), (5, 1), (6, 1), (5, 7), (6, 3), (6, 3)] {
            s.start(9, stream, index);
            for bounce in [0u32, 3, 1, 2, 7, 12] {
                let base = 4 + 8 * bounce;
                let got = s.get_8(base);
                for (k, g) in got.iter().enumerate() {
                    let d = base + k as u32;
                    assert_eq!(*g, fresh(stream, index, d), "stream {stream} dim {d}");
                }
            }
            assert_eq!(s.get_1d(2), fresh(stream, index, 2));
        }
    }

    #[test]
    fn values_are_in_unit_interval_and_uniform() {
        let mut s = Sampler::new(SamplerKind::Sobol);
        let mut sum = 0.0f64;
        let n = 4096;
        for i in 0..n {
            s.start(7, 3, i);
            for d in 0..20 {
                s.set_dimension(d);
                let v = s.next_1d();
                assert!((0.0..1.0).contains(&v));
                sum += v as f64;
            }
        }
        let m = sum / (n as f64 * 20.0);
        assert!((m - 0.5).abs() < 0.01, "{m}");
    }
}
