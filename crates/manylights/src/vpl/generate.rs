//! Instant radiosity's first step (Keller 1997): light particles traced from every emitter
//! along a randomised Halton sequence, leaving a virtual light where they land.
//!
//! A particle starts at an emitter chosen in proportion to its power, with flux
//! Φ / (p_choice · paths). Every non-specular surface it reaches gets a `Surface` light
//! carrying its flux; it continues by sampling the BSDF (importance transport) with Russian
//! roulette. The flux of the virtual lights of bounce k sums, in expectation, to the power
//! that reaches the scene's surfaces for the k-th time.
//!
//! When direct light is to be represented by virtual lights too ([`DirectMode::Vpl`], the
//! form lightcuts needs), the emitters are discretised separately — a share
//! `direct_fraction` of the budget, as points stratified over the emitters by their own
//! Halton sequence (`Emitter` lights, and `Directional` ones for the sky) — so that shadows
//! get many more samples than there are particle paths. A delta emitter (point, spot, sun)
//! is one virtual light with all its power: copies of it would be identical, and a matrix
//! method that clusters them with other lights pays variance for nothing.

use super::{VirtualLight, VirtualLights};
use crate::camera::Camera;
use crate::geometry::LightId;
use crate::light::Light;
use crate::material::TransportMode;
use crate::math::{Rgb, PI};
use crate::sampling::halton::Halton;
use crate::sampling::Distribution1D;
use crate::scene::Scene;
use glam::Vec2;
#[cfg(test)]
use glam::Vec3;

/// How direct illumination reaches gather points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirectMode {
    /// Emitters become virtual lights too (area lights: oriented points; sky/sun:
    /// directional lights). Everything is in one matrix.
    Vpl,
    /// Direct light is computed from the emitters themselves; virtual lights carry indirect
    /// light only.
    Emitters,
}

impl DirectMode {
    pub const ALL: [DirectMode; 2] = [DirectMode::Vpl, DirectMode::Emitters];

    /// The option's value naming it (`vpl`, `emitters`).
    pub fn name(self) -> &'static str {
        match self {
            DirectMode::Vpl => "vpl",
            DirectMode::Emitters => "emitters",
        }
    }

    /// The mode named `name` (see [`DirectMode::name`]).
    pub fn parse(name: &str) -> Option<DirectMode> {
        DirectMode::ALL.into_iter().find(|d| d.name() == name)
    }
}

#[derive(Clone, Debug)]
pub struct GenerateSettings {
    /// Stop starting new particle paths once this many virtual lights exist.
    pub target: usize,
    /// Longest particle path (surface bounces).
    pub max_bounces: u32,
    pub direct: DirectMode,
    /// Rotation of the Halton sequence: independent sets for independent seeds.
    pub seed: u64,
    /// Bounce at which Russian roulette starts.
    pub rr_depth: u32,
    /// Share of `target` spent on discretising the emitters (DirectMode::Vpl).
    pub direct_fraction: f32,
    /// Keep particle lights in proportion to their image contribution (Georgiev &
    /// Slusallek 2010): `target` counts the kept ones.
    pub rejection: Option<super::reject::Rejection>,
}

