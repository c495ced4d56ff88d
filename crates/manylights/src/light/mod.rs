//! Emitters. Every light can be sampled from a reference point (`sample_li` with `pdf_li`
//! beside it), evaluated when a ray finds it (`le`), sampled as a source of light particles
//! (`sample_le`, for virtual light generation), and summarised for light selection (`power`,
//! `bounds`).
//!
//! | light | Mitsuba plugin | parameters (units) |
//! |---|---|---|
//! | `Triangle` | `area` on any shape | radiance (W m⁻² sr⁻¹, texture); one triangle per light |
//! | `Sphere` | `area` on a `sphere` | uniform radiance; the whole sphere one light, sampled by the cone it subtends |
//! | `Disk` | `area` on a `disk` | uniform radiance; the whole disk one light, sampled by area |
//! | `Cylinder` | `area` on a `cylinder` | uniform radiance; the whole cylinder one light, its sides facing the point sampled by area |
//! | `Point` | `point` | intensity (W sr⁻¹), position |
//! | `Spot` | `spot` | intensity, cutoff_angle, beam_width (degrees), to_world |
//! | `Directional` | `directional` | irradiance (W m⁻²), direction |
//! | `Envmap` | `envmap` | filename (lat-long EXR/HDR), scale, to_world |
//! | `Envmap` + `Sun` | `sunsky` | the sky rasterised, the sun a disk ([`sunsky`]) |
//! | `Constant` | `constant` | radiance |
//! | `Profiled` | (pbrt-v4 `goniometric`, `projection`; IES files, [`crate::scene::ies`]) | scale (W/sr), an intensity image ([`Profile`]), frame |

pub mod cylinder;
pub mod disk;
pub mod envmap;
pub mod guide;
pub mod profile;
pub mod sampler;
pub mod sphere;
pub mod sunsky;

pub use envmap::Envmap;
pub use profile::Profile;
pub use sampler::{LightBounds, LightSampler};

use crate::geometry::{offset_point, LightId, SurfaceInteraction};
use crate::material::Texture;
use crate::math::{Bounds3, Frame, Rgb, PI};
use crate::sampling::warp;
use glam::{Vec2, Vec3, Vec3A};

/// Emission of a diffuse area light, shared by the triangles of one emitting shape.
#[derive(Clone, Debug)]
pub struct AreaEmission {
    pub radiance: Texture,
    /// Emits from both faces (pbrt `twosided`; glTF double-sided emissive meshes).
    pub two_sided: bool,
}

/// Where light arrives: the shading point and its normal (zero in media / for no normal).
#[derive(Clone, Copy, Debug)]
pub struct LightCtx {
    pub p: Vec3,
    pub n: Vec3,
}

impl LightCtx {
    /// The context at a surface point with shading normal `n`, unless its BSDF transmits
    /// (then light from both sides matters and the normal gives no bound).
    #[inline]
    pub fn at_surface(p: Vec3, n: Vec3, transmits: bool) -> LightCtx {
        LightCtx {
            p,
            n: if transmits { Vec3::ZERO } else { n },
        }
    }
}

/// A sampled connection from a reference point to a light.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the reference point towards the light.
    pub wi: Vec3,
    /// Point on the light (pushed off its surface), or far away for infinite lights.
    pub p: Vec3,
    pub dist: f32,
    /// Radiance (or intensity / d², irradiance) arriving along `wi`.
    pub li: Rgb,
    /// Solid-angle density (1 for delta lights).
    pub pdf: f32,
    pub delta: bool,
}

/// A sampled light particle leaving an emitter.
#[derive(Clone, Copy, Debug)]
pub struct EmissionSample {
    pub p: Vec3,
    pub dir: Vec3,
    /// Surface normal at `p` (zero for points and infinite lights).
    pub n: Vec3,
    /// Flux weight: Le·cos / (pdf_pos·pdf_dir) (W).
    pub weight: Rgb,
    /// Offset of `p` along `n` for spawning rays.
    pub offset: f32,
}

