//! Piecewise-constant distributions in one and two dimensions, and an alias table.

use glam::Vec2;

/// Piecewise-constant 1D distribution over `n` equal cells of [0, 1).
#[derive(Clone, Debug, Default)]
pub struct Distribution1D {
    func: Vec<f32>,
    cdf: Vec<f32>,
    integral: f32,
}

impl Distribution1D {
    /// Builds from non-negative cell values; all-zero input becomes uniform. Negative or
    /// non-finite entries count as zero.
    pub fn new(values: &[f32]) -> Distribution1D {
        let n = values.len().max(1);
        let mut func: Vec<f32> = values
            .iter()
            .map(|&v| if v.is_finite() && v > 0.0 { v } else { 0.0 })
            .collect();
        if func.is_empty() {
            func.push(0.0);
        }
        let mut cdf = Vec::with_capacity(n + 1);
        cdf.push(0.0f32);
        let mut acc = 0.0f64;
        for &f in &func {
            acc += f as f64 / n as f64;
            cdf.push(acc as f32);
        }
        let integral = acc as f32;
        if integral <= 0.0 {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f32 / n as f32;
            }
        } else {
            for c in cdf.iter_mut() {
                *c /= integral;
            }
        }
        cdf[n] = 1.0;
        Distribution1D {
            func,
            cdf,
            integral,
        }
    }

    pub fn len(&self) -> usize {
        self.func.len()
    }

    pub fn is_empty(&self) -> bool {
        self.integral <= 0.0
    }

    /// Integral of the function over [0, 1).
    pub fn integral(&self) -> f32 {
        self.integral
    }

    /// Index of the cell `u` falls into (largest i with cdf[i] <= u).
    #[inline]
    fn find(&self, u: f32) -> usize {
        let n = self.func.len();
        // partition_point over cdf[1..]: first index whose cdf exceeds u
        let i = self.cdf[1..n].partition_point(|&c| c <= u);
        i.min(n - 1)
    }

    /// Samples a continuous value in [0,1): returns (x, pdf, cell).
    #[inline]
    pub fn sample_continuous(&self, u: f32) -> (f32, f32, usize) {
        let i = self.find(u);
        let (c0, c1) = (self.cdf[i], self.cdf[i + 1]);
        let du = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.5 };
        let n = self.func.len() as f32;
        let x = ((i as f32 + du.clamp(0.0, 1.0)) / n).min(1.0 - f32::EPSILON * 0.5);
        (x, self.pdf_cell(i), i)
    }

    /// Continuous density of cell `i`.
    #[inline]
    pub fn pdf_cell(&self, i: usize) -> f32 {
        if self.integral > 0.0 {
            self.func[i] / self.integral
        } else {
            1.0
        }
    }

    /// Samples a cell: returns (index, probability, u remapped to [0,1) within the cell).
    #[inline]
    pub fn sample_discrete(&self, u: f32) -> (usize, f32, f32) {
        let i = self.find(u);
        let (c0, c1) = (self.cdf[i], self.cdf[i + 1]);
        let p = c1 - c0;
        let ur = if p > 0.0 {
            ((u - c0) / p).clamp(0.0, 1.0 - f32::EPSILON * 0.5)
        } else {
            0.0
        };
        (i, p, ur)
    }

    /// Probability of choosing cell `i` by [`Self::sample_discrete`].
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.cdf[i + 1] - self.cdf[i]
    }
}

/// Piecewise-constant 2D distribution over a `w × h` grid of [0,1)² (rows are v).
#[derive(Clone, Debug, Default)]
pub struct Distribution2D {
    conditional: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    pub fn new(values: &[f32], w: usize, h: usize) -> Distribution2D {
        let conditional: Vec<Distribution1D> = (0..h)
            .map(|y| Distribution1D::new(&values[y * w..(y + 1) * w]))
            .collect();
        let marg: Vec<f32> = conditional.iter().map(|c| c.integral()).collect();
        Distribution2D {
            marginal: Distribution1D::new(&marg),
            conditional,
        }
    }

    pub fn integral(&self) -> f32 {
        self.marginal.integral()
    }

    /// Returns (uv, pdf with respect to area on [0,1)²).
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (v, pdf_v, row) = self.marginal.sample_continuous(u.y);
        let (x, pdf_u, _) = self.conditional[row].sample_continuous(u.x);
        (Vec2::new(x, v), pdf_v * pdf_u)
    }

    pub fn pdf(&self, uv: Vec2) -> f32 {
        let h = self.conditional.len();
        let w = self.conditional[0].len();
        let iy = ((uv.y * h as f32) as usize).min(h - 1);
        let ix = ((uv.x * w as f32) as usize).min(w - 1);
        if self.marginal.integral() <= 0.0 {
            return 1.0;
        }
        self.conditional[iy].func[ix] / self.marginal.integral()
    }
}

