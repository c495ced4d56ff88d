//! Mitsuba scene files (versions 0.6 and 3.x) → [`SceneDesc`].
//!
//! Supported: `integrator` (path, direct; ours by name), `sensor` perspective/thinlens with
//! `film` hdrfilm/ldrfilm, `rfilter` box/tent/gaussian and `sampler` sample_count; shapes
//! obj, ply, rectangle, cube, sphere, disk, cylinder, shapegroup/instance; bsdfs diffuse,
//! conductor, roughconductor, plastic, roughplastic, dielectric, thindielectric,
//! roughdielectric, twosided, null, mask, normalmap, bumpmap, blendbsdf and 0.6's
//! roughdiffuse; emitters area, point, spot (either with an IES file as
//! `filename`: [`crate::scene::ies`]), directional, envmap, constant;
//! textures bitmap, checkerboard; `<default>`/`$param`, `<ref>`, `<include>` and transforms.
//! Anything else — an unknown plugin, an unused parameter — is a warning with file:line.

mod daylight;
mod material;
mod props;
mod shape;
pub mod xml;

use self::props::Props;
use self::xml::Element;
use super::desc::{CameraDesc, FilmDesc, SceneDesc};
use super::{LoadOptions, Location, SceneError, Warning};
use crate::camera::{FovAxis, PixelFilter};
use crate::geometry::MaterialId;
use crate::image::Image;
use crate::material::Texture;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Integrators we implement, by the name a scene or the CLI uses.
pub const KNOWN_INTEGRATORS: &[&str] = &["path", "direct"];

struct Loader<'a> {
    desc: SceneDesc,
    ids: HashMap<String, &'a Element>,
    materials: HashMap<String, MaterialId>,
    textures: HashMap<String, Texture>,
    images: HashMap<(PathBuf, bool), Arc<Image>>,
    /// IES files read, shared by the fixtures that name them.
    ies: HashMap<PathBuf, Arc<crate::light::Profile>>,
    groups: HashMap<String, usize>,
    default_material: Option<MaterialId>,
    black_material: Option<MaterialId>,
    /// A Mitsuba 3 file (not 0.x): frames of version-dependent plugins differ.
    v3: bool,
}

fn register_ids<'a>(
    el: &'a Element,
    ids: &mut HashMap<String, &'a Element>,
    warnings: &mut Vec<Warning>,
) {
    for c in &el.children {
        if c.tag != "ref" {
            if let Some(id) = c.attr("id") {
                if ids.insert(id.to_string(), c).is_some() {
                    warnings.push(Warning {
                        loc: Some(c.loc.clone()),
                        message: format!("id '{id}' is defined twice; the last definition is used"),
                    });
                }
            }
        }
        register_ids(c, ids, warnings);
    }
}

pub fn load(path: &Path, opts: &LoadOptions) -> Result<SceneDesc, SceneError> {
    let parsed = xml::parse(path, &opts.params)?;
    let root = &parsed.root;
    let mut desc = SceneDesc {
        source: path.to_path_buf(),
        spp: 16,
        ..Default::default()
    };
    let mut ids = HashMap::new();
    register_ids(root, &mut ids, &mut desc.warnings);
    let mut l = Loader {
        desc,
        ids,
        materials: HashMap::new(),
        textures: HashMap::new(),
        images: HashMap::new(),
        ies: HashMap::new(),
        groups: HashMap::new(),
        default_material: None,
        black_material: None,
        v3: parsed.version_major >= 2,
    };
    let mut have_sensor = false;
    for c in &root.children {
        match c.tag.as_str() {
            "integrator" => l.integrator(c)?,
            "sensor" => {
                if have_sensor {
                    l.warn(&c.loc, "only the first <sensor> is used");
                    continue;
                }
                have_sensor = true;
                l.sensor(c)?;
            }
            "shape" => l.shape(c, None)?,
            "emitter" => l.emitter(c)?,
            "bsdf" | "texture" => {
                if c.attr("id").is_none() {
                    l.warn(
                        &c.loc,
                        format!("<{}> at scene level without an id is never used", c.tag),
                    );
                }
            }
            "medium" | "phase" | "volume" => l.warn(
                &c.loc,
                format!("participating media are not supported: <{}> ignored", c.tag),
            ),
            other => l.warn(&c.loc, format!("unknown element <{other}> ignored")),
        }
    }
    if !have_sensor {
        l.warn(
            &root.loc,
            "no <sensor>: using Mitsuba's default camera at the origin looking down +z",
        );
    }
    Ok(l.desc)
}