#[derive(Clone, Debug)]
pub enum Light {
    Triangle {
        v: [Vec3; 3],
        uv: [Vec2; 3],
        /// Unit geometric normal (the emitting side unless two-sided).
        n: Vec3,
        area: f32,
        emission: u32,
    },
    /// A sphere emitting outwards with uniform radiance (`emission`'s constant): one light,
    /// sampled by solid angle from outside (pbrt-v4's cone sampling) and by area from
    /// inside. Rays find it as its tessellation (48 rings: its silhouette within 0.1% of
    /// the sphere's), whose every triangle answers with this light.
    Sphere {
        center: Vec3,
        radius: f32,
        emission: u32,
    },
    /// A disk emitting to the side of a × b with uniform radiance: one light, the polygon
    /// of its tessellation ([`disk`]) sampled by area.
    Disk {
        center: Vec3,
        a: Vec3,
        b: Vec3,
        emission: u32,
    },
    /// A cylinder emitting outwards with uniform radiance: one light, the prism of its
    /// tessellation ([`cylinder`]) sampled by area on the sides facing the point.
    Cylinder {
        cyl: cylinder::Cylinder,
        emission: u32,
    },
    Point {
        p: Vec3,
        intensity: Rgb,
    },
    Spot {
        p: Vec3,
        frame: Frame,
        intensity: Rgb,
        cos_cutoff: f32,
        cutoff: f32,
        beam_width: f32,
    },
    Directional {
        /// Direction light travels in.
        dir: Vec3,
        irradiance: Rgb,
    },
    Envmap(Box<Envmap>),
    /// A distant disk of uniform radiance seen within 1 − cos θ ≤ `one_minus_cos` of `dir`
    /// (the sun of a [`sunsky::SunSky`]): sampled uniformly over its cone.
    Sun {
        /// Unit direction towards the sun.
        dir: Vec3,
        one_minus_cos: f32,
        radiance: Rgb,
    },
    Constant {
        radiance: Rgb,
    },
    /// A point light whose intensity towards ω is `scale` × the profile at ω in `frame`.
    Profiled {
        p: Vec3,
        frame: Frame,
        scale: Rgb,
        profile: std::sync::Arc<Profile>,
    },
}

/// Everything the integrators need to know about emitters.
#[derive(Clone, Debug, Default)]
pub struct Lights {
    pub lights: Vec<Light>,
    pub emissions: Vec<AreaEmission>,
    /// Each triangle light's mean radiance over its own part of a textured emission (its uv
    /// footprint, [`triangle_mean`]), by light id: a triangle that is black in an emissive
    /// texture has no power, so that it is never sampled. Empty when no emission is
    /// textured (a triangle's power is then its emission's).
    pub triangle_means: Vec<Rgb>,
    /// Lights at infinity (environment, sky, sun), which rays that escape see.
    pub infinite: Vec<LightId>,
    pub sampler: LightSampler,
    /// Scene bounding sphere, for directional emission and infinite-light powers.
    pub scene_center: Vec3,
    pub scene_radius: f32,
    /// Where the sky comes in through openings: guides for sampling it (see [`guide`]),
    /// built once per scene by `crate::scene::openings`; unset or None: not guided.
    pub guide: std::sync::OnceLock<Option<std::sync::Arc<guide::SkyGuides>>>,
}

/// The mean of `radiance` over the triangle with texture coordinates `uv`: 64 points,
/// stratified over its area (a texture feature smaller than an eighth of the triangle may
/// be missed; the triangle then has less power than it emits, which costs noise only, as
/// its emission is still found by the paths that hit it).
pub fn triangle_mean(radiance: &crate::material::Texture, uv: [glam::Vec2; 3]) -> Rgb {
    const N: usize = 8;
    let mut sum = Vec3::ZERO;
    for i in 0..N {
        for j in 0..N {
            let (a, b) = ((i as f32 + 0.5) / N as f32, (j as f32 + 0.5) / N as f32);
            let r = a.sqrt();
            let (b1, b2) = (r * (1.0 - b), r * b);
            let p = uv[0] * (1.0 - b1 - b2) + uv[1] * b1 + uv[2] * b2;
            sum += radiance.eval(p).max(Vec3::ZERO);
        }
    }
    sum / (N * N) as f32
}

impl Light {
    pub fn is_infinite(&self) -> bool {
        matches!(
            self,
            Light::Directional { .. }
                | Light::Envmap(_)
                | Light::Sun { .. }
                | Light::Constant { .. }
        )
    }

    pub fn is_delta(&self) -> bool {
        matches!(
            self,
            Light::Point { .. }
                | Light::Spot { .. }
                | Light::Directional { .. }
                | Light::Profiled { .. }
        )
    }

    pub fn type_name(&self) -> &'static str {
        match self {
            Light::Triangle { .. }
            | Light::Sphere { .. }
            | Light::Disk { .. }
            | Light::Cylinder { .. } => "area",
            Light::Point { .. } => "point",
            Light::Spot { .. } => "spot",
            Light::Directional { .. } => "directional",
            Light::Envmap(_) => "envmap",
            Light::Sun { .. } => "sun",
            Light::Constant { .. } => "constant",
            Light::Profiled { profile, .. } => profile.type_name(),
        }
    }

    /// Intensity of a profiled light towards world direction `w` (zero for the others).
    #[inline]
    pub fn profiled_intensity(&self, w: Vec3) -> Rgb {
        match self {
            Light::Profiled {
                frame,
                scale,
                profile,
                ..
            } => *scale * profile.eval(frame.to_local(w)),
            _ => Vec3::ZERO,
        }
    }
}

