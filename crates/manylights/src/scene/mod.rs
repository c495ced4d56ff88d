//! Scenes, loaded in three stages (after Mitsuba's parser and pbrt's scene entities):
//!
//! 1. **parse** a file into plain description structs that keep file:line ([`desc`];
//!    one module per format: [`mitsuba`], [`obj`], [`ply`], [`gltf`], [`pbrt`]);
//! 2. **validate** — resolve names, reject bad values, report unknown or unused
//!    parameters as warnings with their location;
//! 3. **instantiate** the immutable runtime [`Scene`] ([`build`]): world-space meshes, BVH,
//!    lights and light sampler, camera.
//!
//! Every format feeds the same [`desc::SceneDesc`], so every integrator works on every format.

pub mod build;
pub mod desc;
pub mod gltf;
pub mod ies;
pub mod mitsuba;
pub mod obj;
pub mod openings;
pub mod pbrt;
pub mod ply;

pub use desc::SceneDesc;

use crate::camera::Camera;
use crate::geometry::{Geometry, Ray, SurfaceInteraction};
use crate::light::Lights;
use crate::material::Material;
use crate::sampling::SamplerKind;
use std::fmt;
use std::path::{Path, PathBuf};

/// A place in a scene file.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Location {
    pub file: PathBuf,
    /// 1-based; 0 when unknown.
    pub line: u32,
}

impl Location {
    pub fn new(file: &Path, line: u32) -> Location {
        Location {
            file: file.to_path_buf(),
            line,
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}", self.file.display(), self.line)
        } else {
            write!(f, "{}", self.file.display())
        }
    }
}

/// Something the loader could not honour exactly, with where it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    pub loc: Option<Location>,
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.loc {
            Some(l) => write!(f, "{l}: {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{loc}: {message}")]
    Syntax { loc: Location, message: String },
    #[error("{loc}: {message}")]
    Invalid { loc: Location, message: String },
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{0}")]
    Other(String),
}

impl SceneError {
    pub fn invalid(loc: &Location, message: impl Into<String>) -> SceneError {
        SceneError::Invalid {
            loc: loc.clone(),
            message: message.into(),
        }
    }
    pub fn io(path: &Path, e: impl fmt::Display) -> SceneError {
        SceneError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

/// Integrator settings a scene file asks for (the CLI may override them).
#[derive(Clone, Debug, PartialEq)]
pub struct IntegratorSettings {
    /// Name as given (`path`, `direct`, …).
    pub name: String,
    /// Longest path in segments (Mitsuba's `max_depth`; -1 = unlimited).
    pub max_depth: i32,
    /// Depth at which Russian roulette starts.
    pub rr_depth: i32,
    /// Do not show emitters seen directly by the camera.
    pub hide_emitters: bool,
    /// The sampler the scene names (Mitsuba's `<sampler type>`, pbrt's `Sampler`): its
    /// independent one as [`SamplerKind::Independent`], every stratified or
    /// low-discrepancy one as our Owen-scrambled Sobol. `None` where it names none; the
    /// renderer then uses Sobol.
    pub sampler: Option<SamplerKind>,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings {
            name: "path".into(),
            max_depth: -1,
            rr_depth: 5,
            hide_emitters: false,
            sampler: None,
        }
    }
}

/// The sampler a scene file's sampler name stands for (Mitsuba's or pbrt's names): the
/// independent one is ours, and every stratified or low-discrepancy one (Sobol, Halton,
/// (0,2)-sequences, multi-jittered, orthogonal arrays, pmj02bn) is rendered with our
/// Owen-scrambled Sobol, one of their kind. A name we do not know gets a warning and the
/// renderer's default.
pub(crate) fn sampler_kind(name: &str) -> (Option<SamplerKind>, Option<String>) {
    match name {
        "independent" => (Some(SamplerKind::Independent), None),
        "sobol" | "zsobol" | "paddedsobol" | "ldsampler" | "stratified" | "multijitter"
        | "orthogonal" | "halton" | "pmj02bn" => (Some(SamplerKind::Sobol), None),
        _ => (
            None,
            Some(format!(
                "unknown sampler '{name}'; rendering with the Owen-scrambled Sobol sampler"
            )),
        ),
    }
}

/// Counts and sizes of what a scene holds (for `manylights info`).
#[derive(Clone, Debug, Default)]
pub struct SceneStats {
    pub load_seconds: f64,
    pub build_seconds: f64,
    pub triangles: usize,
    pub instanced_triangles: usize,
    pub meshes: usize,
    /// Meshes whose material has a normal map (they carry tangents).
    pub normal_mapped_meshes: usize,
    /// Meshes whose material cuts them out (alpha-tested during traversal).
    pub alpha_tested_meshes: usize,
    pub instances: usize,
    pub materials_by_type: Vec<(String, usize)>,
    pub lights_by_type: Vec<(String, usize)>,
    pub texture_bytes: usize,
    pub geometry_bytes: usize,
}

/// The runtime scene: immutable, shared by all threads.
pub struct Scene {
    pub source: PathBuf,
    pub geometry: Geometry,
    pub materials: Vec<Material>,
    pub lights: Lights,
    pub camera: Camera,
    pub spp: u32,
    pub integrator: IntegratorSettings,
    pub warnings: Vec<Warning>,
    pub stats: SceneStats,
}

impl Scene {
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray) -> Option<SurfaceInteraction> {
        let hit = self.geometry.intersect(ray)?;
        let mut si = self.geometry.interaction(ray, &hit);
        // normal maps change the shading frame here, where every integrator's hits pass
        if let Some(nm) = &self.materials[si.material.0 as usize].normal_map {
            si.sh = self.normal_mapped_frame(si, nm);
        }
        Some(si)
    }

