//! The automatic pipeline's pilot: before it renders, `auto` looks at where the camera's
//! rays land and at the emitters. Where many rays land on glossy surfaces (which virtual
//! lights sum badly: a glossy light's bound is its lobe's peak, so cuts refine far down
//! the tree), or many emitters light the scene (hundreds of fixtures of like power, into
//! each of which a light cut refines), it measures the many-light pass of its quality —
//! with direct light from virtual lights and, for many emitters, from the emitters
//! themselves — and the path tracer on a small image, and renders with the one that
//! reaches the quality's error sooner ([`crate::auto::choose`]).
//!
//! The small image has about 1/64 of the pixels (at least 1024, at most a quarter); each
//! method renders it twice with other seeds, and the two renders' difference gives one
//! pass's relMSE; its time, split into the fixed part (virtual lights and trees) and the
//! part per pixel, gives a full pass's. Seconds, not rays: a glossy pair of a cut costs
//! several times a path tracer's ray (its BSDF and bounds are evaluated too), and counted
//! rays chose the slower method. The choice therefore depends on the machine where the two
//! are close; it is in the film's notes, [`Session::pinned`] gives settings that render the
//! same method again without a pilot (what a distributed render sends its workers), and a
//! diffuse scene skips the pilot, at no cost.

use super::{Method, Session, Settings};
use crate::auto::{self, Choice, PilotRun, Quality};
use crate::camera::Camera;
use crate::gather::GatherSet;
use crate::image::Image;
use crate::sampling::SamplerKind;
use crate::scene::Scene;
use crate::vpl::generate::DirectMode;
use crate::vpl::is_diffuse;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// The path tracer's samples per pixel in the pilot: many, as they are cheap, so that its
/// rare bright paths (the tail that dominates its error) are seen.
const PILOT_PATH_SPP: u32 = 64;

/// The pilot image's size for a `w × h` render.
fn pilot_size(w: usize, h: usize) -> (usize, usize) {
    let n = (w * h) as f64;
    scaled(w, h, (n / 64.0).max(1024.0).min(n / 4.0).max(16.0))
}

/// `w × h` scaled on both axes to about `pixels` pixels (at least one a side, at most the
/// image).
fn scaled(w: usize, h: usize, pixels: f64) -> (usize, usize) {
    let s = (pixels / (w * h).max(1) as f64).sqrt();
    (
        ((w as f64 * s).round() as usize).clamp(1, w.max(1)),
        ((h as f64 * s).round() as usize).clamp(1, h.max(1)),
    )
}

/// The share of the pilot image's gather points on surfaces that are not diffuse.
fn glossy_share(scene: &Scene, camera: &Camera) -> f64 {
    let g = GatherSet::one_per_pixel(scene, camera);
    if g.points.is_empty() {
        return 0.0;
    }
    let glossy = g
        .points
        .iter()
        .filter(|p| !is_diffuse(&p.bsdf.bsdf))
        .count();
    glossy as f64 / g.points.len() as f64
}

/// Renders `settings` twice (two seeds): the two images and one render's seconds, in all
/// and the part spent on its virtual lights and trees (the two renders' mean).
fn twice(scene: &Scene, settings: &Settings) -> Option<([Image; 2], f64, f64)> {
    let mut images = Vec::new();
    let (mut all, mut fixed) = (0.0, 0.0);
    for k in 0..2u64 {
        let st = Settings {
            seed: settings.seed ^ (0x9e37_79b9_7f4a_7c15 ^ k),
            ..settings.clone()
        };
        let session = Session::prepare(scene, st).ok()?;
        let t = Instant::now();
        let (film, report) = session
            .render_with_report(&|_| {}, &AtomicBool::new(false))
            .ok()?;
        all += t.elapsed().as_secs_f64();
        if let Some(r) = report {
            fixed += r.generate_seconds + r.tree_seconds;
        }
        images.push(film.rgb);
    }
    let b = images.pop()?;
    let a = images.pop()?;
    Some(([a, b], all / 2.0, fixed / 2.0))
}

/// One pass's relMSE from two independent renders, against the mean of all the pilot's
/// renders (`reference`): E[(a − b)²] is twice a render's variance.
fn pass_rel_mse(pair: &[Image; 2], reference: &[glam::DVec3]) -> f64 {
    let mut e = 0.0;
    for ((a, b), r) in pair[0].pixels.iter().zip(&pair[1].pixels).zip(reference) {
        let d = a.as_dvec3() - b.as_dvec3();
        for c in 0..3 {
            e += d[c] * d[c] / (2.0 * (r[c] * r[c] + 0.01));
        }
    }
    e / (3 * reference.len()).max(1) as f64
}