/// Solid angle of a cone with 1 − cos θ = `one_minus_cos`.
#[inline]
pub fn sun_solid_angle(one_minus_cos: f32) -> f32 {
    2.0 * PI * one_minus_cos
}

/// Whether direction `d` lies in the cone of half angle θ (1 − cos θ = `one_minus_cos`)
/// around unit `axis`, tested on the sine, which keeps its precision at small angles.
#[inline]
fn sun_contains(axis: Vec3, one_minus_cos: f32, d: Vec3) -> bool {
    let d = d.normalize_or_zero();
    d.dot(axis) > 0.0 && axis.cross(d).length_squared() <= one_minus_cos * (2.0 - one_minus_cos)
}

/// A uniform direction in the cone of 1 − cos θ ≤ `one_minus_cos` around +z, computed from
/// 1 − cos θ so that a cone a quarter of a degree wide keeps its shape in f32.
#[inline]
fn sun_cone_sample(one_minus_cos: f32, u: Vec2) -> Vec3 {
    let om = u.x * one_minus_cos;
    let sin_t = (om * (2.0 - om)).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(c * sin_t, s * sin_t, 1.0 - om)
}

#[inline]
fn spot_falloff(cos_t: f32, cos_cutoff: f32, cutoff: f32, beam_width: f32) -> f32 {
    // Mitsuba's linear-in-angle transition between beam_width and cutoff_angle
    if cos_t <= cos_cutoff {
        return 0.0;
    }
    let angle = cos_t.clamp(-1.0, 1.0).acos();
    if angle <= beam_width || cutoff <= beam_width {
        1.0
    } else {
        (cutoff - angle) / (cutoff - beam_width)
    }
}

/// Rounding-error bound of a point on a disk lamp.
#[inline]
fn disk_offset(center: Vec3, a: Vec3) -> f32 {
    crate::geometry::gamma(6) * (center.abs().max_element() + a.length()) * 4.0
}

/// The unit direction from `from` to `to`, their distance and its square (None where
/// they coincide).
#[inline]
fn towards(from: Vec3, to: Vec3) -> Option<(Vec3, f32, f32)> {
    let d = to - from;
    let d2 = d.length_squared();
    if d2 <= 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    Some((d / dist, dist, d2))
}

/// The connection from `ctx` to a point light at `p` whose intensity towards direction w
/// (from the light) is `intensity(w)` (None: it sends nothing that way).
#[inline]
fn point_sample(
    p: Vec3,
    ctx: &LightCtx,
    intensity: impl FnOnce(Vec3) -> Option<Rgb>,
) -> Option<LightSample> {
    let (wi, dist, d2) = towards(ctx.p, p)?;
    let i = intensity(-wi)?;
    Some(LightSample {
        wi,
        p,
        dist,
        li: i / d2,
        pdf: 1.0,
        delta: true,
    })
}

impl Lights {
    pub fn len(&self) -> usize {
        self.lights.len()
    }

    /// (Re)builds the light-selection structure for the current lights.
    pub fn rebuild_sampler(&mut self, kind: sampler::LightSamplerKind) {
        let n = self.lights.len();
        let ids = (0..n).map(|i| LightId(i as u32));
        let bounds: Vec<Option<LightBounds>> = ids.clone().map(|id| self.bounds(id)).collect();
        let powers: Vec<f32> = ids
            .map(|id| crate::math::luminance(self.power(id)).max(0.0))
            .collect();
        self.infinite = (0..n)
            .filter(|&i| self.lights[i].is_infinite())
            .map(|i| LightId(i as u32))
            .collect();
        self.sampler = LightSampler::new(kind, &bounds, &powers);
    }

    pub fn is_empty(&self) -> bool {
        self.lights.is_empty()
    }

    /// Whether any light emits (power above zero in some channel).
    pub fn emit(&self) -> bool {
        (0..self.len()).any(|i| self.power(LightId(i as u32)).max_element() > 0.0)
    }

    #[inline]
    pub fn get(&self, id: LightId) -> &Light {
        &self.lights[id.0 as usize]
    }

    /// The connection from `ctx` to point `p` of a lamp (sphere, disk, cylinder) of
    /// outward normal `n` and uniform radiance, its solid-angle density `pdf(d², cos)`
    /// (None where the point faces away from `ctx`).
    #[inline]
    fn lamp_sample(
        &self,
        ctx: &LightCtx,
        p: Vec3,
        n: Vec3,
        offset: f32,
        emission: u32,
        pdf: impl FnOnce(f32, f32) -> f32,
    ) -> Option<LightSample> {
        let (wi, dist, d2) = towards(ctx.p, p)?;
        let cos_l = -n.dot(wi);
        if cos_l <= 0.0 {
            return None;
        }
        Some(LightSample {
            wi,
            p: offset_point(p.into(), n.into(), offset, ctx.p.into()).into(),
            dist,
            li: self.emissions[emission as usize].radiance.mean(),
            pdf: pdf(d2, cos_l),
            delta: false,
        })
    }