/// Walker/Vose alias table: O(1) discrete sampling in proportion to weights.
#[derive(Clone, Debug, Default)]
pub struct AliasTable {
    /// (threshold, alias) per bin
    bins: Vec<(f32, u32)>,
    pmf: Vec<f32>,
}

impl AliasTable {
    /// Bytes held by the table.
    pub fn memory_bytes(&self) -> usize {
        self.bins.len() * std::mem::size_of::<(f32, u32)>() + self.pmf.len() * 4
    }

    pub fn new(weights: &[f32]) -> AliasTable {
        let n = weights.len();
        if n == 0 {
            return AliasTable::default();
        }
        let clean: Vec<f64> = weights
            .iter()
            .map(|&w| {
                if w.is_finite() && w > 0.0 {
                    w as f64
                } else {
                    0.0
                }
            })
            .collect();
        let total: f64 = clean.iter().sum();
        let pmf: Vec<f64> = if total > 0.0 {
            clean.iter().map(|w| w / total).collect()
        } else {
            vec![1.0 / n as f64; n]
        };
        let mut bins = vec![(1.0f32, 0u32); n];
        let mut scaled: Vec<f64> = pmf.iter().map(|p| p * n as f64).collect();
        let (mut small, mut large): (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
        for (i, &s) in scaled.iter().enumerate() {
            if s < 1.0 {
                small.push(i)
            } else {
                large.push(i)
            }
        }
        while let (Some(s), Some(&l)) = (small.pop(), large.last()) {
            bins[s] = (scaled[s] as f32, l as u32);
            scaled[l] = scaled[l] + scaled[s] - 1.0;
            if scaled[l] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        for i in large.into_iter().chain(small) {
            bins[i] = (1.0, i as u32);
        }
        AliasTable {
            bins,
            pmf: pmf.iter().map(|&p| p as f32).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.bins.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// Returns (index, probability, u remapped to [0,1)).
    #[inline]
    pub fn sample(&self, u: f32) -> (usize, f32, f32) {
        let n = self.bins.len();
        let x = u * n as f32;
        let i = (x as usize).min(n - 1);
        let up = (x - i as f32).min(1.0 - f32::EPSILON * 0.5);
        let (thr, alias) = self.bins[i];
        if up < thr {
            (i, self.pmf[i], (up / thr).min(1.0 - f32::EPSILON * 0.5))
        } else {
            let a = alias as usize;
            (
                a,
                self.pmf[a],
                ((up - thr) / (1.0 - thr)).clamp(0.0, 1.0 - f32::EPSILON * 0.5),
            )
        }
    }

    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_discrete;
    use crate::sampling::rng::Pcg32;

    #[test]
    fn distribution1d_matches_pmf() {
        let w = [1.0, 0.0, 3.0, 0.5, 2.0, 0.0, 7.0];
        let d = Distribution1D::new(&w);
        let total: f32 = (0..w.len()).map(|i| d.pmf(i)).sum();
        assert!((total - 1.0).abs() < 1e-6);
        let mut rng = Pcg32::new(1, 2);
        let p = chi2_discrete(
            w.len(),
            200_000,
            |_| d.sample_discrete(rng.next_f32()).0,
            |i| d.pmf(i) as f64,
        );
        assert!(p > 1e-3, "p-value {p}");
    }

    #[test]
    fn alias_table_matches_pmf() {
        let w: Vec<f32> = (0..37).map(|i| ((i * 7919) % 13) as f32).collect();
        let t = AliasTable::new(&w);
        let total: f32 = (0..w.len()).map(|i| t.pmf(i)).sum();
        assert!((total - 1.0).abs() < 1e-5);
        let mut rng = Pcg32::new(3, 4);
        let p = chi2_discrete(
            w.len(),
            300_000,
            |_| t.sample(rng.next_f32()).0,
            |i| t.pmf(i) as f64,
        );
        assert!(p > 1e-3, "p-value {p}");
        for (i, &wi) in w.iter().enumerate() {
            if wi == 0.0 {
                assert_eq!(t.pmf(i), 0.0);
            }
        }
    }

    #[test]
    fn continuous_sample_has_matching_density() {
        let d = Distribution1D::new(&[1.0, 4.0, 0.0, 2.0]);
        for k in 0..100 {
            let u = k as f32 / 100.0;
            let (x, pdf, cell) = d.sample_continuous(u);
            assert!((0.0..1.0).contains(&x));
            assert_eq!(cell, (x * 4.0) as usize);
            assert!((pdf - d.pdf_cell(cell)).abs() < 1e-6);
            assert!(pdf > 0.0);
        }
    }

    #[test]
    fn degenerate_inputs_are_uniform() {
        let d = Distribution1D::new(&[0.0, f32::NAN, -1.0]);
        assert!((d.pmf(0) - 1.0 / 3.0).abs() < 1e-6);
        let t = AliasTable::new(&[0.0, 0.0]);
        assert!((t.pmf(1) - 0.5).abs() < 1e-6);
    }
}
