//! Sky guides: sampling a light at infinity through the openings that let it in.
//!
//! Indoors the sky reaches a point only through windows and doors, and sampling the whole
//! sky spends most shadow rays on walls. A guide learns, for each region of the scene the
//! camera sees (a cell of a grid, split by the side its surfaces face), which directions
//! escape to the sky: rays from the region's points into every bin of an equal-area grid of
//! directions, weighted by their cosine. It then samples an environment map or a constant sky
//! in proportion to what each bin lets in — escape share × cosine × the sky's radiance there,
//! the radiance followed within the bin on a 4 × 4 finer grid — mixed with the light's own
//! distribution (a fifth of the samples, [`DEFENSIVE`]), so that the estimate stays unbiased
//! and its variance within 1.25× of the light's own wherever the guide is wrong. The openings
//! are found, not drawn: no portal is needed.
//!
//! Regions that see most of the sky ([`OPEN`]) or none of it, and points outside every
//! region, keep the light's own sampling. The sun is not guided: its disk is sampled alone
//! and weighed against the others by multiple importance sampling. The guide is built once
//! per scene (`crate::scene::openings`), from the scene's own camera and a fixed seed,
//! so that every render of the scene — any resolution, seed, thread count or machine — sees
//! the same one.

use super::{Light, LightCtx, LightId, Lights};
use crate::math::{luminance, PI};
use crate::sampling::Pcg32;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// Bins along cos θ (θ from +y) and along φ: equal solid angles, 4π / 512 each (about 9°).
pub const NZ: usize = 16;
pub const NPHI: usize = 32;
pub const BINS: usize = NZ * NPHI;
/// Sub-bins per bin side: the sky's radiance is followed on a grid 4 × finer.
const SUB: usize = 4;
const SUBS: usize = SUB * SUB;
/// Share of a guided light's samples drawn from its own distribution.
pub const DEFENSIVE: f32 = 0.2;
/// A region whose openings let in more than this share of the sky it faces is not guided.
pub const OPEN: f32 = 0.75;
/// Rays per direction bin and region.
pub const TRIALS: usize = 8;
/// Most regions a guide keeps (the grid is coarsened until its regions fit).
pub const MAX_REGIONS: usize = 768;

/// A point the guide learns from: a surface point the camera's paths reach, with its
/// shading normal (zero where the surface transmits: light from both sides matters).
#[derive(Clone, Copy, Debug)]
pub struct GuidePoint {
    pub p: Vec3,
    pub n: Vec3,
}

/// The guide of one light: per region, the cumulative distribution over bins (None where
/// the region keeps the light's own sampling), and per bin the sky's sub-bin distribution.
#[derive(Clone, Debug)]
struct LightGuide {
    id: LightId,
    /// Per bin: cumulative probabilities of its sub-bins (the last is 1).
    sub_cdf: Vec<[f32; SUBS]>,
    /// Per region: `BINS` cumulative probabilities (the last is 1), or empty.
    cdf: Vec<Vec<f32>>,
    /// The whole scene's: the guided regions' distributions weighted by their points
    /// (empty where no region is guided), and the share of the light's own sampling
    /// (the defensive share, and the unguided regions' points).
    scene_cdf: Vec<f32>,
    scene_own: f32,
}

/// Guides for the scene's environment maps and constant skies (see the module notes).
#[derive(Clone, Debug)]
pub struct SkyGuides {
    origin: Vec3,
    inv_cell: f32,
    /// Sorted region keys ([`key`]); a region's index is its position here.
    keys: Vec<u64>,
    lights: Vec<LightGuide>,
    /// Per region: the share of the sky it faces that its openings let in (luminance of
    /// the first guided light), for reports.
    open_share: Vec<f32>,
    /// Per region: the bins through which it may see the sky, one bit each — those where
    /// a ray escaped, those beside them, and those no ray measured (the sky is black
    /// there); the others are taken as closed (see [`SkyGuides::open_bins`]).
    open: Vec<BinSet>,
}

/// A set of direction bins, one bit each.
pub type BinSet = [u64; BINS / 64];

/// The bin of a unit direction towards the sky (see [`BinSet`]).
#[inline]
pub fn bin_index(d: Vec3) -> usize {
    bin_of(d).0
}

