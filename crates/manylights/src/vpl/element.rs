//! The matrix element: light j's contribution to gather point i before visibility, with the
//! clamp applied, and the shadow ray that decides visibility. Every solver evaluates the
//! same elements, which is what makes them comparable with brute force on the same lights
//! and points.

use super::{Clamp, Columns, LightCache, VirtualLights, VlKind, VslSamples};
use crate::gather::GatherPoint;
use crate::geometry::Ray;
use crate::material::{Bsdf, SurfaceBsdf, TransportMode};
use crate::math::{Frame, Rgb, PI};
use crate::sampling::{warp, Pcg32};
use crate::scene::Scene;
use glam::{Vec2, Vec3};

/// One matrix element before visibility: the contribution of light `j` to gather point `gp`
/// if nothing is in between, the part the clamp removed, and the shadow ray to test.
#[derive(Clone, Copy, Debug)]
pub struct Element {
    pub value: Rgb,
    pub clamped_away: Rgb,
    pub shadow: Ray,
}

#[inline]
fn shadow_to(gp: &GatherPoint, target: Vec3) -> Ray {
    let o = gp.spawn_origin(target - gp.p);
    let v = target - o;
    let dist = v.length();
    Ray::new(o, v / dist.max(1e-30), dist * (1.0 - 1e-4))
}

/// The shadow ray from `gp` to light `j` whether or not the light reaches it: what a
/// visibility query for a cluster represented by `j` tests.
pub fn visibility_ray(cols: &Columns, gp: &GatherPoint, j: usize) -> Ray {
    let l = &cols.vls.lights[j];
    if l.kind == VlKind::Directional {
        return directional_shadow(cols.scene, gp, -l.position());
    }
    let pl = l.position();
    let target = if l.kind == VlKind::Surface {
        surface_target(pl, (pl - gp.p).normalize_or_zero())
    } else {
        pl
    };
    shadow_to(gp, target)
}

/// The shadow ray of a directional light arriving from `wi`: out past the scene's bounds.
#[inline]
fn directional_shadow(scene: &Scene, gp: &GatherPoint, wi: Vec3) -> Ray {
    let far =
        2.0 * scene.lights.scene_radius.max(1e-3) + (gp.p - scene.lights.scene_center).length();
    Ray::new(gp.spawn_origin(wi), wi, far)
}

/// A surface light's end of a shadow ray arriving along `w` (gather point → light),
/// pushed off its surface.
#[inline]
fn surface_target(pl: Vec3, w: Vec3) -> Vec3 {
    pl - w * (1e-5 * (1.0 + pl.abs().max_element()))
}

/// Evaluates light `j` at `gp` (unshadowed), clamped as `cols` says.
#[inline]
pub fn element(cols: &Columns, gp: &GatherPoint, j: usize) -> Option<Element> {
    element_scaled(cols, gp, j, false)
}

/// As [`element`], but for lights whose emission is their intensity times a colourless
/// profile (emitters, points, spots, directional) with that intensity set to 1: the light's
/// response, so that a cluster's estimate is its intensity times its representative's
/// response — right even when the representative lacks a colour the cluster has.
#[inline]
pub fn element_response(cols: &Columns, gp: &GatherPoint, j: usize) -> Option<Element> {
    element_scaled(cols, gp, j, true)
}

/// A diffuse point VPL's emission normal (turned to the side it was lit from) and its
/// intensity Φ·ρ/π: what [`diffuse_point_response`] needs. A one-sided emitter's point
/// light (a cosine lobe, Φ·cos θ) is one too, with its emitted intensity. None for every
/// other light, and for one lit from behind a one-sided surface (it reflects nothing).
pub fn diffuse_point(vls: &VirtualLights, cache: &LightCache, j: usize) -> Option<(Vec3, Rgb)> {
    let l = &vls.lights[j];
    if l.kind == VlKind::Emitter && !l.two_sided() {
        return Some((l.normal(), l.power()));
    }
    if !l.is_point_vpl() {
        return None;
    }
    let sb = cache.bsdfs[j].as_ref()?;
    let crate::material::Bsdf::Diffuse { reflectance } = sb.bsdf else {
        return None;
    };
    let n = l.normal();
    let c = n.dot(l.incident());
    if !(c > 0.0 || (sb.two_sided && c < 0.0)) {
        return None;
    }
    let n = if c < 0.0 { -n } else { n };
    Some((n, l.power() * reflectance * crate::math::FRAC_1_PI))
}