    /// A particle leaving point `p` of a lamp of outward normal `n`, uniform radiance and
    /// `area`, by cosine: weight Le cos / (pdf_A · pdf_ω) = Le · area · π.
    #[inline]
    fn lamp_emission(
        &self,
        emission: u32,
        p: Vec3,
        n: Vec3,
        area: f32,
        offset: f32,
        u_dir: Vec2,
    ) -> EmissionSample {
        let dir = Frame::from_normal(n).to_world(warp::square_to_cosine_hemisphere(u_dir));
        let le = self.emissions[emission as usize].radiance.mean();
        EmissionSample {
            p,
            dir,
            n,
            weight: le * (area * PI),
            offset,
        }
    }

    #[inline]
    fn triangle_le(&self, emission: u32, uv: [Vec2; 3], b: Vec2, n: Vec3, w: Vec3) -> Rgb {
        let e = &self.emissions[emission as usize];
        if !e.two_sided && n.dot(w) <= 0.0 {
            return Vec3::ZERO;
        }
        let uvp = uv[0] * (1.0 - b.x - b.y) + uv[1] * b.x + uv[2] * b.y;
        e.radiance.eval(uvp)
    }

    /// Radiance emitted by area light `id` at the surface point `si` (which found it)
    /// towards `si.wo`.
    #[inline]
    pub fn le_area(&self, id: LightId, si: &SurfaceInteraction) -> Rgb {
        match self.get(id) {
            Light::Triangle {
                uv, n, emission, ..
            } => self.triangle_le(*emission, *uv, si.b, *n, si.wo),
            Light::Sphere { emission, .. }
            | Light::Disk { emission, .. }
            | Light::Cylinder { emission, .. } => {
                // (the tessellation's outward geometric normal tells the side)
                if si.ng.dot(si.wo) <= 0.0 {
                    Vec3::ZERO
                } else {
                    self.emissions[*emission as usize].radiance.mean()
                }
            }
            _ => Vec3::ZERO,
        }
    }

    /// Radiance arriving along a ray that escaped the scene in direction `d`, from all
    /// infinite lights.
    pub fn le_escaped(&self, d: Vec3) -> Rgb {
        self.infinite
            .iter()
            .map(|&id| self.le_infinite(id, d))
            .sum()
    }

    /// Radiance of infinite light `id` along a ray that escaped in direction `d` (zero
    /// for the other lights and for delta directions).
    #[inline]
    pub fn le_infinite(&self, id: LightId, d: Vec3) -> Rgb {
        match self.get(id) {
            Light::Envmap(e) => e.eval(d),
            Light::Constant { radiance } => *radiance,
            Light::Sun {
                dir,
                one_minus_cos,
                radiance,
            } => {
                if sun_contains(*dir, *one_minus_cos, d) {
                    *radiance
                } else {
                    Vec3::ZERO
                }
            }
            _ => Vec3::ZERO,
        }
    }

    /// Probability that next-event estimation samples light `id` at `ctx`: the light
    /// sampler's choice, except that where it chooses one of two or more lights at
    /// infinity all of them are sampled, each with its own shadow ray (choosing between
    /// the sun and the sky costs as much noise as the sun is bright where it shines).
    #[inline]
    pub fn next_event_pmf(&self, ctx: &LightCtx, id: LightId) -> f32 {
        if self.infinite.len() > 1 && self.get(id).is_infinite() {
            self.infinite
                .iter()
                .map(|&l| self.sampler.pmf(ctx, l))
                .sum()
        } else {
            self.sampler.pmf(ctx, id)
        }
    }

    /// The sky guides, where they were built and found openings.
    #[inline]
    pub fn guided(&self) -> Option<&guide::SkyGuides> {
        self.guide.get().and_then(|g| g.as_deref())
    }

    /// Density of infinite light `id` towards `wi` from `ctx`, given its own (`own`):
    /// the guide's mixture where `ctx` is guided.
    #[inline]
    fn guided_pdf(&self, id: LightId, ctx: &LightCtx, wi: Vec3, own: f32) -> f32 {
        self.guided()
            .and_then(|g| g.pdf(id, ctx, wi, own))
            .unwrap_or(own)
    }