/// Sub-bin coordinates of a unit direction: (along cos θ, along φ), within
/// `NZ·SUB × NPHI·SUB`.
#[inline]
fn sub_coords(d: Vec3) -> (usize, usize) {
    let nz = (NZ * SUB) as f32;
    let np = (NPHI * SUB) as f32;
    let z = ((d.y.clamp(-1.0, 1.0) + 1.0) * 0.5 * nz).min(nz - 1.0);
    let phi = d.z.atan2(d.x); // (−π, π]
    let f = ((phi / (2.0 * PI) + 0.5) * np).clamp(0.0, np - 1.0);
    (z as usize, f as usize)
}

/// Bin and sub-bin (within it) of a unit direction.
#[inline]
fn bin_of(d: Vec3) -> (usize, usize) {
    let (z, f) = sub_coords(d);
    ((z / SUB) * NPHI + f / SUB, (z % SUB) * SUB + f % SUB)
}

/// The direction at fractional sub-bin position (`z`, `f`) of the full grid.
#[inline]
fn direction_at(z: f32, f: f32) -> Vec3 {
    let y = (z / (NZ * SUB) as f32 * 2.0 - 1.0).clamp(-1.0, 1.0);
    let phi = (f / (NPHI * SUB) as f32 - 0.5) * 2.0 * PI;
    let r = (1.0 - y * y).max(0.0).sqrt();
    let (s, c) = phi.sin_cos();
    Vec3::new(r * c, y, r * s)
}

/// A direction in sub-bin `sub` of bin `bin`, at `u` within it.
#[inline]
fn direction_in(bin: usize, sub: usize, u: Vec2) -> Vec3 {
    let z = (bin / NPHI * SUB + sub / SUB) as f32 + u.x;
    let f = (bin % NPHI * SUB + sub % SUB) as f32 + u.y;
    direction_at(z, f)
}

/// Solid angle of one sub-bin.
const SUB_SOLID_ANGLE: f32 = 4.0 * PI / (BINS * SUBS) as f32;

/// Region key of a point: its grid cell and the side its normal faces (six axis
/// directions; a seventh for points without one).
#[inline]
fn key(origin: Vec3, inv_cell: f32, p: Vec3, n: Vec3) -> Option<u64> {
    let c = ((p - origin) * inv_cell).floor();
    if !c.is_finite() || c.abs().max_element() >= (1 << 20) as f32 {
        return None;
    }
    let a = n.abs();
    let side = if n == Vec3::ZERO {
        6
    } else if a.x >= a.y && a.x >= a.z {
        (n.x < 0.0) as u64
    } else if a.y >= a.z {
        2 + (n.y < 0.0) as u64
    } else {
        4 + (n.z < 0.0) as u64
    };
    let b = |v: f32| (v as i64 + (1 << 20)) as u64;
    Some((b(c.x) << 43) | (b(c.y) << 22) | (b(c.z) << 1) | (side << 61))
}

/// A region's escape weights spread to the bins around them: an opening's edge, seen from
/// some of the region's points only, is often missed by its few rays per bin, and a
/// direction the guide leaves out is sampled by the defensive share alone (at five times
/// the unguided weight). Each bin gets at least [`SPREAD`] of its largest neighbour's.
fn dilate(w: &[f32]) -> Vec<f32> {
    (0..BINS)
        .map(|b| {
            let (z, f) = ((b / NPHI) as i64, (b % NPHI) as i64);
            let mut m = 0.0f32;
            for dz in -1..=1 {
                for df in -1..=1 {
                    let zz = z + dz;
                    if (dz, df) == (0, 0) || !(0..NZ as i64).contains(&zz) {
                        continue;
                    }
                    let ff = (f + df).rem_euclid(NPHI as i64);
                    m = m.max(w[(zz * NPHI as i64 + ff) as usize]);
                }
            }
            w[b].max(SPREAD * m)
        })
        .collect()
}

/// Share of its largest neighbour's weight a bin keeps (see [`dilate`]).
pub const SPREAD: f32 = 0.5;

/// Index of the first entry of the cumulative `cdf` above `u` (clamped to its length).
#[inline]
fn find(cdf: &[f32], u: f32) -> usize {
    cdf.partition_point(|&c| c <= u).min(cdf.len() - 1)
}