/// The response (contribution per unit of its intensity Φ·ρ/π, unshadowed) of a diffuse
/// point VPL at `pl` whose emission normal `n` faces the side it was lit from: f_x |cos θ_x|
/// · cos θ_l / d², clamped as [`element`] clamps it. The same value as
/// [`element_response`] divided by the light's intensity, without reading the light's
/// BSDF (the light cut's hot path).
#[inline]
pub fn diffuse_point_response(
    gp: &GatherPoint,
    pl: Vec3,
    n: Vec3,
    clamp: Clamp,
) -> Option<Element> {
    let (value, clamped_away, w) = diffuse_point_value(gp, pl, n, clamp)?;
    Some(Element {
        value,
        clamped_away,
        shadow: shadow_to(gp, surface_target(pl, w)),
    })
}

/// [`diffuse_point_response`] without its shadow ray: (value, clamped-away value, unit
/// direction to the light), for a cut that takes the light's visibility from elsewhere.
#[inline]
pub fn diffuse_point_value(
    gp: &GatherPoint,
    pl: Vec3,
    n: Vec3,
    clamp: Clamp,
) -> Option<(Rgb, Rgb, Vec3)> {
    let to = pl - gp.p;
    let d2 = to.length_squared();
    if !(d2 > 0.0) {
        return None;
    }
    let w = to / d2.sqrt(); // gather point → light
    let cos_l = -n.dot(w);
    if !(cos_l > 0.0) {
        return None;
    }
    // f_x |cos θ_x| and |cos θ_x|; a diffuse receiver's without leaving world space (the
    // values of SurfaceBsdf::eval, which is two frame products more)
    let (fx, cos_x) = if let crate::material::Bsdf::Diffuse { reflectance } = gp.bsdf.bsdf {
        let ns = gp.bsdf.frame.n;
        let (mut co, mut ci) = (ns.dot(gp.wo), ns.dot(w));
        if gp.bsdf.two_sided && co < 0.0 {
            (co, ci) = (-co, -ci);
        }
        if !(ci > 0.0 && co > 0.0) {
            return None;
        }
        (reflectance * (crate::math::FRAC_1_PI * ci), ci)
    } else {
        let fx = gp.bsdf.eval(gp.wo, w, TransportMode::Radiance);
        if fx == Rgb::ZERO {
            return None;
        }
        (fx, gp.shading_normal().dot(w).abs())
    };
    let (value, clamped_away) = clamp.apply(fx * (cos_l / d2), cos_l * cos_x / d2);
    Some((value, clamped_away, w))
}

