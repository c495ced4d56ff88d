//! Pearson chi-square goodness-of-fit harness for sampling routines (after Mitsuba's `chi2`
//! module): samples are histogrammed over a discretised domain, the claimed density is
//! integrated over the same cells, and cells with small expected counts are pooled.
//!
//! Used by the tests of every BSDF, every emitter and every discrete light sampler.

use glam::Vec3;

/// Regularised lower incomplete gamma function P(a, x) (Numerical Recipes `gammp`).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < a + 1.0 {
        // series
        let mut ap = a;
        let mut sum = 1.0 / a;
        let mut del = sum;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        sum * (-x + a * x.ln() - ln_gamma(a)).exp()
    } else {
        // continued fraction for Q, P = 1 - Q
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        1.0 - (-x + a * x.ln() - ln_gamma(a)).exp() * h
    }
}

/// Lanczos approximation of ln Γ(x).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 6] = [
        76.18009172947146,
        -86.50532032941677,
        24.01409824083091,
        -1.231739572450155,
        0.1208650973866179e-2,
        -0.5395239384953e-5,
    ];
    let mut y = x;
    let tmp = x + 5.5;
    let tmp = tmp - (x + 0.5) * tmp.ln();
    let mut ser = 1.000000000190015;
    for g in G {
        y += 1.0;
        ser += g / y;
    }
    -tmp + (2.5066282746310005 * ser / x).ln()
}

/// p-value of a chi-square statistic with `dof` degrees of freedom.
pub fn chi2_p_value(stat: f64, dof: usize) -> f64 {
    if dof == 0 {
        return 1.0;
    }
    1.0 - gamma_p(dof as f64 / 2.0, stat / 2.0)
}

/// Chi-square statistic over (observed, expected) cells, pooling cells with expected < 5.
/// Returns (statistic, degrees of freedom).
pub fn chi2_statistic(observed: &[f64], expected: &[f64]) -> (f64, usize) {
    let mut idx: Vec<usize> = (0..observed.len()).collect();
    idx.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let total_obs: f64 = observed.iter().sum();
    let mut stat = 0.0;
    let mut dof = 0usize;
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    // the last pooled group emitted, so that a final remainder can be folded into it
    let mut last_pool: Option<(f64, f64)> = None;
    for &i in &idx {
        let (o, e) = (observed[i], expected[i]);
        if e < 1e-6 * total_obs.max(1.0) / observed.len() as f64 && o == 0.0 {
            continue;
        }
        // Cells with little expectation are pooled. Samples where the pdf claims (almost)
        // nothing land in the pool too: a few are integration error at sharp edges; many make
        // the pooled cell's statistic explode.
        if e < 5.0 {
            pool_o += o;
            pool_e += e;
            if pool_e >= 5.0 {
                stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
                dof += 1;
                last_pool = Some((pool_o, pool_e));
                pool_o = 0.0;
                pool_e = 0.0;
            }
            continue;
        }
        stat += (o - e) * (o - e) / e;
        dof += 1;
    }
    if pool_e > 0.0 || pool_o > 0.0 {
        match last_pool {
            Some((lo, le)) => {
                stat -= (lo - le) * (lo - le) / le;
                let (mo, me) = (lo + pool_o, le + pool_e);
                stat += (mo - me) * (mo - me) / me;
            }
            None => {
                stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e.max(1.0);
                dof += 1;
            }
        }
    }
    (stat, dof.saturating_sub(1))
}

/// Chi-square test of a discrete sampler against its pmf; returns the p-value.
pub fn chi2_discrete(
    n_bins: usize,
    n_samples: usize,
    mut sample: impl FnMut(usize) -> usize,
    pmf: impl Fn(usize) -> f64,
) -> f64 {
    let mut obs = vec![0.0f64; n_bins];
    for k in 0..n_samples {
        let i = sample(k);
        assert!(i < n_bins, "sampled index {i} out of range");
        obs[i] += 1.0;
    }
    let exp: Vec<f64> = (0..n_bins).map(|i| pmf(i) * n_samples as f64).collect();
    let (s, dof) = chi2_statistic(&obs, &exp);
    chi2_p_value(s, dof)
}

/// Result of a spherical chi-square test.
#[derive(Debug)]
pub struct SphereChi2 {
    pub p_value: f64,
    pub statistic: f64,
    pub dof: usize,
    /// Integral of the pdf over the sphere (≤ 1; < 1 when some samples fail).
    pub pdf_integral: f64,
    /// Fraction of samples that returned a direction.
    pub success_fraction: f64,
}