impl SkyGuides {
    /// Learns the guides of `lights`' environment maps and constant skies from `points`;
    /// `escapes(i, d)` tells whether a ray from point `i` in direction `d` leaves the scene
    /// (what a shadow ray towards the sky would find). None where no such light emits or
    /// no point sees the sky through an opening.
    pub fn build(
        points: &[GuidePoint],
        lights: &Lights,
        escapes: impl Fn(usize, Vec3) -> bool + Sync,
    ) -> Option<SkyGuides> {
        let guided: Vec<LightId> = lights
            .infinite
            .iter()
            .copied()
            .filter(|&id| {
                matches!(lights.get(id), Light::Envmap(_) | Light::Constant { .. })
                    && lights.power(id).max_element() > 0.0
            })
            .collect();
        if guided.is_empty() || points.is_empty() {
            return None;
        }
        // the sky's luminance at each sub-bin's centre, per guided light
        let sky: Vec<Vec<f32>> = guided
            .iter()
            .map(|&id| {
                (0..BINS * SUBS)
                    .map(|i| {
                        let (bin, sub) = (i / SUBS, i % SUBS);
                        let d = direction_in(bin, sub, Vec2::splat(0.5));
                        luminance(lights.le_infinite(id, d)).max(0.0)
                    })
                    .collect()
            })
            .collect();
        let lit_bin: Vec<bool> = (0..BINS)
            .map(|b| {
                sky.iter()
                    .any(|s| s[b * SUBS..(b + 1) * SUBS].iter().any(|&v| v > 0.0))
            })
            .collect();

        // the grid: coarsened until the regions fit
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for q in points.iter().filter(|q| q.p.is_finite()) {
            lo = lo.min(q.p);
            hi = hi.max(q.p);
        }
        let extent = (hi - lo).max_element();
        if !(extent.is_finite() && extent > 0.0) {
            return None;
        }
        let origin = lo - Vec3::splat(extent * 1e-3);
        let mut cells = 32.0f32;
        let (inv_cell, keys) = loop {
            let inv_cell = cells / (extent * 1.002);
            let mut keys: Vec<u64> = points
                .iter()
                .filter_map(|q| key(origin, inv_cell, q.p, q.n))
                .collect();
            keys.sort_unstable();
            keys.dedup();
            if keys.len() <= MAX_REGIONS || cells <= 1.0 {
                break (inv_cell, keys);
            }
            cells = (cells * 0.8).max(1.0);
        };
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); keys.len()];
        for (i, q) in points.iter().enumerate() {
            if let Some(k) = key(origin, inv_cell, q.p, q.n) {
                if let Ok(r) = keys.binary_search(&k) {
                    members[r].push(i as u32);
                }
            }
        }

        // per region and bin: mean cosine of rays that escape, and of all rays
        let stats: Vec<(Vec<f32>, Vec<f32>)> = members
            .par_iter()
            .zip(keys.par_iter())
            .map(|(m, &k)| {
                let mut rng = Pcg32::new(k, 0x5b1e);
                let mut seen = vec![0.0f32; BINS];
                let mut faced = vec![0.0f32; BINS];
                for t in 0..TRIALS * BINS {
                    let b = t % BINS;
                    let i = m[(rng.next_u32() as usize) % m.len()] as usize;
                    let sub = (rng.next_u32() as usize) % SUBS;
                    let d = direction_in(b, sub, Vec2::new(rng.next_f32(), rng.next_f32()));
                    if !lit_bin[b] {
                        continue;
                    }
                    let n = points[i].n;
                    let cos = if n == Vec3::ZERO { 1.0 } else { n.dot(d) };
                    if cos <= 0.0 {
                        continue;
                    }
                    faced[b] += cos;
                    if escapes(i, d) {
                        seen[b] += cos;
                    }
                }
                (seen, faced)
            })
            .collect();

        let lights_out: Vec<LightGuide> = guided
            .iter()
            .zip(&sky)
            .map(|(&id, s)| {
                let mass: Vec<f32> = (0..BINS)
                    .map(|b| s[b * SUBS..(b + 1) * SUBS].iter().sum())
                    .collect();
                let sub_cdf = (0..BINS)
                    .map(|b| {
                        let mut c = [0.0f32; SUBS];
                        let mut acc = 0.0;
                        for (j, cj) in c.iter_mut().enumerate() {
                            acc += if mass[b] > 0.0 { s[b * SUBS + j] } else { 1.0 };
                            *cj = acc;
                        }
                        let total = acc;
                        c.iter_mut().for_each(|v| *v /= total);
                        c[SUBS - 1] = 1.0;
                        c
                    })
                    .collect();
                let cdf: Vec<Vec<f32>> = stats
                    .iter()
                    .map(|(seen, faced)| {
                        let seen = dilate(seen);
                        let w: Vec<f32> = (0..BINS).map(|b| seen[b] * mass[b]).collect();
                        let lit: f32 = w.iter().sum();
                        let facing: f32 = (0..BINS).map(|b| faced[b] * mass[b]).sum();
                        if !(lit > 0.0) || lit >= OPEN * facing {
                            return Vec::new();
                        }
                        let mut acc = 0.0;
                        let mut c: Vec<f32> = w
                            .iter()
                            .map(|v| {
                                acc += v;
                                acc / lit
                            })
                            .collect();
                        c[BINS - 1] = 1.0;
                        c
                    })
                    .collect();
                // the scene's: each region by its points
                let (mut guided_pts, mut all_pts) = (0.0f64, 0.0f64);
                let mut agg = vec![0.0f64; BINS];
                for (c, m) in cdf.iter().zip(&members) {
                    let k = m.len() as f64;
                    all_pts += k;
                    if c.is_empty() {
                        continue;
                    }
                    guided_pts += k;
                    let mut prev = 0.0;
                    for (a, &v) in agg.iter_mut().zip(c.iter()) {
                        *a += k * (v - prev) as f64;
                        prev = v;
                    }
                }
                let scene_cdf = if guided_pts > 0.0 {
                    let mut acc = 0.0;
                    let mut c: Vec<f32> = agg
                        .iter()
                        .map(|v| {
                            acc += v / guided_pts;
                            acc as f32
                        })
                        .collect();
                    c[BINS - 1] = 1.0;
                    c
                } else {
                    Vec::new()
                };
                let unguided = 1.0 - (guided_pts / all_pts.max(1.0)) as f32;
                let scene_own = DEFENSIVE + (1.0 - DEFENSIVE) * unguided;
                LightGuide {
                    id,
                    sub_cdf,
                    cdf,
                    scene_cdf,
                    scene_own,
                }
            })
            .collect();
        let open_share = match sky.first() {
            None => vec![0.0; keys.len()],
            Some(s) => stats
                .iter()
                .map(|(seen, faced)| {
                    let m = |v: &Vec<f32>| -> f32 {
                        (0..BINS)
                            .map(|b| v[b] * s[b * SUBS..(b + 1) * SUBS].iter().sum::<f32>())
                            .sum()
                    };
                    let f = m(faced);
                    if f > 0.0 {
                        m(seen) / f
                    } else {
                        0.0
                    }
                })
                .collect(),
        };
        let open = stats
            .iter()
            .map(|(seen, _)| {
                let d = dilate(seen);
                let mut set: BinSet = [0; BINS / 64];
                for b in 0..BINS {
                    if d[b] > 0.0 || !lit_bin[b] {
                        set[b / 64] |= 1 << (b % 64);
                    }
                }
                set
            })
            .collect();
        Some(SkyGuides {
            origin,
            inv_cell,
            keys,
            lights: lights_out,
            open_share,
            open,
        })
    }

    /// Regions learnt and how many of them are guided (for the first guided light).
    pub fn regions(&self) -> (usize, usize) {
        let guided = self
            .lights
            .first()
            .map_or(0, |g| g.cdf.iter().filter(|c| !c.is_empty()).count());
        (self.keys.len(), guided)
    }

    /// Per region, the share of the sky it faces that its openings let in.
    pub fn open_shares(&self) -> &[f32] {
        &self.open_share
    }

    /// The region `ctx` lies in, if any.
    #[inline]
    fn region(&self, ctx: &LightCtx) -> Option<usize> {
        let k = key(self.origin, self.inv_cell, ctx.p, ctx.n)?;
        self.keys.binary_search(&k).ok()
    }

    /// The bins through which the region of `ctx` may see the sky, where it lies in a
    /// region: a directional light whose bin is not among them is taken as blocked there
    /// (an estimate from the region's rays, not a bound).
    #[inline]
    pub fn open_bins(&self, ctx: &LightCtx) -> Option<&BinSet> {
        Some(&self.open[self.region(ctx)?])
    }

    /// The guide of light `id` at `ctx`: its cumulative distribution over bins, where
    /// `ctx` lies in a guided region.
    #[inline]
    fn at(&self, id: LightId, ctx: &LightCtx) -> Option<(&LightGuide, &[f32])> {
        let g = self.lights.iter().find(|g| g.id == id)?;
        let c = &g.cdf[self.region(ctx)?];
        (!c.is_empty()).then_some((g, c.as_slice()))
    }

    /// Samples light `id` at `ctx` with the guide, where it has one there: the direction
    /// and the mixture's density, given the light's own sampling (`own`: direction from
    /// `u`) and density (`own_pdf`). None: not guided at `ctx` (sample the light alone).
    #[inline]
    pub fn sample(
        &self,
        id: LightId,
        ctx: &LightCtx,
        u: Vec2,
        own: impl FnOnce(Vec2) -> Option<Vec3>,
        own_pdf: impl Fn(Vec3) -> f32,
    ) -> Option<Option<(Vec3, f32)>> {
        let (g, cdf) = self.at(id, ctx)?;
        Some(mixture_sample(g, cdf, DEFENSIVE, u, own, own_pdf))
    }

    /// The mixture's density for light `id` at `ctx` towards `wi`, given the light's own
    /// density there; None where `ctx` is not guided.
    #[inline]
    pub fn pdf(&self, id: LightId, ctx: &LightCtx, wi: Vec3, own_pdf: f32) -> Option<f32> {
        let (g, cdf) = self.at(id, ctx)?;
        Some(DEFENSIVE * own_pdf + (1.0 - DEFENSIVE) * density(g, cdf, wi))
    }

    /// Samples the direction light `id` sends its particles and virtual lights from, for
    /// the whole scene: where its guided regions see it, in proportion to their points,
    /// mixed with its own sampling for the unguided ones' share and the defensive fifth.
    /// The direction towards the light and its density; None: not guided.
    #[inline]
    pub fn sample_scene(
        &self,
        id: LightId,
        u: Vec2,
        own: impl FnOnce(Vec2) -> Option<Vec3>,
        own_pdf: impl Fn(Vec3) -> f32,
    ) -> Option<Option<(Vec3, f32)>> {
        let g = self.lights.iter().find(|g| g.id == id)?;
        if g.scene_cdf.is_empty() {
            return None;
        }
        Some(mixture_sample(
            g,
            &g.scene_cdf,
            g.scene_own,
            u,
            own,
            own_pdf,
        ))
    }
}