#[inline(always)]
fn element_scaled(cols: &Columns, gp: &GatherPoint, j: usize, unit: bool) -> Option<Element> {
    let (scene, clamp) = (cols.scene, cols.clamp);
    let l = &cols.vls.lights[j];
    let power = if unit && l.kind != VlKind::Surface {
        Rgb::ONE
    } else {
        l.power()
    };
    if l.kind == VlKind::Directional {
        let dir = l.position();
        let wi = -dir;
        let f = gp.bsdf.eval(gp.wo, wi, TransportMode::Radiance);
        if f == Rgb::ZERO {
            return None;
        }
        return Some(Element {
            value: power * f,
            clamped_away: Rgb::ZERO,
            shadow: directional_shadow(scene, gp, wi),
        });
    }
    let pl = l.position();
    let to = pl - gp.p;
    let d2 = to.length_squared();
    if !(d2 > 0.0) {
        return None;
    }
    let dist = d2.sqrt();
    let w = to / dist; // gather point → light
    let mut target = pl;
    let (value, g) = match l.kind {
        VlKind::Surface => {
            let n = l.normal();
            // push the light's end of the shadow ray off its surface
            target = surface_target(pl, w);
            let lb = cols.cache.bsdfs[j].as_ref()?;
            let radius = l.vsl_radius();
            if radius > 0.0 {
                // the cone integral's random numbers depend only on (gather point, light), so
                // every solver sees the same value for the same matrix element
                let key = crate::sampling::rng::hash3(
                    j as u64,
                    gp.p.x.to_bits() as u64 ^ ((gp.p.y.to_bits() as u64) << 32),
                    gp.p.z.to_bits() as u64,
                );
                let mut prng = Pcg32::new(key, 0x75);
                let v = vsl_integral(
                    gp,
                    lb,
                    l.incident(),
                    n,
                    dist,
                    w,
                    radius,
                    cols.vsl,
                    &mut prng,
                );
                // a VSL's flux is spread over a sphere: no singular geometry term to clamp
                return (v != Rgb::ZERO).then(|| Element {
                    value: power * v,
                    clamped_away: Rgb::ZERO,
                    shadow: shadow_to(gp, target),
                });
            }
            let fl = lb.eval(l.incident(), -w, TransportMode::Importance); // includes |cos θ_l|
            if fl == Rgb::ZERO {
                return None;
            }
            let fx = gp.bsdf.eval(gp.wo, w, TransportMode::Radiance); // includes |cos θ_x|
            if fx == Rgb::ZERO {
                return None;
            }
            let cos_l = n.dot(w).abs();
            let cos_x = gp.shading_normal().dot(w).abs();
            (power * fl * fx / d2, cos_l * cos_x / d2)
        }
        VlKind::Emitter => {
            let n = l.normal();
            let mut c = -n.dot(w);
            if l.two_sided() {
                c = c.abs();
            }
            if c <= 0.0 {
                return None;
            }
            let fx = gp.bsdf.eval(gp.wo, w, TransportMode::Radiance);
            if fx == Rgb::ZERO {
                return None;
            }
            let cos_x = gp.shading_normal().dot(w).abs();
            (power * fx * (c / d2), c * cos_x / d2)
        }
        VlKind::Omni | VlKind::Spot | VlKind::Profiled => {
            let mut f = Rgb::ONE;
            if l.kind == VlKind::Profiled {
                // the profile per unit of the peak the light trees bound it by
                let i = scene.lights.get(l.profiled_light()).profiled_intensity(-w);
                let peak = l.power();
                f = Vec3::select(peak.cmpgt(Vec3::ZERO), i / peak, Vec3::ZERO);
                if f == Rgb::ZERO {
                    return None;
                }
            } else if l.kind == VlKind::Spot {
                let c = l.normal().dot(-w);
                let (cc, cb) = l.spot_cone();
                if c <= cc {
                    return None;
                }
                let a = c.clamp(-1.0, 1.0).acos();
                let (ac, ab) = (cc.clamp(-1.0, 1.0).acos(), cb.clamp(-1.0, 1.0).acos());
                f = Rgb::splat(if a <= ab || ac <= ab {
                    1.0
                } else {
                    (ac - a) / (ac - ab)
                });
            }
            let fx = gp.bsdf.eval(gp.wo, w, TransportMode::Radiance);
            if fx == Rgb::ZERO {
                return None;
            }
            let cos_x = gp.shading_normal().dot(w).abs();
            (power * fx * f / d2, cos_x / d2)
        }
        VlKind::Directional => unreachable!(),
    };
    let (value, clamped_away) = clamp.apply(value, g);
    Some(Element {
        value,
        clamped_away,
        shadow: shadow_to(gp, target),
    })
}

/// Smallest |cos θ_l| a VSL's lobe is divided by: f_l(ω)|cos θ_l| / max(|cos θ_l|, this)
/// stands for f_l, which a glossy lobe makes unbounded at grazing angles (the light trees
/// bound it by the lobe's peak over this).
pub const VSL_MIN_COS: f32 = 0.1;

/// Bound on a VSL's integral per unit of f_x·f_l (their peaks with cosines) for lights of
/// radius `rmin`..`rmax` whose centres are at least √`d2` away: the disk is no nearer than
/// √d2 − rmax (far), and it subtends at most 2π with f_l ≤ peak / [`VSL_MIN_COS`] (near). A
/// cluster that also holds point lights (`rmin` = 0) takes their 1/d² too. Light trees and
/// multidimensional lightcuts share it.
pub fn vsl_geometry_bound(d2: f32, rmin: f32, rmax: f32) -> f32 {
    let d = d2.max(0.0).sqrt();
    let far = if d > rmax {
        1.0 / ((d - rmax) * (d - rmax)).max(1e-30)
    } else {
        f32::INFINITY
    };
    let near = if rmin > 0.0 {
        2.0 / (VSL_MIN_COS * rmin * rmin)
    } else {
        f32::INFINITY
    };
    let v = far.min(near);
    if rmin == 0.0 {
        v.max(1.0 / d2.max(1e-30))
    } else {
        v
    }
}

