//! Shared helpers of the integration tests.
#![allow(dead_code)]

pub mod pair;
pub mod profiled;
pub mod quad;

use manylights::image::Image;
use manylights::reference::PathTracer;
use manylights::render::{render, Integrator, RenderResult, RenderSettings};
use manylights::scene::{self, LoadOptions, Scene};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn load(rel: &str) -> Scene {
    scene::load(&repo().join(rel), &LoadOptions::default()).expect("scene loads")
}

pub fn reference(rel: &str) -> Image {
    Image::read(&repo().join(rel), false).expect("reference reads")
}

pub fn render_with(
    scene: &Scene,
    integrator: &dyn Integrator,
    spp: u32,
    seed: u64,
) -> RenderResult {
    let settings = RenderSettings {
        spp,
        seed,
        ..Default::default()
    };
    render(
        scene,
        integrator,
        &settings,
        &|_, _| {},
        &AtomicBool::new(false),
    )
    .expect("render")
}

pub fn path_trace(scene: &Scene, spp: u32, seed: u64) -> RenderResult {
    render_with(scene, &PathTracer::from_scene(scene), spp, seed)
}
