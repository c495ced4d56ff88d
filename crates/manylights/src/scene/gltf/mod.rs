//! glTF 2.0 (`.gltf` with external or embedded buffers and images, `.glb`), through the
//! `gltf` crate for the JSON and its validation; every accessor and buffer view is range
//! checked here before anything reads it, and every index against its vertex count, so that
//! a broken file is a [`SceneError`] naming the file and the object, never a panic.
//!
//! | glTF | here |
//! |---|---|
//! | node hierarchy, TRS / matrix | world transforms; a mesh used by several nodes becomes an instanced group |
//! | triangles, strips, fans; indices, POSITION, NORMAL, TEXCOORD_n, TANGENT | [`Mesh`]; missing normals: flat shading (the spec's flat normals); one TEXCOORD set per primitive, the one its material's textures name (the base colour's when they differ, with a warning) |
//! | metallic-roughness, metallic 1 | `roughconductor` (a perfect mirror's Fresnel tinted by base colour), α = roughness² (textured) |
//! | metallic-roughness, metallic 0 | `roughplastic` (IOR 1.5, white specular) over base colour, α = roughness² (scalar: mean of a roughness texture) |
//! | metallic-roughness, metallic between (factor, or B of the texture varying) | `metallicroughness`: metallic × the conductor + (1 − metallic) × the plastic ([`crate::material::MaterialKind::MetallicRoughness`]), metallic per texel |
//! | baseColorTexture (sRGB), metallicRoughnessTexture (linear, G = roughness, B = metallic) | bitmap textures, KHR_texture_transform, sampler wrap/filter |
//! | normalTexture (linear) with scale | [`crate::material::NormalMap`] in the frame of TANGENT (w = handedness), else of tangents generated from the uvs ([`Mesh::compute_tangents`]); applied to every hit's shading frame |
//! | alphaMode MASK (alphaCutoff, default ½) | cut-out: alpha = base-colour factor alpha × texture alpha, tested during traversal for camera, shadow and light rays |
//! | alphaMode BLEND | stochastic alpha: present with probability alpha, by a hash of the ray and triangle (deterministic, transmittance 1 − alpha in expectation) — not sorted blending |
//! | emissive factor × KHR_materials_emissive_strength × emissiveTexture | diffuse area light, radiance in W m⁻² sr⁻¹ (1:1) |
//! | KHR_lights_punctual point / spot / directional | point / spot (outer cone = cutoff, inner = beam width) / directional |
//! | EXT_lights_ies (`uri`, data URI or `bufferView`; node `light`, `multiplier`, `color`) | an IES-profiled point light ([`crate::scene::ies`]), aimed down the node's −z ([`ies`]) |
//! | first camera (or [`LoadOptions::camera`] by name), yfov, aspectRatio, znear/zfar | perspective camera |
//!
//! **Light units.** KHR_lights_punctual gives point and spot intensities in candela (lm/sr)
//! and directional illuminance in lux (lm/m²). We take one photometric unit as one
//! radiometric unit ([`PHOTOMETRIC_TO_RADIOMETRIC`] = 1: 1 cd → 1 W/sr, 1 lx → 1 W/m²), the
//! convention of real-time glTF viewers (three.js, Filament, Babylon), so that punctual
//! lights keep the balance against emissive materials (whose values glTF gives without
//! units, which we read as radiance) that the file's author saw. Blender's importer
//! instead divides by 683 lm/W (W = cd·4π/683 for points) — multiply by 1/683 to match it.
//!
//! Not supported, each a warning: a material whose textures read different TEXCOORD sets
//! (all read the first one's), light sampling that honours cut-outs (an emissive cut-out
//! emits over its whole surface), vertex colours, skins and morph targets (the bind pose is
//! rendered), orthographic cameras, point/line primitives, light `range`. Not read, without
//! a warning: occlusion maps (a path tracer computes occlusion itself). A normal texture's
//! KHR_texture_transform is read from its raw JSON (the `gltf` crate does not expose it).
//! A file without a camera gets [`super::desc::default_camera`]; without punctual lights,
//! a uniform white sky (radiance 1, as [`super::desc::default_sky`]) unless
//! [`LoadOptions::no_default_sky`] — also when it has emissive materials, which add to it,
//! as glTF viewers show such an asset.

mod ies;
mod material;