    /// The shading frame of `si` with its normal map applied. Out of line and on a copy,
    /// so that no reference to the caller's interaction is taken: the inlined path tracer
    /// then keeps it in registers, instead of copying it from slot to slot with wide loads
    /// that wait on the narrow stores just made (failed store-to-load forwardings).
    #[inline(never)]
    fn normal_mapped_frame(
        &self,
        mut si: SurfaceInteraction,
        nm: &crate::material::NormalMap,
    ) -> crate::math::Frame {
        self.geometry.apply_normal_map(&mut si, nm);
        si.sh
    }

    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.geometry.occluded(ray)
    }

    #[inline]
    pub fn material(&self, si: &SurfaceInteraction) -> &Material {
        &self.materials[si.material.0 as usize]
    }

    /// The BSDF at a hit, in its shading frame.
    #[inline(always)]
    pub fn bsdf(&self, si: &SurfaceInteraction) -> crate::material::SurfaceBsdf<'_> {
        let m = self.material(si);
        crate::material::SurfaceBsdf::new(si.sh, m.bsdf_at(si.uv), m.two_sided)
    }
}

/// Options for loading: `$name` parameter values (Mitsuba `-D`), and whether to keep going
/// past recoverable problems (always, with warnings) — kept as a struct so formats can grow.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    pub params: Vec<(String, String)>,
    /// Do not add the uniform white sky that lights files without emitters (glTF).
    pub no_default_sky: bool,
    /// Camera to use by name, for formats with several (glTF: the camera's or its node's
    /// name); the first one when unset.
    pub camera: Option<String>,
    /// Light the scene by this sun and sky instead of its own environment and distant
    /// lights (the CLI's `--sun`/`--sky`, for any format).
    pub daylight: Option<crate::light::sunsky::SunSky>,
}

/// Replaces the environment, constant, distant and daylight emitters of `desc` by `sky`
/// (its local lights stay), saying so in a warning when it removes any.
pub fn set_daylight(desc: &mut SceneDesc, sky: crate::light::sunsky::SunSky) {
    use desc::LightDesc as L;
    let before = desc.lights.len();
    desc.lights.retain(|l| {
        !matches!(
            l,
            L::Envmap { .. } | L::Constant { .. } | L::Directional { .. } | L::SunSky(_)
        )
    });
    let mut removed = before - desc.lights.len();
    // the white sky a loader added for want of emitters is no light of the scene's
    let n = desc.warnings.len();
    desc.warnings.retain(|w| {
        w.message != desc::DEFAULT_SKY_WARNING && w.message != gltf::GLTF_SKY_WITH_EMISSION
    });
    removed = removed.saturating_sub(n - desc.warnings.len());
    if removed > 0 {
        desc.warn(
            None,
            format!("daylight (--sun/--sky) replaces the scene's {removed} environment/distant light(s)"),
        );
    }
    desc.lights.push(L::SunSky(sky));
}

/// Loads a scene file of any supported format (by extension) into its description.
pub fn load_desc(path: &Path, opts: &LoadOptions) -> Result<SceneDesc, SceneError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !path.exists() {
        return Err(SceneError::io(path, "file not found"));
    }
    if path.is_dir() {
        return Err(SceneError::io(path, "is a directory, not a scene file"));
    }
    let mut desc = match ext.as_str() {
        "xml" => mitsuba::load(path, opts),
        "obj" => obj::load_scene(path),
        "ply" => ply::load_scene(path),
        "gltf" | "glb" => gltf::load(path, opts),
        "pbrt" => pbrt::load(path, opts),
        _ => Err(SceneError::io(
            path,
            format!(
                "unknown scene format '.{ext}' (supported: .xml (Mitsuba 0.6/3), .obj, .ply, \
                 .gltf/.glb (glTF 2.0), .pbrt (pbrt-v4))"
            ),
        )),
    }?;
    if let Some(sky) = &opts.daylight {
        set_daylight(&mut desc, sky.clone());
    }
    Ok(desc)
}

/// Loads and instantiates a scene.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Scene, SceneError> {
    let t0 = std::time::Instant::now();
    let desc = load_desc(path, opts)?;
    let load_seconds = t0.elapsed().as_secs_f64();
    let mut scene = build::build(desc)?;
    scene.stats.load_seconds = load_seconds;
    Ok(scene)
}
