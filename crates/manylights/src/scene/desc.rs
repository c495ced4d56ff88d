//! Format-independent scene description: what a loader produces and the builder consumes.

use super::{IntegratorSettings, Location, Warning};
use crate::camera::{FovAxis, PixelFilter};
use crate::geometry::{MaterialId, Mesh};
use crate::image::Image;
use crate::light::AreaEmission;
use crate::material::Material;
use crate::math::{Rgb, Transform};
use glam::Vec3;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Clone, Debug)]
pub struct CameraDesc {
    pub to_world: Transform,
    pub fov_deg: f32,
    pub fov_axis: FovAxis,
    pub near_clip: f32,
    pub far_clip: f32,
    pub lens_radius: f32,
    pub focus_distance: f32,
}

impl Default for CameraDesc {
    fn default() -> Self {
        CameraDesc {
            to_world: Transform::IDENTITY,
            fov_deg: 39.3077,
            fov_axis: FovAxis::X,
            near_clip: 1e-2,
            far_clip: 1e4,
            lens_radius: 0.0,
            focus_distance: 1.0,
        }
    }
}

#[derive(Clone, Debug)]
pub struct FilmDesc {
    pub width: usize,
    pub height: usize,
    pub filter: PixelFilter,
    pub loc: Option<Location>,
}

impl Default for FilmDesc {
    fn default() -> Self {
        FilmDesc {
            width: 768,
            height: 576,
            // Mitsuba 3's default reconstruction filter
            filter: PixelFilter::Gaussian { stddev: 0.5 },
            loc: None,
        }
    }
}

/// One mesh with its placement, material and emission.
#[derive(Clone, Debug)]
pub struct ShapeDesc {
    pub mesh: Mesh,
    pub to_world: Transform,
    pub material: MaterialId,
    pub emission: Option<AreaEmission>,
    /// The analytic shape `mesh` tessellates, where the loader made it from one with its
    /// normals outwards: an emitting one becomes one light (see [`Analytic`]).
    pub analytic: Option<Analytic>,
    pub loc: Option<Location>,
}

/// Rings of a loader's tessellation of an analytic sphere.
pub const SPHERE_RINGS: u32 = 48;

impl ShapeDesc {
    /// The shape's triangles in its own space: its mesh, or, where a loader left that out
    /// for a sphere lamp (one light, whose triangles the build shares among all lamps of a
    /// material: see [`ShapeDesc::is_world_lamp`]), the sphere tessellated now.
    pub fn tessellated(&self) -> std::borrow::Cow<'_, Mesh> {
        match self.analytic {
            Some(Analytic::Sphere { center, radius }) if self.mesh.indices.is_empty() => {
                let mut m = crate::geometry::shapes::sphere(center, radius, SPHERE_RINGS);
                m.name = self.mesh.name.clone();
                m.material = self.mesh.material;
                std::borrow::Cow::Owned(m)
            }
            _ => std::borrow::Cow::Borrowed(&self.mesh),
        }
    }

    /// Whether this shape, placed in the world (not in a group), becomes one light whose
    /// triangles the build makes itself: a loader need not tessellate it.
    pub fn is_world_lamp(&self) -> bool {
        super::build::lamp(&self.emission, self.analytic, &self.to_world).is_some()
    }
}

/// An analytic shape, in the space of its mesh (before the shape's `to_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Analytic {
    Sphere {
        center: Vec3,
        radius: f32,
    },
    /// The disk `shapes::disk(DISK_SEGMENTS)` tessellates, centre + cos φ·`a` + sin φ·`b`
    /// (its normal a × b).
    Disk {
        center: Vec3,
        a: Vec3,
        b: Vec3,
    },
    /// The open cylinder `shapes::cylinder` tessellates with `light::cylinder::SEGMENTS`
    /// sides, normals outwards.
    Cylinder(crate::light::cylinder::Cylinder),
}

impl Analytic {
    /// The same shape after `xf`, if `xf` keeps it one (a similarity, for a sphere).
    pub fn transformed(&self, xf: &Transform) -> Option<Analytic> {
        match *self {
            Analytic::Sphere { center, radius } => {
                let s = xf.uniform_scale()?;
                Some(Analytic::Sphere {
                    center: xf.point(center),
                    radius: radius * s,
                })
            }
            Analytic::Disk { center, a, b } => {
                let (a, b) = radii(xf, a, b)?;
                Some(Analytic::Disk {
                    center: xf.point(center),
                    a,
                    b,
                })
            }
            Analytic::Cylinder(c) => {
                let (a, b) = radii(xf, c.a, c.b)?;
                Some(Analytic::Cylinder(crate::light::cylinder::Cylinder {
                    base: xf.point(c.base),
                    a,
                    b,
                    h: xf.vector(c.h),
                }))
            }
        }
    }
}

/// The radius vectors `a`, `b` of a disk's or cylinder's circle (its normal or axis
/// along a × b) after similarity `xf`, None for any other transform. A mirror swaps them,
/// so that a × b stays on the side its loader turned the winding back to; the swapped pair
/// has the same polygon corners (their count is a multiple of four).
fn radii(xf: &Transform, a: Vec3, b: Vec3) -> Option<(Vec3, Vec3)> {
    xf.uniform_scale()?;
    let (a, b) = (xf.vector(a), xf.vector(b));
    Some(if xf.swaps_handedness() {
        (b, a)
    } else {
        (a, b)
    })
}

/// A set of shapes placed several times (Mitsuba `shapegroup`, pbrt object).
#[derive(Clone, Debug)]
pub struct GroupDesc {
    pub name: String,
    pub shapes: Vec<ShapeDesc>,
}