use super::desc::{CameraDesc, FilmDesc, GroupDesc, InstanceDesc, LightDesc, SceneDesc, ShapeDesc};
use super::{LoadOptions, Location, SceneError};
use crate::camera::FovAxis;
use crate::geometry::Mesh;
use crate::image::Image;
use crate::math::Transform;
use glam::{Mat4, Vec2, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// Radiometric units per photometric unit for KHR_lights_punctual (see the module notes).
pub const PHOTOMETRIC_TO_RADIOMETRIC: f32 = 1.0;

const MAX_FILE_BYTES: u64 = 4 << 30;
const MAX_NODE_DEPTH: usize = 256;

/// Extensions whose meaning we honour (others named in `extensionsUsed` are warned about).
const SUPPORTED_EXTENSIONS: &[&str] = &[
    ies::EXTENSION,
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_texture_transform",
];

/// Loads a `.gltf` or `.glb` file.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<SceneDesc, SceneError> {
    let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, e))?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(SceneError::io(path, "file too large"));
    }
    let bytes = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
    let invalid =
        |e: &dyn std::fmt::Display| SceneError::io(path, format!("not valid glTF 2.0: {e}"));
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| invalid(&e))?;
    drop(bytes);
    // the crate's validation indexes the accessors by POSITION unchecked (a panic on a
    // file whose POSITION names a missing accessor): checked here first
    let json = document.into_json();
    for (mi, m) in json.meshes.iter().enumerate() {
        for (pi, p) in m.primitives.iter().enumerate() {
            for (sem, a) in &p.attributes {
                if a.value() >= json.accessors.len() {
                    return Err(invalid(&format!(
                        "meshes[{mi}].primitives[{pi}].attributes[{sem:?}]: accessor {} does not exist ({} accessors)",
                        a.value(),
                        json.accessors.len()
                    )));
                }
            }
        }
    }
    let document = gltf::Document::from_json(json).map_err(|e| invalid(&e))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&document, Some(base), blob)
        .map_err(|e| SceneError::io(path, format!("cannot read buffers: {e}")))?;
    let mut l = Loader {
        path,
        base,
        doc: &document,
        buffers: &buffers,
        desc: SceneDesc {
            source: path.to_path_buf(),
            spp: 64,
            ..Default::default()
        },
        images: HashMap::new(),
        alpha_images: HashMap::new(),
        metal_images: HashMap::new(),
        alpha_channel: HashMap::new(),
        materials: HashMap::new(),
        mesh_users: HashMap::new(),
        groups: HashMap::new(),
        camera: None,
        cameras_seen: 0,
        want_camera: opts.camera.clone(),
        ies: HashMap::new(),
    };
    l.check_views()?;
    for ext in document.extensions_used() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            l.warn(format!("extension {ext} is not supported; ignored"));
        }
    }
    if document.skins().next().is_some() {
        l.warn("skins are not supported: rendering the bind pose");
    }
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let Some(scene) = scene else {
        return Err(SceneError::io(path, "the file has no scene"));
    };
    // glTF nodes form trees: a node with two parents (or a root with one) could make the
    // walk below exponential or endless, so such files are refused
    let mut parent: Vec<Option<usize>> = vec![None; document.nodes().len()];
    for n in document.nodes() {
        for c in n.children() {
            if let Some(p) = parent[c.index()].replace(n.index()) {
                return Err(l.err(format!(
                    "node {} is a child of both node {p} and node {} (glTF nodes form trees)",
                    c.index(),
                    n.index()
                )));
            }
        }
    }
    for n in scene.nodes() {
        if let Some(p) = parent[n.index()] {
            return Err(l.err(format!(
                "scene root node {} is also a child of node {p}",
                n.index()
            )));
        }
    }
    // meshes referenced by more than one node become instanced groups
    let mut stack: Vec<(gltf::Node, usize)> = scene.nodes().map(|n| (n, 0)).collect();
    while let Some((n, d)) = stack.pop() {
        if d > MAX_NODE_DEPTH {
            return Err(l.err(format!(
                "node hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?) at node {}",
                n.index()
            )));
        }
        if let Some(m) = n.mesh() {
            *l.mesh_users.entry(m.index()).or_default() += 1;
        }
        stack.extend(n.children().map(|c| (c, d + 1)));
    }
    for n in scene.nodes() {
        l.node(&n, Mat4::IDENTITY, 0)?;
    }
    if let Some(want) = &l.want_camera {
        if l.camera.is_none() {
            return Err(l.err(format!("no camera named '{want}'")));
        }
    }
    let mut desc = l.desc;
    match l.camera {
        Some((cam, aspect)) => {
            desc.camera = cam;
            let width = 640;
            let height = match aspect {
                Some(a) if a.is_finite() && a > 0.0 => {
                    ((width as f32 / a).round() as usize).clamp(1, 1 << 16)
                }
                _ => 480,
            };
            desc.film = FilmDesc {
                width,
                height,
                ..Default::default()
            };
        }
        None => super::desc::default_camera(&mut desc),
    }
    // glTF viewers (the Khronos sample viewer, Blender) light an asset by their
    // environment unless it brings punctual lights; its emissive surfaces add to that
    if !opts.no_default_sky && desc.lights.is_empty() {
        let why = if super::desc::has_emitters(&desc) {
            GLTF_SKY_WITH_EMISSION
        } else {
            super::desc::DEFAULT_SKY_WARNING
        };
        super::desc::add_white_sky(&mut desc, why);
    }
    Ok(desc)
}