    /// The connection from `ctx` to a light at infinity in direction `wi` (its point beyond
    /// the scene's bounding sphere).
    #[inline]
    fn distant_sample(&self, ctx: &LightCtx, wi: Vec3, li: Rgb, pdf: f32) -> LightSample {
        let dist = 2.0 * self.scene_radius.max(1e-3) + (ctx.p - self.scene_center).length();
        LightSample {
            wi,
            p: ctx.p + wi * dist,
            dist,
            li,
            pdf,
            delta: false,
        }
    }

    /// Samples a point/direction on light `id` as seen from `ctx`.
    pub fn sample_li(&self, id: LightId, ctx: &LightCtx, u: Vec2) -> Option<LightSample> {
        match self.get(id) {
            Light::Triangle {
                v,
                uv,
                n,
                area,
                emission,
            } => {
                // the geometry in 4-wide vectors (a third of the instructions of Vec3)
                let b = warp::square_to_triangle(u);
                let bs = [1.0 - b.x - b.y, b.x, b.y];
                let va = v.map(Vec3A::from);
                let na = Vec3A::from(*n);
                let p = va[0] * bs[0] + va[1] * bs[1] + va[2] * bs[2];
                let to = p - Vec3A::from(ctx.p);
                let d2 = to.length_squared();
                if d2 <= 0.0 {
                    return None;
                }
                let (dist, wi) = crate::math::length_and_direction_a(to);
                let cos_l = -na.dot(wi);
                let wi = Vec3::from(wi);
                let le = self.triangle_le(*emission, *uv, b, *n, -wi);
                if le == Vec3::ZERO || cos_l == 0.0 {
                    return None;
                }
                let pdf = d2 / (cos_l.abs() * area);
                let offset = crate::geometry::interpolation_offset_a(na, bs, va);
                Some(LightSample {
                    wi,
                    p: offset_point(p, na, offset, ctx.p.into()).into(),
                    dist,
                    li: le,
                    pdf,
                    delta: false,
                })
            }
            Light::Sphere {
                center,
                radius,
                emission,
            } => {
                let (n, pdf_cone) = sphere::sample(*center, *radius, ctx.p, u);
                // (from inside the far side faces away)
                self.lamp_sample(
                    ctx,
                    *center + *radius * n,
                    n,
                    sphere::offset(*center, *radius),
                    *emission,
                    |d2, cos_l| pdf_cone.unwrap_or_else(|| d2 / (cos_l * sphere::area(*radius))),
                )
            }
            Light::Disk {
                center,
                a,
                b,
                emission,
            } => self.lamp_sample(
                ctx,
                disk::sample(*center, *a, *b, u),
                a.cross(*b).normalize(),
                disk_offset(*center, *a),
                *emission,
                |d2, cos_l| d2 / (cos_l * disk::area(*a, *b)),
            ),
            Light::Cylinder { cyl, emission } => {
                let (p, n, pdf_area) = cyl.sample(ctx.p, u)?;
                self.lamp_sample(ctx, p, n, cyl.offset(), *emission, |d2, cos_l| {
                    pdf_area * d2 / cos_l
                })
            }
            Light::Point { p, intensity } => point_sample(*p, ctx, |_| Some(*intensity)),
            Light::Spot {
                p,
                frame,
                intensity,
                cos_cutoff,
                cutoff,
                beam_width,
            } => point_sample(*p, ctx, |w| {
                let f = spot_falloff(frame.n.dot(w), *cos_cutoff, *cutoff, *beam_width);
                (f != 0.0).then(|| *intensity * f)
            }),
            Light::Directional { dir, irradiance } => {
                let dist = 2.0 * self.scene_radius.max(1e-3) + (ctx.p - self.scene_center).length();
                Some(LightSample {
                    wi: -*dir,
                    p: ctx.p - *dir * dist,
                    dist,
                    li: *irradiance,
                    pdf: 1.0,
                    delta: true,
                })
            }
            Light::Envmap(e) => {
                if let Some(s) = self.guided().and_then(|g| {
                    g.sample(id, ctx, u, |u| e.sample(u).map(|s| s.0), |wi| e.pdf(wi))
                }) {
                    let (wi, pdf) = s?;
                    return Some(self.distant_sample(ctx, wi, e.eval(wi), pdf));
                }
                let (wi, pdf, li) = e.sample(u)?;
                Some(self.distant_sample(ctx, wi, li, pdf))
            }
            Light::Sun {
                dir,
                one_minus_cos,
                radiance,
            } => Some(self.distant_sample(
                ctx,
                Frame::from_normal(*dir).to_world(sun_cone_sample(*one_minus_cos, u)),
                *radiance,
                1.0 / sun_solid_angle(*one_minus_cos),
            )),
            Light::Constant { radiance } => {
                let (wi, pdf) = self
                    .guided()
                    .and_then(|g| {
                        g.sample(
                            id,
                            ctx,
                            u,
                            |u| Some(warp::square_to_uniform_sphere(u)),
                            |_| warp::uniform_sphere_pdf(),
                        )
                    })
                    .unwrap_or_else(|| {
                        Some((
                            warp::square_to_uniform_sphere(u),
                            warp::uniform_sphere_pdf(),
                        ))
                    })?;
                Some(self.distant_sample(ctx, wi, *radiance, pdf))
            }
            l @ Light::Profiled { p, .. } => point_sample(*p, ctx, |w| {
                let i = l.profiled_intensity(w);
                (i != Vec3::ZERO).then_some(i)
            }),
        }
    }