impl<'a> Loader<'a> {
    fn warn(&mut self, loc: &Location, msg: impl Into<String>) {
        self.desc.warn(Some(loc.clone()), msg);
    }

    fn finish(&mut self, p: Props) {
        p.finish(&mut self.desc.warnings);
    }

    fn resolve(&self, r: &Element) -> Result<&'a Element, SceneError> {
        let id = r
            .attr("id")
            .ok_or_else(|| SceneError::invalid(&r.loc, "<ref> needs an id"))?;
        self.ids
            .get(id)
            .copied()
            .ok_or_else(|| SceneError::invalid(&r.loc, format!("reference to unknown id '{id}'")))
    }

    // ----------------------------------------------------------------- integrator, sensor

    fn integrator(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "integrator");
        let ty = p.ty().to_string();
        let s = &mut self.desc.integrator;
        s.name = ty.clone();
        match ty.as_str() {
            "path" | "direct" => {
                s.max_depth = p.int("max_depth", if ty == "direct" { 2 } else { -1 })? as i32;
                s.rr_depth = p.int("rr_depth", 5)? as i32;
                s.hide_emitters = p.bool("hide_emitters", false)?;
                p.ignore(&[
                    "strict_normals",
                    "emitter_samples",
                    "bsdf_samples",
                    "samples_per_pass",
                ]);
                if ty == "direct" {
                    s.max_depth = 2;
                }
                self.finish(p);
            }
            "aov" | "moment" => {
                let inner = p.children("integrator");
                match inner.first() {
                    Some(i) => {
                        let loc = el.loc.clone();
                        self.warn(
                            &loc,
                            format!(
                                "integrator '{ty}' is not supported; using its nested integrator"
                            ),
                        );
                        self.integrator(i)?;
                    }
                    None => {
                        let loc = el.loc.clone();
                        self.warn(
                            &loc,
                            format!("integrator '{ty}' is not supported; using path"),
                        );
                        self.desc.integrator.name = "path".into();
                    }
                }
            }
            _ => {
                // Keep the depth settings everyone shares; the rest belongs to an
                // integrator we do not have.
                s.max_depth = p.int("max_depth", -1)? as i32;
                s.rr_depth = p.int("rr_depth", 5)? as i32;
                s.name = "path".into();
                let loc = el.loc.clone();
                self.warn(
                    &loc,
                    format!("integrator '{ty}' is not available; using the path tracer"),
                );
            }
        }
        Ok(())
    }

    fn sensor(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "sensor");
        let ty = p.ty().to_string();
        if !matches!(ty.as_str(), "perspective" | "thinlens") {
            return Err(SceneError::invalid(
                &el.loc,
                format!("sensor type '{ty}' is not supported (perspective, thinlens)"),
            ));
        }
        let mut cam = CameraDesc {
            to_world: p.transform("to_world")?.unwrap_or_default(),
            near_clip: p.float("near_clip", 1e-2)?,
            far_clip: p.float("far_clip", 1e4)?,
            ..Default::default()
        };
        cam.fov_axis = match p.string("fov_axis") {
            None => FovAxis::X,
            Some((s, l)) => match s.as_str() {
                "x" => FovAxis::X,
                "y" => FovAxis::Y,
                "diagonal" => FovAxis::Diagonal,
                "smaller" => FovAxis::Smaller,
                "larger" => FovAxis::Larger,
                _ => return Err(SceneError::invalid(&l, format!("unknown fov_axis '{s}'"))),
            },
        };
        if p.has("fov") {
            cam.fov_deg = p.float("fov", 39.3077)?;
        } else if let Some((fl, l)) = p.string("focal_length") {
            let mm: f32 = fl.trim_end_matches("mm").trim().parse().map_err(|_| {
                SceneError::invalid(&l, format!("focal_length '{fl}' is not a length in mm"))
            })?;
            cam.fov_deg = 2.0 * (36.0 / (2.0 * mm)).atan().to_degrees();
            cam.fov_axis = FovAxis::X;
        }
        if !(cam.fov_deg > 0.0 && cam.fov_deg < 180.0) {
            return Err(SceneError::invalid(
                &el.loc,
                format!("fov {} is outside (0, 180) degrees", cam.fov_deg),
            ));
        }
        if !(cam.near_clip >= 0.0 && cam.far_clip > cam.near_clip) {
            return Err(SceneError::invalid(
                &el.loc,
                "need 0 <= near_clip < far_clip",
            ));
        }
        if ty == "thinlens" {
            cam.lens_radius = p.float("aperture_radius", 0.03)?;
            cam.focus_distance = p.float("focus_distance", 1.0)?;
            if cam.lens_radius < 0.0 || cam.focus_distance <= 0.0 {
                return Err(SceneError::invalid(
                    &el.loc,
                    "aperture_radius must be >= 0 and focus_distance > 0",
                ));
            }
        }
        let open = p.float("shutter_open", 0.0)?;
        let close = p.float("shutter_close", 0.0)?;
        if close > open {
            let loc = el.loc.clone();
            self.warn(&loc, "motion blur (shutter_open/close) is not supported; rendering at the shutter opening");
        }
        self.desc.camera = cam;
        for f in p.children("film") {
            self.film(f)?;
        }
        for s in p.children("sampler") {
            let sp = Props::new(s, "sampler");
            let (kind, substitute) = super::sampler_kind(s.attr("type").unwrap_or(""));
            if let Some(why) = substitute {
                self.warn(&s.loc, why);
            }
            self.desc.integrator.sampler = kind;
            let n = sp.int("sample_count", 4)?;
            if n <= 0 || n > 1 << 24 {
                return Err(SceneError::invalid(
                    &s.loc,
                    format!("sample_count {n} is out of range (1..2^24)"),
                ));
            }
            self.desc.spp = n as u32;
            sp.ignore(&[
                "seed",
                "jitter",
                "scramble",
                "dimension",
                "strength",
                "resolution",
            ]);
            self.finish(sp);
        }
        self.finish(p);
        Ok(())
    }

    fn film(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "film");
        let w = p.int("width", 768)?;
        let h = p.int("height", 576)?;
        if w <= 0 || h <= 0 {
            return Err(SceneError::invalid(
                &el.loc,
                format!("film size {w}x{h} has no pixels"),
            ));
        }
        let mut film = FilmDesc {
            width: w as usize,
            height: h as usize,
            loc: Some(el.loc.clone()),
            ..Default::default()
        };
        p.ignore(&[
            "pixel_format",
            "component_format",
            "file_format",
            "banner",
            "high_quality_edges",
            "gamma",
            "attach_log",
            "tonemap_method",
            "exposure",
            "sample_border",
            "compensate",
        ]);
        if p.has("crop_width") || p.has("crop_offset_x") {
            let loc = el.loc.clone();
            self.warn(
                &loc,
                "film crop windows are not supported; rendering the full frame",
            );
            p.ignore(&[
                "crop_width",
                "crop_height",
                "crop_offset_x",
                "crop_offset_y",
            ]);
        }
        for rf in p.children("rfilter") {
            let rp = Props::new(rf, "rfilter");
            film.filter = match rp.ty() {
                "box" => PixelFilter::Box { radius: 0.5 },
                "tent" => PixelFilter::Tent {
                    radius: rp.float("radius", 1.0)?,
                },
                "gaussian" => PixelFilter::Gaussian {
                    stddev: rp.float("stddev", 0.5)?,
                },
                other => {
                    let loc = rf.loc.clone();
                    let other = other.to_string();
                    self.warn(
                        &loc,
                        format!("pixel filter '{other}' is not supported; using gaussian"),
                    );
                    PixelFilter::Gaussian { stddev: 0.5 }
                }
            };
            self.finish(rp);
        }
        self.finish(p);
        self.desc.film = film;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