#[derive(Clone, Debug)]
pub struct InstanceDesc {
    pub group: usize,
    pub to_world: Transform,
}

#[derive(Clone, Debug)]
pub enum LightDesc {
    Point {
        position: Vec3,
        intensity: Rgb,
    },
    Spot {
        to_world: Transform,
        intensity: Rgb,
        cutoff_deg: f32,
        beam_width_deg: f32,
    },
    Directional {
        direction: Vec3,
        irradiance: Rgb,
    },
    Envmap {
        image: Arc<Image>,
        to_world: Transform,
        scale: f32,
    },
    Constant {
        radiance: Rgb,
    },
    /// Sun and sky (Hošek–Wilkie): the sky becomes an environment map, the sun a disk.
    SunSky(crate::light::sunsky::SunSky),
    /// A goniometric or projection light: intensity `scale` × the profile, in `frame`
    /// (the profile's local axes in world space).
    Profiled {
        position: Vec3,
        frame: crate::math::Frame,
        scale: Rgb,
        profile: Arc<crate::light::Profile>,
    },
}

#[derive(Clone, Debug, Default)]
pub struct SceneDesc {
    pub source: PathBuf,
    pub camera: CameraDesc,
    pub film: FilmDesc,
    pub integrator: IntegratorSettings,
    pub spp: u32,
    pub materials: Vec<Material>,
    pub shapes: Vec<ShapeDesc>,
    pub groups: Vec<GroupDesc>,
    pub instances: Vec<InstanceDesc>,
    pub lights: Vec<LightDesc>,
    pub warnings: Vec<Warning>,
}

impl SceneDesc {
    pub fn warn(&mut self, loc: Option<Location>, message: impl Into<String>) {
        self.warnings.push(Warning {
            loc,
            message: message.into(),
        });
    }

    /// Adds a material and returns its id.
    pub fn add_material(&mut self, m: Material) -> MaterialId {
        self.materials.push(m);
        MaterialId(self.materials.len() as u32 - 1)
    }
}

/// Gives a scene from a format without cameras or lights (OBJ, PLY) a camera that frames
/// its geometry and, when nothing emits, a uniform white sky ([`default_camera`],
/// [`default_sky`]).
pub fn frame_scene(desc: &mut SceneDesc) {
    default_camera(desc);
    default_sky(desc);
}

/// A camera that frames the scene's geometry from the front (+z), slightly above, as model
/// viewers do (for files without a camera: OBJ, PLY, glTF without cameras).
pub fn default_camera(desc: &mut SceneDesc) {
    let mut b = crate::math::Bounds3::EMPTY;
    let mut add = |s: &ShapeDesc, outer: &Transform| {
        for p in &s.tessellated().positions {
            let q = outer.point(s.to_world.point(*p));
            if q.is_finite() {
                b.extend(q);
            }
        }
    };
    for s in &desc.shapes {
        add(s, &Transform::IDENTITY);
    }
    for inst in &desc.instances {
        if let Some(g) = desc.groups.get(inst.group) {
            for s in &g.shapes {
                add(s, &inst.to_world);
            }
        }
    }
    let (c, r) = if b.is_empty() {
        (Vec3::ZERO, 1.0)
    } else {
        let (c, r) = b.bounding_sphere();
        (c, r.max(1e-3))
    };
    let fov = 40.0f32;
    let dist = r / (0.5 * fov.to_radians()).sin() * 1.02;
    let dir = Vec3::new(0.0, 0.15, 1.0).normalize();
    let origin = c + dir * dist;
    if let Some(t) = Transform::look_at(origin, c, Vec3::Y) {
        desc.camera = CameraDesc {
            to_world: t,
            fov_deg: fov,
            fov_axis: FovAxis::Smaller,
            near_clip: (dist - r).max(dist * 1e-3) * 0.1,
            far_clip: dist + 10.0 * r,
            ..Default::default()
        };
    }
    desc.film = FilmDesc {
        width: 640,
        height: 480,
        ..Default::default()
    };
}

/// Whether anything in the description emits light.
pub fn has_emitters(desc: &SceneDesc) -> bool {
    desc.shapes.iter().any(|s| s.emission.is_some())
        || desc
            .groups
            .iter()
            .any(|g| g.shapes.iter().any(|s| s.emission.is_some()))
        || !desc.lights.is_empty()
}

/// When nothing emits, lights the scene with a uniform white sky (radiance 1), announced in
/// a warning. Returns whether it added one.
pub fn default_sky(desc: &mut SceneDesc) -> bool {
    if has_emitters(desc) {
        return false;
    }
    add_white_sky(desc, DEFAULT_SKY_WARNING);
    true
}

/// Adds the uniform white sky (radiance 1) a loader lights a scene with, saying `why`.
pub fn add_white_sky(desc: &mut SceneDesc, why: &str) {
    desc.lights.push(LightDesc::Constant {
        radiance: Vec3::ONE,
    });
    desc.warn(None, why);
}

/// What [`default_sky`] tells the user (daylight from the command line takes it back).
pub const DEFAULT_SKY_WARNING: &str =
    "the scene has no emitters: lighting it with a uniform white sky (radiance 1)";

/// The frame of a spot light at `pos` shining along `dir` (its +z), as [`LightDesc::Spot`]
/// takes it.
pub fn spot_to_world(pos: Vec3, dir: Vec3) -> Transform {
    let f = crate::math::Frame::from_normal(dir.normalize_or_zero());
    Transform::new(glam::Mat4::from_cols(
        f.s.extend(0.0),
        f.t.extend(0.0),
        f.n.extend(0.0),
        pos.extend(1.0),
    ))
}