    /// Solid-angle density of `sample_li` for light `id` producing direction `wi` from
    /// `ctx`, hitting the light at point `p_light` (area lights) — for MIS.
    pub fn pdf_li(&self, id: LightId, ctx: &LightCtx, wi: Vec3, p_light: Vec3) -> f32 {
        match self.get(id) {
            Light::Triangle { n, area, .. } => {
                let d2 = (p_light - ctx.p).length_squared();
                let cos_l = n.dot(wi).abs();
                if cos_l == 0.0 {
                    0.0
                } else {
                    d2 / (cos_l * area)
                }
            }
            Light::Sphere { center, radius, .. } => sphere::pdf(*center, *radius, ctx.p)
                .unwrap_or_else(|| {
                    let n = (p_light - *center).normalize_or_zero();
                    let cos_l = n.dot(wi).abs();
                    if cos_l == 0.0 {
                        0.0
                    } else {
                        (p_light - ctx.p).length_squared() / (cos_l * sphere::area(*radius))
                    }
                }),
            Light::Disk { a, b, .. } => {
                let cos_l = a.cross(*b).normalize().dot(wi).abs();
                if cos_l == 0.0 {
                    0.0
                } else {
                    (p_light - ctx.p).length_squared() / (cos_l * disk::area(*a, *b))
                }
            }
            Light::Cylinder { cyl, .. } => {
                let cos_l = cyl.normal_at(p_light).dot(wi).abs();
                if cos_l == 0.0 {
                    0.0
                } else {
                    cyl.pdf_area(ctx.p, p_light) * (p_light - ctx.p).length_squared() / cos_l
                }
            }
            Light::Envmap(e) => self.guided_pdf(id, ctx, wi, e.pdf(wi)),
            Light::Sun {
                dir, one_minus_cos, ..
            } if sun_contains(*dir, *one_minus_cos, wi) => 1.0 / sun_solid_angle(*one_minus_cos),
            Light::Constant { .. } => self.guided_pdf(id, ctx, wi, warp::uniform_sphere_pdf()),
            _ => 0.0,
        }
    }

    /// Emitted power (W per channel).
    pub fn power(&self, id: LightId) -> Rgb {
        let r = self.scene_radius.max(1e-3);
        match self.get(id) {
            Light::Triangle { area, emission, .. } => {
                let e = &self.emissions[*emission as usize];
                let mean = match self.triangle_means.get(id.0 as usize) {
                    Some(m) if !e.radiance.is_constant() => *m,
                    _ => e.radiance.mean(),
                };
                mean * (*area * PI * if e.two_sided { 2.0 } else { 1.0 })
            }
            Light::Sphere {
                radius, emission, ..
            } => self.emissions[*emission as usize].radiance.mean() * (sphere::area(*radius) * PI),
            Light::Disk { a, b, emission, .. } => {
                self.emissions[*emission as usize].radiance.mean() * (disk::area(*a, *b) * PI)
            }
            Light::Cylinder { cyl, emission } => {
                self.emissions[*emission as usize].radiance.mean() * (cyl.area() * PI)
            }
            Light::Point { intensity, .. } => *intensity * (4.0 * PI),
            Light::Spot {
                intensity,
                cos_cutoff,
                beam_width,
                ..
            } => {
                let cos_beam = beam_width.cos();
                *intensity * (2.0 * PI * ((1.0 - cos_beam) + 0.5 * (cos_beam - cos_cutoff)))
            }
            Light::Directional { irradiance, .. } => *irradiance * (PI * r * r),
            Light::Envmap(e) => e.mean_radiance() * (4.0 * PI * PI * r * r),
            Light::Sun {
                one_minus_cos,
                radiance,
                ..
            } => *radiance * (sun_solid_angle(*one_minus_cos) * PI * r * r),
            Light::Constant { radiance } => *radiance * (4.0 * PI * PI * r * r),
            Light::Profiled { scale, profile, .. } => *scale * profile.integral(),
        }
    }