/// Guided density of a direction (the guide's part alone) under the bins' cumulative
/// distribution `cdf`.
#[inline]
fn density(g: &LightGuide, cdf: &[f32], d: Vec3) -> f32 {
    let (b, s) = bin_of(d);
    let pb = cdf[b] - if b > 0 { cdf[b - 1] } else { 0.0 };
    let sc = &g.sub_cdf[b];
    let ps = sc[s] - if s > 0 { sc[s - 1] } else { 0.0 };
    pb * ps / SUB_SOLID_ANGLE
}

/// One sample of the mixture of the light's own sampling (share `own_share`) and the
/// bins' distribution `cdf`, with the mixture's density.
#[inline]
fn mixture_sample(
    g: &LightGuide,
    cdf: &[f32],
    own_share: f32,
    u: Vec2,
    own: impl FnOnce(Vec2) -> Option<Vec3>,
    own_pdf: impl Fn(Vec3) -> f32,
) -> Option<(Vec3, f32)> {
    let wi = if u.x < own_share {
        own(Vec2::new(u.x / own_share, u.y))
    } else {
        let v = ((u.x - own_share) / (1.0 - own_share)).min(1.0 - f32::EPSILON);
        let b = find(cdf, v);
        let c0 = if b > 0 { cdf[b - 1] } else { 0.0 };
        let v = ((v - c0) / (cdf[b] - c0)).clamp(0.0, 1.0 - f32::EPSILON);
        let sc = &g.sub_cdf[b];
        let s = find(sc, v);
        let s0 = if s > 0 { sc[s - 1] } else { 0.0 };
        let v = ((v - s0) / (sc[s] - s0)).clamp(0.0, 1.0 - f32::EPSILON);
        Some(direction_in(b, s, Vec2::new(v, u.y)))
    }?;
    let pdf = own_share * own_pdf(wi) + (1.0 - own_share) * density(g, cdf, wi);
    Some((wi, pdf))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_the_sphere_and_invert() {
        let mut rng = Pcg32::new(1, 2);
        for _ in 0..10_000 {
            let d = crate::sampling::warp::square_to_uniform_sphere(Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            ));
            let (b, s) = bin_of(d);
            assert!(b < BINS && s < SUBS);
            // a direction drawn in that sub-bin falls back into it
            let e = direction_in(
                b,
                s,
                Vec2::new(rng.next_f32(), rng.next_f32()) * 0.98 + 0.01,
            );
            assert_eq!(bin_of(e), (b, s), "{d} {e}");
        }
    }
}