/// The pilot of `auto` at quality `q` for `settings` on `camera`'s image: None where it
/// does not run (a diffuse scene with few emitters) or measured nothing; else the choice
/// and its note.
pub(super) fn run(
    scene: &Scene,
    settings: &Settings,
    camera: &Camera,
    q: Quality,
) -> Option<(Choice, String)> {
    let (w, h) = (camera.width, camera.height);
    let (pw, ph) = pilot_size(w, h);
    // the variants of direct light: the one given, or virtual lights and, where many
    // emitters light the scene, the emitters themselves
    let emitters = scene
        .lights
        .lights
        .iter()
        .filter(|l| !l.is_infinite())
        .count();
    let mut directs = vec![settings.direct.unwrap_or(DirectMode::Vpl)];
    if settings.direct.is_none() && emitters >= auto::PILOT_MANY_EMITTERS {
        directs.push(DirectMode::Emitters);
    }
    if directs.len() == 1
        && glossy_share(scene, &camera.with_resolution(pw, ph)) < auto::PILOT_GLOSSY_SHARE
    {
        return None;
    }
    // a time budget pays for its pilot: that pilots the cheapest level (the choice is by
    // error per ray, much the same at every level); a quality pilots its own level, whose
    // error it must predict
    let timed = settings.time.is_some();
    let preset = if timed { Quality::Preview } else { q }.preset();
    let base = Settings {
        resolution: Some((pw, ph)),
        sampler: Some(SamplerKind::Sobol),
        time: None,
        passes: None,
        ..settings.clone()
    };
    let mut renders = Vec::new();
    for &d in &directs {
        let mut one_pass = preset.options();
        one_pass.lights.passes = 1;
        auto::set_direct(&mut one_pass, d);
        let many = Settings {
            method: Method::ManyLight(one_pass),
            spp: Some(preset.gather),
            ..base.clone()
        };
        renders.push(twice(scene, &many)?);
    }
    let path = Settings {
        method: Method::Path,
        spp: Some(PILOT_PATH_SPP),
        ..base
    };
    let (path_img, path_s, _) = twice(scene, &path)?;
    let all: Vec<&[Image; 2]> = renders.iter().map(|r| &r.0).chain([&path_img]).collect();
    let reference: Vec<glam::DVec3> = (0..pw * ph)
        .map(|i| {
            all.iter()
                .map(|p| p[0].pixels[i].as_dvec3() + p[1].pixels[i].as_dvec3())
                .sum::<glam::DVec3>()
                / (2 * all.len()) as f64
        })
        .collect();
    let scale = (w * h) as f64 / (pw * ph) as f64;
    let many_runs: Vec<(DirectMode, PilotRun)> = directs
        .iter()
        .zip(&renders)
        .map(|(&d, (img, s, fixed))| {
            (
                d,
                PilotRun {
                    pass_cost: fixed + (s - fixed).max(0.0) * scale,
                    pass_rel_mse: pass_rel_mse(img, &reference),
                    spp: preset.gather,
                },
            )
        })
        .collect();
    let path_run = PilotRun {
        pass_cost: path_s * scale,
        pass_rel_mse: pass_rel_mse(&path_img, &reference),
        spp: PILOT_PATH_SPP,
    };
    Some(auto::choose(&many_runs, preset.passes, &path_run, timed))
}

/// Seconds the first pass of a time budget (`spp` gather points per pixel, `lights`
/// virtual lights, level `q`'s cut) takes on `camera`'s image:
/// its fixed part (lights, trees) and its part per pixel, from one render of the middle of
/// the image (a sixteenth of it, at least 1024 pixels) at the image's own pixel density —
/// a smaller image of the whole view would cost more per pixel, its neighbouring gather
/// points too far apart to share their cuts. That render stops after `limit` seconds (the
/// pass is then taken as endless). None where it could not be measured.
pub(super) fn first_pass_seconds(
    scene: &Scene,
    settings: &Settings,
    camera: &Camera,
    q: Quality,
    spp: u32,
    lights: usize,
    limit: f64,
) -> Option<f64> {
    let (w, h) = (camera.width, camera.height);
    let n = (w * h) as f64;
    let (cw, ch) = scaled(w, h, (n / 16.0).max(1024.0).min(n));
    let mut one = q.preset().options();
    one.lights.passes = 1;
    one.lights.vpls = lights;
    let st = Settings {
        method: Method::ManyLight(one),
        resolution: None,
        spp: Some(spp),
        sampler: Some(SamplerKind::Sobol),
        time: None,
        passes: None,
        ..settings.clone()
    };
    let mut session = Session::prepare(scene, st).ok()?;
    session.camera = camera.center_crop(cw, ch);
    let t = Instant::now();
    // a sixteenth of the pass that takes longer than `limit` tells enough: it is stopped
    let stop = AtomicBool::new(false);
    let watch = |_: &super::Progress| {
        if t.elapsed().as_secs_f64() > limit {
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let (film, report) = session.render_with_report(&watch, &stop).ok()?;
    if film.cancelled {
        return Some(f64::INFINITY);
    }
    let all = t.elapsed().as_secs_f64();
    let fixed = report.map_or(0.0, |r| r.generate_seconds + r.tree_seconds);
    Some(fixed + (all - fixed).max(0.0) * n / (cw * ch) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pilot_image_is_about_a_64th_and_never_degenerate() {
        assert_eq!(pilot_size(1280, 720), (160, 90));
        let (w, h) = pilot_size(256, 256);
        assert_eq!((w, h), (32, 32)); // 1024 pixels, the least
        let (w, h) = pilot_size(32, 24);
        assert!(w * h <= 32 * 24 / 4 + 8 && w >= 4 && h >= 4, "{w}x{h}");
        assert_eq!(pilot_size(1, 1), (1, 1));
    }
}