    /// Bounds for light-BVH selection (None for infinite lights).
    pub fn bounds(&self, id: LightId) -> Option<LightBounds> {
        let phi = crate::math::luminance(self.power(id)).max(0.0);
        match self.get(id) {
            Light::Triangle { v, n, emission, .. } => {
                let mut b = Bounds3::from_point(v[0]);
                b.extend(v[1]);
                b.extend(v[2]);
                Some(LightBounds {
                    bounds: b,
                    w: *n,
                    phi,
                    cos_theta_o: 1.0,
                    cos_theta_e: 0.0,
                    two_sided: self.emissions[*emission as usize].two_sided,
                })
            }
            Light::Sphere { center, radius, .. } => Some(LightBounds {
                bounds: Bounds3 {
                    min: *center - Vec3::splat(*radius),
                    max: *center + Vec3::splat(*radius),
                },
                w: Vec3::Z,
                phi,
                // normals in every direction, each emitting into its hemisphere
                cos_theta_o: -1.0,
                cos_theta_e: 0.0,
                two_sided: false,
            }),
            Light::Disk { center, a, b, .. } => {
                let e = Vec3::new(a.x.hypot(b.x), a.y.hypot(b.y), a.z.hypot(b.z));
                Some(LightBounds {
                    bounds: Bounds3 {
                        min: *center - e,
                        max: *center + e,
                    },
                    w: a.cross(*b).normalize(),
                    phi,
                    cos_theta_o: 1.0,
                    cos_theta_e: 0.0,
                    two_sided: false,
                })
            }
            Light::Cylinder { cyl, .. } => {
                let e = cyl.radial_extent();
                let (p0, p1) = (cyl.base, cyl.base + cyl.h);
                Some(LightBounds {
                    bounds: Bounds3 {
                        min: p0.min(p1) - e,
                        max: p0.max(p1) + e,
                    },
                    // normals square to the axis, each emitting into its hemisphere
                    w: cyl.h.normalize(),
                    phi,
                    cos_theta_o: 0.0,
                    cos_theta_e: 0.0,
                    two_sided: false,
                })
            }
            Light::Point { p, .. } => Some(LightBounds {
                bounds: Bounds3::from_point(*p),
                w: Vec3::Z,
                phi,
                cos_theta_o: -1.0,
                cos_theta_e: 0.0,
                two_sided: false,
            }),
            Light::Spot {
                p,
                frame,
                cos_cutoff,
                beam_width,
                ..
            } => {
                let cos_beam = beam_width.cos();
                let theta_e = cos_cutoff.acos() - *beam_width;
                Some(LightBounds {
                    bounds: Bounds3::from_point(*p),
                    w: frame.n,
                    phi,
                    cos_theta_o: cos_beam,
                    cos_theta_e: theta_e.max(0.0).cos(),
                    two_sided: false,
                })
            }
            Light::Profiled {
                p, frame, profile, ..
            } => Some(LightBounds {
                bounds: Bounds3::from_point(*p),
                w: frame.n,
                phi,
                cos_theta_o: profile.cos_cone(),
                cos_theta_e: 0.0,
                two_sided: false,
            }),
            _ => None,
        }
    }