/// Chi-square test of a direction sampler against its solid-angle density over the sphere.
///
/// The sphere is cut into `res_z × 2·res_z` equal-area cells (z × φ); the pdf is integrated
/// over each cell on a `sub × sub` grid. `sample(k)` returns `None` for a failed sample.
pub fn chi2_sphere(
    res_z: usize,
    n_samples: usize,
    mut sample: impl FnMut(usize) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64 + Sync,
) -> SphereChi2 {
    let res_phi = 2 * res_z;
    let cells = res_z * res_phi;
    let cell_of = |d: Vec3| -> usize {
        let z = d.z.clamp(-1.0, 1.0);
        let iz = (((z + 1.0) * 0.5 * res_z as f32) as usize).min(res_z - 1);
        let mut phi = d.y.atan2(d.x);
        if phi < 0.0 {
            phi += 2.0 * std::f32::consts::PI;
        }
        let ip = ((phi / (2.0 * std::f32::consts::PI) * res_phi as f32) as usize).min(res_phi - 1);
        iz * res_phi + ip
    };
    let mut obs = vec![0.0f64; cells];
    let mut ok = 0usize;
    for k in 0..n_samples {
        if let Some(d) = sample(k) {
            if d.is_finite() && (d.length() - 1.0).abs() < 1e-3 {
                obs[cell_of(d)] += 1.0;
                ok += 1;
            }
        }
    }
    let dz = 2.0 / res_z as f64;
    let dphi = 2.0 * std::f64::consts::PI / res_phi as f64;
    use rayon::prelude::*;
    let integrals: Vec<f64> = (0..cells)
        .into_par_iter()
        .map(|c| {
            let (iz, ip) = (c / res_phi, c % res_phi);
            let z0 = -1.0 + iz as f64 * dz;
            let p0 = ip as f64 * dphi;
            integrate_cell(&pdf, z0, z0 + dz, p0, p0 + dphi, 0)
        })
        .collect();
    let pdf_integral: f64 = integrals.iter().sum();
    let exp: Vec<f64> = integrals.iter().map(|i| i * n_samples as f64).collect();
    let (statistic, dof) = chi2_statistic(&obs, &exp);
    SphereChi2 {
        p_value: chi2_p_value(statistic, dof),
        statistic,
        dof,
        pdf_integral,
        success_fraction: ok as f64 / n_samples as f64,
    }
}

/// Midpoint rule on an n×n grid over a (z, φ) rectangle of the sphere.
fn midpoint(pdf: &impl Fn(Vec3) -> f64, z0: f64, z1: f64, p0: f64, p1: f64, n: usize) -> f64 {
    let mut acc = 0.0;
    for a in 0..n {
        for b in 0..n {
            let z = z0 + (z1 - z0) * (a as f64 + 0.5) / n as f64;
            let phi = p0 + (p1 - p0) * (b as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let d = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
            let p = pdf(d);
            if p.is_finite() {
                acc += p;
            }
        }
    }
    acc * (z1 - z0) * (p1 - p0) / (n * n) as f64
}

/// Adaptive integration: refine a rectangle into four while a 5×5 and an 11×11 midpoint
/// rule disagree (sharp lobes and edges would otherwise be under-resolved). The grids share
/// no points, so a discontinuity cannot fool both the same way; every cell is split at
/// least twice.
fn integrate_cell(
    pdf: &impl Fn(Vec3) -> f64,
    z0: f64,
    z1: f64,
    p0: f64,
    p1: f64,
    depth: u32,
) -> f64 {
    let coarse = midpoint(pdf, z0, z1, p0, p1, 5);
    let fine = midpoint(pdf, z0, z1, p0, p1, 11);
    if depth >= 7 || (depth >= 2 && (fine - coarse).abs() <= 1e-4 * fine.abs() + 1e-12) {
        return fine;
    }
    let (zm, pm) = (0.5 * (z0 + z1), 0.5 * (p0 + p1));
    integrate_cell(pdf, z0, zm, p0, pm, depth + 1)
        + integrate_cell(pdf, zm, z1, p0, pm, depth + 1)
        + integrate_cell(pdf, z0, zm, pm, p1, depth + 1)
        + integrate_cell(pdf, zm, z1, pm, p1, depth + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Pcg32;
    use crate::sampling::warp;

    #[test]
    fn gamma_matches_known_values() {
        // chi2 with 2 dof: CDF = 1 - exp(-x/2)
        for x in [0.5f64, 2.0, 7.0] {
            let p = 1.0 - chi2_p_value(x, 2);
            assert!((p - (1.0 - (-x / 2.0).exp())).abs() < 1e-9);
        }
        // 95th percentile of chi2(10) is 18.307
        assert!((chi2_p_value(18.307, 10) - 0.05).abs() < 1e-3);
    }

    #[test]
    fn warps_pass_and_wrong_pdfs_fail() {
        let mut rng = Pcg32::new(5, 6);
        let n = 200_000;
        let r = chi2_sphere(
            12,
            n,
            |_| {
                Some(warp::square_to_cosine_hemisphere(glam::Vec2::new(
                    rng.next_f32(),
                    rng.next_f32(),
                )))
            },
            |d| warp::cosine_hemisphere_pdf(d) as f64,
        );
        assert!(r.p_value > 1e-3, "{r:?}");
        assert!((r.pdf_integral - 1.0).abs() < 1e-3);
        let r = chi2_sphere(
            12,
            n,
            |_| {
                Some(warp::square_to_uniform_sphere(glam::Vec2::new(
                    rng.next_f32(),
                    rng.next_f32(),
                )))
            },
            |_| warp::uniform_sphere_pdf() as f64,
        );
        assert!(r.p_value > 1e-3, "{r:?}");
        let r = chi2_sphere(
            12,
            n,
            |_| {
                Some(warp::square_to_uniform_cone(
                    glam::Vec2::new(rng.next_f32(), rng.next_f32()),
                    0.3,
                ))
            },
            |d| {
                if d.z >= 0.3 {
                    warp::uniform_cone_pdf(0.3) as f64
                } else {
                    0.0
                }
            },
        );
        assert!(r.p_value > 1e-3, "{r:?}");
        // cosine samples against a uniform-hemisphere pdf must be rejected
        let r = chi2_sphere(
            12,
            n,
            |_| {
                Some(warp::square_to_cosine_hemisphere(glam::Vec2::new(
                    rng.next_f32(),
                    rng.next_f32(),
                )))
            },
            |d| {
                if d.z > 0.0 {
                    warp::uniform_hemisphere_pdf() as f64
                } else {
                    0.0
                }
            },
        );
        assert!(r.p_value < 1e-6, "{r:?}");
    }
}