/// The VSL integral (Hašan et al. 2009): the light's flux spread as irradiance Φ/(π r²) over
/// the disk of radius `r` around its centre (at distance `dist` along `w`, normal `n_l`), so
/// (1/(π r²)) ∫ f_x(ω)|cos θ_x| · f_l(−ω) dω over the directions that reach the disk — exactly,
/// where the paper weights the whole cone the sphere subtends by |cos θ_l| instead (that lost
/// 1.07% of the glossy box's energy, this 0.65%). f_l is f_l|cos θ_l| / max(|cos θ_l|,
/// [`VSL_MIN_COS`]), bounded. Estimated with stratified samples of the cone (all directions
/// when inside the sphere) and samples of both BSDFs, combined by the balance heuristic.
#[allow(clippy::too_many_arguments)]
fn vsl_integral(
    gp: &GatherPoint,
    lb: &SurfaceBsdf,
    wi_l: Vec3,
    n_l: Vec3,
    dist: f32,
    w: Vec3,
    r: f32,
    s: VslSamples,
    rng: &mut Pcg32,
) -> Rgb {
    // Where the sphere straddles a surface, the cone holds directions that would carry light
    // through it: a VSL on the outer face of a thin wall and a gather point just inside, or a
    // VSL whose centre lies behind the gather point's own surface (its shadow ray then leaves
    // from the far side). So the light leaves its surface only towards the side the gather
    // point is on, and arrives at the gather point only from the side its centre is on, as
    // a point light's would. Each end is lifted off its surface on its own side first, so
    // that the two faces of one zero-thickness surface fall on opposite sides.
    let lift = gp.offset.max(1e-3 * r);
    let ng_seen = if gp.ng.dot(gp.wo) >= 0.0 {
        gp.ng
    } else {
        -gp.ng
    };
    let n_lit = if n_l.dot(wi_l) >= 0.0 { n_l } else { -n_l };
    let gp_side = n_l.dot(-w * dist + ng_seen * lift); // > 0: the gather point is where n_l points
    let light_side = ng_seen.dot(w * dist + n_lit * lift); // > 0: the centre is on the seen side
    let cos_max = if dist > r {
        (1.0 - (r / dist) * (r / dist)).max(0.0).sqrt()
    } else {
        -1.0
    };
    let cone_pdf = warp::uniform_cone_pdf(cos_max);
    let frame = Frame::from_normal(w);
    let in_cone = |d: Vec3| d.dot(w) >= cos_max;
    let (nc, nb) = (s.cone.max(1) as f32, s.bsdf as f32);
    let (centre, r2, nw) = (w * dist, r * r, n_l.dot(w) * dist);
    let integrand = |d: Vec3| -> Rgb {
        if n_l.dot(-d) * gp_side <= 0.0 || ng_seen.dot(d) * light_side <= 0.0 {
            return Rgb::ZERO;
        }
        // where the ray along d meets the disk's plane, within r of the centre
        let cos_l = n_l.dot(d);
        let t = nw / cos_l;
        if !(t > 0.0) || (d * t - centre).length_squared() > r2 {
            return Rgb::ZERO;
        }
        let fx = gp.bsdf.eval(gp.wo, d, TransportMode::Radiance);
        if fx == Rgb::ZERO {
            return Rgb::ZERO;
        }
        fx * lb.eval(wi_l, -d, TransportMode::Importance) / cos_l.abs().max(VSL_MIN_COS)
    };
    // multi-sample balance heuristic: each sample divided by Σ_k n_k p_k
    let denom = |d: Vec3| -> f32 {
        let mut q = nc * cone_pdf;
        if nb > 0.0 {
            q += nb * gp.bsdf.pdf(gp.wo, d);
            q += nb * lb.pdf(wi_l, -d);
        }
        q
    };
    let mut acc = Rgb::ZERO;
    let strata = s.cone.max(1);
    for k in 0..strata {
        let u = Vec2::new((k as f32 + rng.next_f32()) / strata as f32, rng.next_f32());
        let d = frame.to_world(warp::square_to_uniform_cone(u, cos_max));
        let q = denom(d);
        if q > 0.0 {
            acc += integrand(d) / q;
        }
    }
    for _ in 0..s.bsdf {
        if let Some(bs) = gp.bsdf.sample(
            gp.wo,
            rng.next_f32(),
            Vec2::new(rng.next_f32(), rng.next_f32()),
            TransportMode::Radiance,
        ) {
            if !bs.delta && in_cone(bs.wi) {
                let q = denom(bs.wi);
                if q > 0.0 {
                    acc += integrand(bs.wi) / q;
                }
            }
        }
        if let Some(bs) = lb.sample(
            wi_l,
            rng.next_f32(),
            Vec2::new(rng.next_f32(), rng.next_f32()),
            TransportMode::Importance,
        ) {
            let d = -bs.wi;
            if !bs.delta && in_cone(d) {
                let q = denom(d);
                if q > 0.0 {
                    acc += integrand(d) / q;
                }
            }
        }
    }
    acc / (PI * r * r)
}

/// Whether a resolved BSDF has no glossy or specular part (diffuse VPLs are cheap to bound).
pub fn is_diffuse(b: &Bsdf) -> bool {
    matches!(b, Bsdf::Diffuse { .. })
}