/// What the sky added to a glTF asset with emissive surfaces but no punctual lights says.
pub const GLTF_SKY_WITH_EMISSION: &str = "the asset has no punctual lights: lighting it with a \
     uniform white sky (radiance 1), as glTF viewers do; its emissive surfaces add to it";

struct Loader<'a> {
    path: &'a Path,
    base: &'a Path,
    doc: &'a gltf::Document,
    buffers: &'a [gltf::buffer::Data],
    desc: SceneDesc,
    /// Decoded images by (index, raw).
    images: HashMap<(usize, material::ImageKind), Arc<Image>>,
    /// Roughness → α images by (image index, roughness factor bits).
    alpha_images: HashMap<(usize, u32), Arc<Image>>,
    /// Metallic (B channel) images by image index.
    metal_images: HashMap<usize, Arc<Image>>,
    /// Alpha channels by image index (`None`: the image has none).
    alpha_channel: HashMap<usize, Option<Arc<Image>>>,
    materials: HashMap<Option<usize>, material::MaterialInfo>,
    mesh_users: HashMap<usize, usize>,
    groups: HashMap<usize, usize>,
    camera: Option<(CameraDesc, Option<f32>)>,
    cameras_seen: usize,
    want_camera: Option<String>,
    /// EXT_lights_ies profiles read, by index.
    ies: HashMap<usize, Arc<crate::light::Profile>>,
}

fn dims_name(d: Dimensions) -> &'static str {
    match d {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    }
}

/// Checks that `count` elements of `elem` bytes at `offset` with `stride` lie inside `len`.
fn range_ok(offset: usize, stride: usize, count: usize, elem: usize, len: usize) -> bool {
    if count == 0 {
        return true;
    }
    stride
        .checked_mul(count - 1)
        .and_then(|x| x.checked_add(offset))
        .and_then(|x| x.checked_add(elem))
        .is_some_and(|end| end <= len)
}

impl<'a> Loader<'a> {
    fn loc(&self) -> Location {
        Location::new(self.path, 0)
    }

    fn warn(&mut self, msg: impl Into<String>) {
        let loc = self.loc();
        self.desc.warn(Some(loc), msg);
    }

    fn err(&self, msg: impl Into<String>) -> SceneError {
        SceneError::invalid(&self.loc(), msg)
    }

    /// Every buffer view lies inside its buffer.
    fn check_views(&self) -> Result<(), SceneError> {
        for v in self.doc.views() {
            let len = self.buffers.get(v.buffer().index()).map_or(0, |b| b.len());
            let end = v.offset().checked_add(v.length());
            if end.is_none_or(|e| e > len) {
                return Err(self.err(format!(
                    "bufferView {}: bytes {}..{} lie outside buffer {} ({} bytes)",
                    v.index(),
                    v.offset(),
                    v.offset().saturating_add(v.length()),
                    v.buffer().index(),
                    len
                )));
            }
            if let Some(s) = v.stride() {
                if !(4..=252).contains(&s) {
                    return Err(self.err(format!(
                        "bufferView {}: byteStride {s} is outside 4..252",
                        v.index()
                    )));
                }
            }
        }
        Ok(())
    }