impl Default for GenerateSettings {
    fn default() -> Self {
        GenerateSettings {
            target: 10_000,
            max_bounces: 7,
            direct: DirectMode::Vpl,
            seed: 1,
            rr_depth: 2,
            direct_fraction: 0.25,
            rejection: None,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct GenerateStats {
    pub paths: u64,
    /// Total emitted power of the scene's emitters (W per channel).
    pub emitted_power: Rgb,
    /// Flux of the emitter virtual lights (equals `emitted_power` in expectation).
    pub direct_flux: Rgb,
    /// Virtual lights per bounce (index 0: emitter lights).
    pub per_bounce: Vec<usize>,
    /// Particle lights considered by VPL rejection (0 without it); `lights − direct` of them
    /// were kept.
    pub candidates: u64,
    pub seconds: f64,
}

/// Traces light particles through `scene` and returns the virtual lights.
pub fn generate(scene: &Scene, camera: &Camera, s: &GenerateSettings) -> VirtualLights {
    let t0 = std::time::Instant::now();
    let lights = &scene.lights;
    let n = lights.len();
    // emitters are chosen by their mean channel power, not luminance: a saturated blue
    // emitter carries most of the scene's blue light but little luminance
    let powers: Vec<f32> = (0..n)
        .map(|i| crate::math::mean(lights.power(LightId(i as u32))).max(0.0))
        .collect();
    // inversion of the CDF, not an alias table: an alias table's bins and a base-2 Halton
    // dimension correlate (every point lands at a bin's start and the alias is never taken)
    let table = Distribution1D::new(&powers);
    let mut out = VirtualLights::default();
    out.stats.emitted_power = (0..n).map(|i| lights.power(LightId(i as u32))).sum();
    if n == 0 || powers.iter().all(|&p| p == 0.0) || s.target == 0 {
        return out;
    }
    let h = Halton::new(s.seed);
    let mut raw: Vec<VirtualLight> = Vec::with_capacity(s.target + 64);
    let mut per_bounce = vec![0usize; s.max_bounces as usize + 1];
    if s.direct == DirectMode::Vpl {
        raw.extend(
            (0..n)
                .filter(|&i| powers[i] > 0.0)
                .filter_map(|i| delta_light(lights.get(LightId(i as u32)), LightId(i as u32))),
        );
        let spread: Vec<f32> = (0..n)
            .map(|i| {
                let id = LightId(i as u32);
                if delta_light(lights.get(id), id).is_some() {
                    0.0
                } else {
                    powers[i]
                }
            })
            .collect();
        if spread.iter().any(|&p| p > 0.0) {
            let spread = Distribution1D::new(&spread);
            let n_direct = ((s.target as f32 * s.direct_fraction) as usize).clamp(1, s.target);
            let hd = Halton::new(s.seed ^ 0xd1ec7);
            let first = raw.len();
            for i in 0..n_direct as u64 {
                if let Some(v) = emitter_light(scene, &spread, &hd, i) {
                    raw.push(v);
                }
            }
            let inv = 1.0 / n_direct as f32;
            for l in &mut raw[first..] {
                for c in &mut l.power {
                    *c *= inv;
                }
            }
        }
        per_bounce[0] = raw.len();
    }
    // particle paths until the target is reached, at least the budget's indirect share
    // whatever the delta emitters took (100,000 downlights are each one light: the target
    // would be reached before a path was traced, and the indirect light lost); their fluxes
    // are normalised by the final path count afterwards
    let first_indirect = raw.len();
    let indirect_share = ((1.0 - s.direct_fraction.clamp(0.0, 1.0)) * s.target as f32) as usize;
    let target = s.target.max(first_indirect + indirect_share);
    let mut paths: u64 = 0;
    let max_paths = (s.target as u64).saturating_mul(64).max(1024);
    let estimator = s
        .rejection
        .as_ref()
        .and_then(|r| super::reject::Estimator::new(scene, camera, r, s.seed));
    if s.max_bounces > 0 {
        if let Some(mut est) = estimator {
            // Φ_v from a pilot set of paths of their own (another rotation of the sequence)
            let hp = Halton::new(s.seed ^ 0x9170_7a11);
            let mut pilot = Vec::new();
            let mut scratch = vec![0usize; per_bounce.len()];
            for i in 0..256 {
                trace_path(scene, &table, &hp, i, s, &mut pilot, &mut scratch);
            }
            est.set_target(&est.contributions(&pilot));
            let mut rng = crate::sampling::Pcg32::new(s.seed, 0x4e7);
            let mut batch = Vec::new();
            let mut ends = Vec::new();
            'paths: while raw.len() < target && paths < max_paths {
                // a batch of paths, their lights estimated in parallel, then kept or not in
                // path order, stopping at the path that reaches the target (every counted
                // path has all its lights decided)
                batch.clear();
                ends.clear();
                let n = ((target - raw.len()) as u64 / 2).clamp(64, 4096);
                for i in paths..(paths + n).min(max_paths) {
                    trace_path(scene, &table, &h, i, s, &mut batch, &mut scratch);
                    ends.push(batch.len());
                }
                let phi = est.contributions(&batch);
                let mut start = 0;
                for &end in &ends {
                    for (l, &f) in batch[start..end].iter().zip(&phi[start..end]) {
                        out.stats.candidates += 1;
                        let p = est.probability(f);
                        if rng.next_f32() < p {
                            let mut l = *l;
                            for c in &mut l.power {
                                *c /= p;
                            }
                            per_bounce[l.depth as usize] += 1;
                            raw.push(l);
                        }
                    }
                    start = end;
                    paths += 1;
                    if raw.len() >= target {
                        break 'paths;
                    }
                }
            }
        } else {
            while raw.len() < target && paths < max_paths {
                trace_path(scene, &table, &h, paths, s, &mut raw, &mut per_bounce);
                paths += 1;
            }
        }
    }
    let inv = 1.0 / paths.max(1) as f32;
    for l in &mut raw[first_indirect..] {
        for c in &mut l.power {
            *c *= inv;
        }
    }
    out.stats.paths = paths;
    out.stats.direct_flux = raw
        .iter()
        .filter(|l| l.depth == 0)
        .map(|l| l.flux(lights))
        .sum();
    out.stats.per_bounce = per_bounce;
    out.lights = raw;
    out.stats.seconds = t0.elapsed().as_secs_f64();
    out
}

/// The one virtual light that stands for a delta emitter or the sun (None for the others).
fn delta_light(light: &Light, id: LightId) -> Option<VirtualLight> {
    Some(match light {
        Light::Point { p, intensity } => VirtualLight::omni(*p, *intensity),
        Light::Spot {
            p,
            frame,
            intensity,
            cos_cutoff,
            beam_width,
            ..
        } => VirtualLight::spot(*p, frame.n, *intensity, *cos_cutoff, beam_width.cos()),
        Light::Directional { dir, irradiance } => VirtualLight::directional(*dir, *irradiance),
        // the sun's disk (a quarter of a degree) as one directional light with its irradiance
        Light::Sun {
            dir,
            one_minus_cos,
            radiance,
        } => VirtualLight::directional(
            -*dir,
            *radiance * crate::light::sun_solid_angle(*one_minus_cos),
        ),
        Light::Profiled {
            p,
            frame,
            scale,
            profile,
        } => VirtualLight::profiled(*p, frame.n, *scale * profile.max(), id),
        _ => return None,
    })
}

/// Point `i` of the emitter discretisation (of the emitters that are not delta lights): a light chosen by power, a point on it, the
/// virtual light standing for it (flux before dividing by the number of points).
fn emitter_light(
    scene: &Scene,
    table: &Distribution1D,
    h: &Halton,
    i: u64,
) -> Option<VirtualLight> {
    let lights = &scene.lights;
    let (li, pmf, _) = table.sample_discrete(h.get(i, 0));
    if pmf <= 0.0 {
        return None;
    }
    let id = LightId(li as u32);
    let e = lights.sample_le(
        id,
        Vec2::new(h.get(i, 1), h.get(i, 2)),
        Vec2::new(h.get(i, 3), h.get(i, 4)),
    )?;
    let flux = e.weight / pmf;
    if !(flux.max_element() > 0.0) || !flux.is_finite() {
        return None;
    }
    Some(match lights.get(id) {
        Light::Triangle { emission, .. } => {
            // intensity along the normal of a point carrying flux Φ of a cosine emitter
            let two = lights.emissions[*emission as usize].two_sided;
            VirtualLight::emitter(e.p, e.n, flux / if two { 2.0 * PI } else { PI }, two)
        }
        Light::Sphere { .. } | Light::Disk { .. } | Light::Cylinder { .. } => {
            VirtualLight::emitter(e.p, e.n, flux / PI, false)
        }
        // (delta emitters are not spread: see `delta_light`)
        Light::Point { .. }
        | Light::Spot { .. }
        | Light::Directional { .. }
        | Light::Sun { .. }
        | Light::Profiled { .. } => return None,
        Light::Envmap(_) | Light::Constant { .. } => {
            let r = lights.scene_radius.max(1e-3);
            VirtualLight::directional(e.dir, flux / (PI * r * r))
        }
    })
}

/// Dimensions of particle path i: 0 light choice, 1–2 position, 3–4 direction, then 4 per
/// bounce (lobe, direction ×2, roulette).
fn trace_path(
    scene: &Scene,
    table: &Distribution1D,
    h: &Halton,
    i: u64,
    s: &GenerateSettings,
    out: &mut Vec<VirtualLight>,
    per_bounce: &mut [usize],
) {
    let lights = &scene.lights;
    let (li, pmf, _) = table.sample_discrete(h.get(i, 0));
    if pmf <= 0.0 {
        return;
    }
    let id = LightId(li as u32);
    let Some(e) = lights.sample_le(
        id,
        Vec2::new(h.get(i, 1), h.get(i, 2)),
        Vec2::new(h.get(i, 3), h.get(i, 4)),
    ) else {
        return;
    };
    // flux of this particle before normalising by the path count
    let flux = e.weight / pmf;
    if !(flux.max_element() > 0.0) || !flux.is_finite() {
        return;
    }
    // the particle travels on
    let mut beta = flux;
    let mut origin = if e.offset > 0.0 {
        e.p + e.n * e.offset * e.n.dot(e.dir).signum()
    } else {
        e.p
    };
    let mut dir = e.dir;
    for bounce in 1..=s.max_bounces {
        let ray = crate::geometry::Ray::new(origin, dir, f32::INFINITY);
        let Some(si) = scene.intersect(&ray) else {
            return;
        };
        let bsdf = scene.bsdf(&si);
        let base = 5 + 4 * (bounce as usize - 1);
        if !bsdf.bsdf.is_delta() {
            out.push(VirtualLight::surface(
                si.p,
                si.sh.n,
                si.wo,
                beta,
                si.material,
                si.uv,
                bounce,
            ));
            per_bounce[bounce as usize] += 1;
        }
        if bounce == s.max_bounces {
            return;
        }
        let Some(bs) = bsdf.sample(
            si.wo,
            h.get(i, base),
            Vec2::new(h.get(i, base + 1), h.get(i, base + 2)),
            TransportMode::Importance,
        ) else {
            return;
        };
        let mut next = beta * bs.weight;
        if bounce >= s.rr_depth {
            // survive with the throughput ratio: keeps particle fluxes roughly equal
            let q = (next.max_element() / beta.max_element()).clamp(0.0, 0.95);
            if h.get(i, base + 3) >= q {
                return;
            }
            next /= q;
        }
        if !(next.max_element() > 0.0) || !next.is_finite() {
            return;
        }
        beta = next;
        origin = si.spawn_origin(bs.wi);
        dir = bs.wi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cbox() -> Scene {
        let root =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cbox/cbox.xml");
        crate::scene::load(&root, &Default::default()).unwrap()
    }

    /// The emitter virtual lights carry exactly the emitters' power (in expectation; with
    /// QMC over the one light, to sampling accuracy).
    #[test]
    fn direct_flux_equals_emitted_power() {
        let s = cbox();
        let v = generate(
            &s,
            &s.camera,
            &GenerateSettings {
                target: 20_000,
                ..Default::default()
            },
        );
        let (a, b) = (v.stats.direct_flux, v.stats.emitted_power);
        assert!(((a - b) / b).abs().max_element() < 1e-3, "{a:?} vs {b:?}");
        assert!(v.stats.per_bounce[1] > 0 && v.stats.per_bounce[2] > 0);
        // every light is finite and has positive flux
        assert!(v
            .lights
            .iter()
            .all(|l| l.power().is_finite() && l.power().min_element() >= 0.0));
    }

    /// A delta emitter (the interior's sun) is one virtual light with all its power; the
    /// direct budget goes to the area light and the sky, and the total flux is kept.
    #[test]
    fn a_delta_emitter_is_one_light_with_its_power() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes/interior/interior.xml");
        let s = crate::scene::load(&root, &Default::default()).unwrap();
        let (sun_dir, sun_e) = (0..s.lights.len())
            .find_map(|i| match s.lights.get(LightId(i as u32)) {
                Light::Directional { dir, irradiance } => Some((*dir, *irradiance)),
                _ => None,
            })
            .expect("the interior has a sun");
        let v = generate(
            &s,
            &s.camera,
            &GenerateSettings {
                target: 20_000,
                ..Default::default()
            },
        );
        let suns: Vec<_> = v
            .lights
            .iter()
            .filter(|l| {
                l.depth == 0
                    && l.kind == super::super::VlKind::Directional
                    && Vec3::from(l.p).dot(sun_dir) > 1.0 - 1e-6
            })
            .collect();
        assert_eq!(suns.len(), 1);
        assert_eq!(suns[0].power(), sun_e);
        // the other direct lights fill the direct share of the budget
        assert_eq!(v.stats.per_bounce[0], 1 + 5_000);
        let (a, b) = (v.stats.direct_flux, v.stats.emitted_power);
        assert!(((a - b) / b).abs().max_element() < 1e-2, "{a:?} vs {b:?}");
    }

    /// A closed box (a cube seen from inside) of a grey diffuse material, and the
    /// material.
    fn closed_box() -> (crate::scene::desc::SceneDesc, crate::geometry::MaterialId) {
        let mut d = crate::scene::desc::SceneDesc {
            spp: 1,
            ..Default::default()
        };
        let m = d.add_material(crate::material::Material::diffuse(Vec3::splat(0.5)));
        let mut room = crate::geometry::shapes::cube();
        room.flip();
        d.shapes.push(crate::scene::desc::ShapeDesc {
            analytic: None,
            mesh: room,
            to_world: crate::math::Transform::IDENTITY,
            material: m,
            emission: None,
            loc: None,
        });
        (d, m)
    }

    /// The flux of the virtual lights of bounce `depth`.
    fn bounce_flux(v: &VirtualLights, depth: u8) -> Rgb {
        v.lights
            .iter()
            .filter(|l| l.depth == depth)
            .map(|l| l.power())
            .sum()
    }

    /// First-bounce lights carry the power the emitters deliver to surfaces: in a closed box
    /// every particle lands, so their flux equals the emitted power.
    #[test]
    fn first_bounce_flux_equals_power_in_a_closed_box() {
        use crate::geometry::shapes;
        use crate::light::AreaEmission;
        use crate::material::Texture;
        use crate::math::Transform;
        use crate::scene::desc::ShapeDesc;
        let (mut d, m) = closed_box();
        let xf = Transform::scale(Vec3::splat(0.3))
            .then(&Transform::rotate(Vec3::X, 90.0))
            .then(&Transform::translate(Vec3::new(0.1, 0.9, 0.0)));
        d.shapes.push(ShapeDesc {
            analytic: None,
            mesh: shapes::rectangle(),
            to_world: xf,
            material: m,
            emission: Some(AreaEmission {
                radiance: Texture::constant(2.0),
                two_sided: false,
            }),
            loc: None,
        });
        let s = crate::scene::build::build(d).unwrap();
        let v = generate(
            &s,
            &s.camera,
            &GenerateSettings {
                target: 40_000,
                direct: DirectMode::Emitters,
                ..Default::default()
            },
        );
        let f1 = bounce_flux(&v, 1);
        let ratio = f1 / v.stats.emitted_power;
        assert!((ratio - Vec3::ONE).abs().max_element() < 1e-3, "{ratio:?}");
        assert_eq!(v.stats.per_bounce[0], 0);
        // the second bounce carries albedo × the first (0.5 here)
        let r2 = bounce_flux(&v, 2) / f1;
        assert!((r2 - Vec3::splat(0.5)).abs().max_element() < 0.02, "{r2:?}");
    }

    /// More delta emitters than the budget (a hall of 100,000 downlights) still leave the
    /// budget's indirect share to particle paths: the first bounce in a closed box carries
    /// the emitted power.
    #[test]
    fn many_delta_emitters_keep_the_indirect_share() {
        use crate::scene::desc::LightDesc;
        let (mut d, _) = closed_box();
        for i in 0..3000 {
            let t = i as f32 / 3000.0;
            d.lights.push(LightDesc::Point {
                position: Vec3::new(
                    0.8 * (t * 40.0).sin(),
                    0.8 * t - 0.4,
                    0.8 * (t * 40.0).cos(),
                ),
                intensity: Vec3::splat(0.01),
            });
        }
        let s = crate::scene::build::build(d).unwrap();
        let v = generate(
            &s,
            &s.camera,
            &GenerateSettings {
                target: 2_000,
                ..Default::default()
            },
        );
        assert_eq!(v.stats.per_bounce[0], 3000, "each point light is one light");
        let indirect = v.lights.len() - 3000;
        assert!(indirect >= 1500, "{indirect} indirect lights");
        let ratio = bounce_flux(&v, 1) / v.stats.emitted_power;
        assert!((ratio - Vec3::ONE).abs().max_element() < 0.02, "{ratio:?}");
    }
}
