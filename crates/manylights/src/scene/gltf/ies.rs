//! EXT_lights_ies (NVIDIA/PTC vendor extension): IES profiles listed at the top level
//! (`uri`, a data URI or a `bufferView` of type `application/x-ies-lm-63`) and placed by
//! nodes (`light`, `multiplier`, `color` clamped to [0, 1]). The profile's aim, its
//! (0°, 0°), points down the node's −z, its 0° plane along the node's +x, type C's 90°
//! plane along +y (counter-clockwise about the aim, as the extension says); the node's
//! scale does not change the intensity, taken as KHR_lights_punctual's candela are
//! ([`super::PHOTOMETRIC_TO_RADIOMETRIC`]).

use super::material::Resource;
use super::Loader;
use crate::light::Profile;
use crate::math::Frame;
use crate::scene::desc::LightDesc;
use crate::scene::ies::Ies;
use crate::scene::SceneError;
use glam::{Mat4, Vec3};
use gltf::json::Value;
use std::path::Path;
use std::sync::Arc;

pub(super) const EXTENSION: &str = "EXT_lights_ies";

impl Loader<'_> {
    /// The fixture node `n` places, if it names one.
    pub(super) fn ies_node(&mut self, n: &gltf::Node, world: Mat4) -> Result<(), SceneError> {
        let Some(ext) = n.extension_value(EXTENSION) else {
            return Ok(());
        };
        let what = format!("node {} {EXTENSION}", n.index());
        let index = ext
            .get("light")
            .and_then(Value::as_u64)
            .ok_or_else(|| self.err(format!("{what}: \"light\" must be a profile index")))?
            as usize;
        let multiplier = match ext.get("multiplier") {
            None => 1.0,
            Some(v) => match v.as_f64() {
                Some(m) if m >= 0.0 && m.is_finite() => m as f32,
                _ => {
                    return Err(self.err(format!(
                        "{what}: \"multiplier\" must be a non-negative number"
                    )))
                }
            },
        };
        let color = match ext.get("color") {
            None => Vec3::ONE,
            Some(v) => {
                let c: Option<Vec<f32>> = v.as_array().filter(|a| a.len() == 3).map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_f64().map(|x| x as f32))
                        .collect()
                });
                match c {
                    Some(c) if c.len() == 3 && c.iter().all(|x| x.is_finite()) => {
                        Vec3::new(c[0], c[1], c[2]).clamp(Vec3::ZERO, Vec3::ONE)
                    }
                    _ => return Err(self.err(format!("{what}: \"color\" must be three numbers"))),
                }
            }
        };
        let profile = self.ies_profile(index, &what)?;
        let axis = |v: Vec3| world.transform_vector3(v);
        let Some(frame) = Frame::from_axes(axis(Vec3::X), -axis(Vec3::Y), -axis(Vec3::Z)) else {
            self.warn(format!("{what}: degenerate transform; skipped"));
            return Ok(());
        };
        self.desc.lights.push(LightDesc::Profiled {
            position: world.transform_point3(Vec3::ZERO),
            frame,
            scale: color * multiplier * super::PHOTOMETRIC_TO_RADIOMETRIC,
            profile,
        });
        Ok(())
    }

    /// Profile `index` of the top-level list, read once.
    fn ies_profile(&mut self, index: usize, what: &str) -> Result<Arc<Profile>, SceneError> {
        if let Some(p) = self.ies.get(&index) {
            return Ok(p.clone());
        }
        let entry = self
            .doc
            .extension_value(EXTENSION)
            .and_then(|e| e.get("lights"))
            .and_then(Value::as_array)
            .and_then(|l| l.get(index))
            .ok_or_else(|| {
                self.err(format!(
                    "{what}: profile {index} is not in the top-level {EXTENSION} lights"
                ))
            })?;
        let source = format!("{EXTENSION} light {index}");
        let uri = entry.get("uri").and_then(Value::as_str);
        let view = entry
            .get("bufferView")
            .and_then(Value::as_u64)
            .map(|v| v as usize);
        let mut warnings = Vec::new();
        let ies = match self.resource(&source, uri, view)? {
            Resource::File(file) => Ies::read(&file, &mut warnings)?,
            Resource::Bytes(bytes) => {
                let name = format!("{} ({source})", self.path.display());
                Ies::parse(
                    &String::from_utf8_lossy(&bytes),
                    Path::new(&name),
                    &mut warnings,
                )?
            }
        };
        self.desc.warnings.extend(warnings);
        let p = Arc::new(ies.profile());
        self.ies.insert(index, p.clone());
        Ok(p)
    }
}