    /// Checks an accessor's type against `allowed` and its bytes against its view, so the
    /// crate's reader can neither panic nor read short.
    fn check_accessor(
        &self,
        a: &gltf::Accessor,
        what: &str,
        allowed: &[(Dimensions, DataType)],
    ) -> Result<(), SceneError> {
        let name = format!("accessor {} ({what})", a.index());
        if !allowed.contains(&(a.dimensions(), a.data_type())) {
            return Err(self.err(format!(
                "{name}: type {} of {:?} is not allowed here",
                dims_name(a.dimensions()),
                a.data_type()
            )));
        }
        if a.count() == 0 {
            return Err(self.err(format!("{name}: count is 0")));
        }
        let elem = a.size();
        let check_view = |view: &gltf::buffer::View,
                          offset: usize,
                          count: usize,
                          elem: usize,
                          part: &str| {
            let stride = view.stride().unwrap_or(elem);
            if stride < elem {
                return Err(self.err(format!(
                    "{name}{part}: byteStride {stride} is shorter than an element ({elem} bytes)"
                )));
            }
            if !range_ok(offset, stride, count, elem, view.length()) {
                return Err(self.err(format!(
                    "{name}{part}: {count} elements from byte {offset} overrun bufferView {} ({} bytes)",
                    view.index(),
                    view.length()
                )));
            }
            Ok(())
        };
        match a.view() {
            Some(v) => check_view(&v, a.offset(), a.count(), elem, "")?,
            None if a.sparse().is_none() => {
                return Err(self.err(format!("{name}: has neither a bufferView nor sparse data")))
            }
            None => {}
        }
        if let Some(s) = a.sparse() {
            if s.count() == 0 || s.count() > a.count() {
                return Err(self.err(format!(
                    "{name}: sparse count {} is out of range",
                    s.count()
                )));
            }
            let isz = s.indices().index_type().size();
            check_view(
                &s.indices().view(),
                s.indices().offset(),
                s.count(),
                isz,
                " sparse indices",
            )?;
            check_view(
                &s.values().view(),
                s.values().offset(),
                s.count(),
                elem,
                " sparse values",
            )?;
        }
        Ok(())
    }

    fn node(&mut self, n: &gltf::Node, parent: Mat4, depth: usize) -> Result<(), SceneError> {
        if depth > MAX_NODE_DEPTH {
            return Err(self.err(format!(
                "node hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?) at node {}",
                n.index()
            )));
        }
        let local = Mat4::from_cols_array_2d(&n.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(self.err(format!("node {}: transform is not finite", n.index())));
        }
        if let Some(m) = n.mesh() {
            self.mesh_node(n, &m, world)?;
        }
        if let Some(c) = n.camera() {
            self.camera_node(n, &c, world);
        }
        if let Some(light) = n.light() {
            self.light_node(&light, world);
        }
        self.ies_node(n, world)?;
        for c in n.children() {
            self.node(&c, world, depth + 1)?;
        }
        Ok(())
    }

    fn camera_node(&mut self, n: &gltf::Node, c: &gltf::Camera, world: Mat4) {
        self.cameras_seen += 1;
        if self.camera.is_some() {
            return;
        }
        if let Some(want) = &self.want_camera {
            if c.name() != Some(want.as_str()) && n.name() != Some(want.as_str()) {
                return;
            }
        }
        let gltf::camera::Projection::Perspective(p) = c.projection() else {
            self.warn(format!(
                "camera {}: orthographic cameras are not supported; skipped",
                c.index()
            ));
            return;
        };
        // glTF cameras look down −z with +x right; ours look down +z with +x left
        let m = world * Mat4::from_scale(Vec3::new(-1.0, 1.0, -1.0));
        // strip scale (the spec forbids it on camera nodes, exporters still write it)
        let (_, rot, pos) = m.to_scale_rotation_translation();
        let to_world = Transform::new(Mat4::from_rotation_translation(rot.normalize(), pos));
        let fov = p.yfov().to_degrees();
        if !(fov > 0.0 && fov < 180.0 && to_world.is_valid()) {
            self.warn(format!(
                "camera {}: yfov {} or its transform is unusable; skipped",
                c.index(),
                p.yfov()
            ));
            return;
        }
        let near = p.znear().max(1e-6);
        let far = p.zfar().filter(|f| *f > near).unwrap_or(1e7);
        self.camera = Some((
            CameraDesc {
                to_world,
                fov_deg: fov,
                fov_axis: FovAxis::Y,
                near_clip: near,
                far_clip: far,
                ..Default::default()
            },
            p.aspect_ratio(),
        ));
    }