    /// Samples a light particle leaving light `id` (position from `u_pos`, direction from
    /// `u_dir`), for virtual light generation.
    pub fn sample_le(&self, id: LightId, u_pos: Vec2, u_dir: Vec2) -> Option<EmissionSample> {
        match self.get(id) {
            Light::Triangle {
                v,
                uv,
                n,
                area,
                emission,
            } => {
                let b = warp::square_to_triangle(u_pos);
                let p = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
                let e = &self.emissions[*emission as usize];
                let mut u = u_dir;
                let mut side = 1.0;
                let mut dir_pdf_scale = 1.0;
                if e.two_sided {
                    // pick a face with the first coordinate, then reuse it
                    if u.x < 0.5 {
                        u.x *= 2.0;
                    } else {
                        u.x = (u.x - 0.5) * 2.0;
                        side = -1.0;
                    }
                    dir_pdf_scale = 0.5;
                }
                let ns = *n * side;
                let local = warp::square_to_cosine_hemisphere(u);
                let dir = Frame::from_normal(ns).to_world(local);
                let le = self.triangle_le(*emission, *uv, b, ns, dir);
                // weight = Le cos / (pdf_A · pdf_ω) = Le · area · π (/ 0.5 for two faces)
                let weight = le * (*area * PI / dir_pdf_scale);
                let offset =
                    crate::geometry::interpolation_offset(ns, [1.0 - b.x - b.y, b.x, b.y], *v);
                Some(EmissionSample {
                    p,
                    dir,
                    n: ns,
                    weight,
                    offset,
                })
            }
            Light::Sphere {
                center,
                radius,
                emission,
            } => {
                let n = warp::square_to_uniform_sphere(u_pos);
                Some(self.lamp_emission(
                    *emission,
                    *center + *radius * n,
                    n,
                    sphere::area(*radius),
                    sphere::offset(*center, *radius),
                    u_dir,
                ))
            }
            Light::Disk {
                center,
                a,
                b,
                emission,
            } => Some(self.lamp_emission(
                *emission,
                disk::sample(*center, *a, *b, u_pos),
                a.cross(*b).normalize(),
                disk::area(*a, *b),
                disk_offset(*center, *a),
                u_dir,
            )),
            Light::Cylinder { cyl, emission } => {
                let (p, n) = cyl.sample_any(u_pos);
                Some(self.lamp_emission(*emission, p, n, cyl.area(), cyl.offset(), u_dir))
            }
            Light::Point { p, intensity } => Some(EmissionSample {
                p: *p,
                dir: warp::square_to_uniform_sphere(u_dir),
                n: Vec3::ZERO,
                weight: *intensity * (4.0 * PI),
                offset: 0.0,
            }),
            Light::Spot {
                p,
                frame,
                intensity,
                cos_cutoff,
                cutoff,
                beam_width,
            } => {
                let local = warp::square_to_uniform_cone(u_dir, *cos_cutoff);
                let f = spot_falloff(local.z, *cos_cutoff, *cutoff, *beam_width);
                Some(EmissionSample {
                    p: *p,
                    dir: frame.to_world(local),
                    n: Vec3::ZERO,
                    weight: *intensity * (f / warp::uniform_cone_pdf(*cos_cutoff)),
                    offset: 0.0,
                })
            }
            Light::Directional { dir, irradiance } => {
                let r = self.scene_radius.max(1e-3);
                let f = Frame::from_normal(*dir);
                let d = warp::square_to_disk_concentric(u_pos) * r;
                let p = self.scene_center + f.to_world(Vec3::new(d.x, d.y, 0.0)) - *dir * r;
                Some(EmissionSample {
                    p,
                    dir: *dir,
                    n: Vec3::ZERO,
                    weight: *irradiance * (PI * r * r),
                    offset: 0.0,
                })
            }
            Light::Envmap(_) | Light::Sun { .. } | Light::Constant { .. } => {
                let r = self.scene_radius.max(1e-3);
                // (the sky's particles and lights leave from where the scene sees it,
                // where a guide knows that)
                let scene_guided =
                    |own: &dyn Fn(Vec2) -> Option<Vec3>, own_pdf: &dyn Fn(Vec3) -> f32| {
                        self.guided()
                            .and_then(|g| g.sample_scene(id, u_dir, own, own_pdf))
                    };
                let (wi, pdf_dir, li) = match self.get(id) {
                    Light::Envmap(e) => {
                        match scene_guided(&|u| e.sample(u).map(|s| s.0), &|w| e.pdf(w)) {
                            Some(s) => {
                                let (wi, pdf) = s?;
                                (wi, pdf, e.eval(wi))
                            }
                            None => e.sample(u_dir)?,
                        }
                    }
                    Light::Sun {
                        dir,
                        one_minus_cos,
                        radiance,
                    } => (
                        Frame::from_normal(*dir).to_world(sun_cone_sample(*one_minus_cos, u_dir)),
                        1.0 / sun_solid_angle(*one_minus_cos),
                        *radiance,
                    ),
                    Light::Constant { radiance } => {
                        let (wi, pdf) =
                            scene_guided(&|u| Some(warp::square_to_uniform_sphere(u)), &|_| {
                                warp::uniform_sphere_pdf()
                            })
                            .unwrap_or_else(|| {
                                Some((
                                    warp::square_to_uniform_sphere(u_dir),
                                    warp::uniform_sphere_pdf(),
                                ))
                            })?;
                        (wi, pdf, *radiance)
                    }
                    _ => unreachable!(),
                };
                // particles travel along -wi, from a disk tangent to the bounding sphere
                let dir = -wi;
                let f = Frame::from_normal(dir);
                let d = warp::square_to_disk_concentric(u_pos) * r;
                let p = self.scene_center + f.to_world(Vec3::new(d.x, d.y, 0.0)) - dir * r;
                Some(EmissionSample {
                    p,
                    dir,
                    n: Vec3::ZERO,
                    weight: li * (PI * r * r / pdf_dir),
                    offset: 0.0,
                })
            }
            Light::Profiled {
                p,
                frame,
                scale,
                profile,
            } => {
                let (local, pdf, i) = profile.sample(u_dir)?;
                Some(EmissionSample {
                    p: *p,
                    dir: frame.to_world(local),
                    n: Vec3::ZERO,
                    weight: *scale * i / pdf,
                    offset: 0.0,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests;