    fn light_node(&mut self, light: &gltf::khr_lights_punctual::Light, world: Mat4) {
        let colour = Vec3::from_array(light.color()).max(Vec3::ZERO);
        let power = colour * light.intensity().max(0.0) * PHOTOMETRIC_TO_RADIOMETRIC;
        if light.range().is_some() {
            self.warn(format!(
                "light {}: range is not supported (the light reaches everywhere, with 1/d² falloff)",
                light.index()
            ));
        }
        let pos = world.transform_point3(Vec3::ZERO);
        let dir = world.transform_vector3(-Vec3::Z).normalize_or_zero();
        if !pos.is_finite() || dir == Vec3::ZERO {
            self.warn(format!(
                "light {}: degenerate transform; skipped",
                light.index()
            ));
            return;
        }
        use gltf::khr_lights_punctual::Kind;
        let ld = match light.kind() {
            Kind::Point => LightDesc::Point {
                position: pos,
                intensity: power,
            },
            Kind::Directional => LightDesc::Directional {
                direction: dir,
                irradiance: power,
            },
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let outer = outer_cone_angle.to_degrees().clamp(1e-3, 90.0);
                let inner = inner_cone_angle.to_degrees().clamp(0.0, outer);
                let to_world = super::desc::spot_to_world(pos, dir);
                LightDesc::Spot {
                    to_world,
                    intensity: power,
                    cutoff_deg: outer,
                    beam_width_deg: inner,
                }
            }
        };
        self.desc.lights.push(ld);
    }

    fn mesh_node(&mut self, n: &gltf::Node, m: &gltf::Mesh, world: Mat4) -> Result<(), SceneError> {
        let to_world = Transform::new(world);
        if !to_world.is_valid() {
            self.warn(format!(
                "node {}: singular transform; mesh {} skipped",
                n.index(),
                m.index()
            ));
            return Ok(());
        }
        // a mesh under one node is read straight into world shapes; one under several
        // becomes a group, read once, placed by instances
        let shared = self.mesh_users.get(&m.index()).copied().unwrap_or(1) > 1;
        if shared {
            let g = match self.groups.get(&m.index()) {
                Some(&g) => g,
                None => {
                    let shapes = self.read_mesh(m)?;
                    let g = self.desc.groups.len();
                    self.desc.groups.push(GroupDesc {
                        name: m.name().unwrap_or("mesh").to_string(),
                        shapes,
                    });
                    self.groups.insert(m.index(), g);
                    g
                }
            };
            self.desc
                .instances
                .push(InstanceDesc { group: g, to_world });
        } else {
            for mut s in self.read_mesh(m)? {
                s.to_world = to_world;
                self.desc.shapes.push(s);
            }
        }
        Ok(())
    }

    fn read_mesh(&mut self, m: &gltf::Mesh) -> Result<Vec<ShapeDesc>, SceneError> {
        use gltf::mesh::{Mode, Semantic};
        let mut out = Vec::new();
        let mname = m
            .name()
            .map_or_else(|| format!("mesh {}", m.index()), |s| s.to_string());
        for (pi, p) in m.primitives().enumerate() {
            let what = format!("{mname}, primitive {pi}");
            if p.morph_targets().next().is_some() {
                self.warn(format!(
                    "{what}: morph targets are not supported (base shape used)"
                ));
            }
            if p.get(&Semantic::Colors(0)).is_some() {
                self.warn(format!(
                    "{what}: vertex colours (COLOR_0) are not supported; ignored"
                ));
            }
            let mode = p.mode();
            if !matches!(
                mode,
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                self.warn(format!(
                    "{what}: {mode:?} primitives are not supported; skipped"
                ));
                continue;
            }
            let pos = p
                .get(&Semantic::Positions)
                .ok_or_else(|| self.err(format!("{what}: no POSITION attribute")))?;
            self.check_accessor(&pos, "POSITION", &[(Dimensions::Vec3, DataType::F32)])?;
            let nrm = p.get(&Semantic::Normals);
            if let Some(a) = &nrm {
                self.check_accessor(a, "NORMAL", &[(Dimensions::Vec3, DataType::F32)])?;
            }
            let mat = self.material(&p.material())?;
            let mut uv_set = mat.uv_set;
            if uv_set != 0 && p.get(&Semantic::TexCoords(uv_set)).is_none() {
                self.warn(format!(
                    "{what}: its material reads TEXCOORD_{uv_set}, which the primitive lacks; the textures read TEXCOORD_0"
                ));
                uv_set = 0;
            }
            let uv = p.get(&Semantic::TexCoords(uv_set));
            let uv_name = format!("TEXCOORD_{uv_set}");
            if let Some(a) = &uv {
                self.check_accessor(
                    a,
                    &uv_name,
                    &[
                        (Dimensions::Vec2, DataType::F32),
                        (Dimensions::Vec2, DataType::U8),
                        (Dimensions::Vec2, DataType::U16),
                    ],
                )?;
            }
            let tan = if mat.tangents {
                p.get(&Semantic::Tangents)
            } else {
                None
            };
            if let Some(a) = &tan {
                self.check_accessor(a, "TANGENT", &[(Dimensions::Vec4, DataType::F32)])?;
            }
            if let Some(a) = p.indices() {
                self.check_accessor(
                    &a,
                    "indices",
                    &[
                        (Dimensions::Scalar, DataType::U8),
                        (Dimensions::Scalar, DataType::U16),
                        (Dimensions::Scalar, DataType::U32),
                    ],
                )?;
            }
            let buffers = self.buffers;
            let reader = p.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let positions: Vec<Vec3> = reader
                .read_positions()
                .ok_or_else(|| self.err(format!("{what}: POSITION cannot be read")))?
                .map(Vec3::from_array)
                .collect();
            let nv = positions.len();
            if nv != pos.count() {
                return Err(self.err(format!(
                    "{what}: POSITION has {nv} of {} elements",
                    pos.count()
                )));
            }
            let normals: Vec<Vec3> = match reader.read_normals() {
                Some(it) => it.map(Vec3::from_array).collect(),
                None => Vec::new(),
            };
            let uvs: Vec<Vec2> = match reader.read_tex_coords(uv_set) {
                Some(it) => it.into_f32().map(Vec2::from_array).collect(),
                None => Vec::new(),
            };
            let tangents: Vec<Vec4> = match (&tan, reader.read_tangents()) {
                (Some(_), Some(it)) => it.map(Vec4::from_array).collect(),
                _ => Vec::new(),
            };
            for (name, len) in [
                ("NORMAL", normals.len()),
                (uv_name.as_str(), uvs.len()),
                ("TANGENT", tangents.len()),
            ] {
                if len != 0 && len != nv {
                    return Err(
                        self.err(format!("{what}: {name} has {len} elements, POSITION {nv}"))
                    );
                }
            }
            let flat: Vec<u32> = match reader.read_indices() {
                Some(it) => it.into_u32().collect(),
                None => (0..nv as u32).collect(),
            };
            if let Some((k, &i)) = flat.iter().enumerate().find(|(_, &i)| i as usize >= nv) {
                return Err(self.err(format!(
                    "{what}: index {i} (element {k}) is out of range ({nv} vertices)"
                )));
            }
            let indices: Vec<[u32; 3]> = match mode {
                Mode::Triangles => {
                    if !flat.len().is_multiple_of(3) {
                        self.warn(format!(
                            "{what}: {} indices is not a multiple of 3; the rest is dropped",
                            flat.len()
                        ));
                    }
                    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
                }
                Mode::TriangleStrip => (0..flat.len().saturating_sub(2))
                    .map(|i| {
                        if i % 2 == 0 {
                            [flat[i], flat[i + 1], flat[i + 2]]
                        } else {
                            [flat[i + 1], flat[i], flat[i + 2]]
                        }
                    })
                    .collect(),
                _ => (1..flat.len().saturating_sub(1))
                    .map(|i| [flat[0], flat[i], flat[i + 1]])
                    .collect(),
            };
            let (material, emission) = (mat.id, mat.emission);
            out.push(ShapeDesc {
                analytic: None,
                mesh: Mesh {
                    name: what,
                    positions,
                    normals,
                    uvs,
                    tangents,
                    indices,
                    material,
                },
                to_world: Transform::IDENTITY,
                material,
                emission,
                loc: Some(self.loc()),
            });
        }
        Ok(out)
    }
}
