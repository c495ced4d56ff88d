//! The 48-byte virtual light: one column of the many-light matrix (see the table in
//! [`super`]). Fields whose meaning depends on the kind are private, behind accessors named
//! for what they hold.

use crate::geometry::{LightId, MaterialId};
use crate::math::{decode_octahedral, encode_octahedral, Rgb, PI};
use glam::{Vec2, Vec3};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum VlKind {
    Surface = 0,
    Emitter = 1,
    Omni = 2,
    Spot = 3,
    Directional = 4,
    Profiled = 5,
}

/// One virtual light, 48 bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct VirtualLight {
    /// Position; for `Directional`, the unit direction the light travels.
    pub p: [f32; 3],
    /// See the module table: flux, intensity or irradiance per channel.
    pub power: [f32; 3],
    /// Octahedral-encoded normal (`Surface`, `Emitter`) or spot axis.
    pub n: u32,
    /// Octahedral-encoded direction towards where the light came from (`Surface`).
    pub wi: u32,
    /// `Surface`: its material ([`Self::material`]); `Profiled`: its emitter
    /// ([`Self::profiled_light`]).
    index: u32,
    /// `Surface`: texture coordinates as two half floats ([`Self::uv`]); `Spot`: the bits of
    /// cos(beam width) ([`Self::spot_cone`]).
    aux: u32,
    /// `Surface`: the VSL radius, 0 for a point light ([`Self::vsl_radius`]); `Spot`:
    /// cos(cutoff) ([`Self::spot_cone`]).
    param: f32,
    pub kind: VlKind,
    /// bit 0 ([`TWO_SIDED`]): emits from both faces (`Emitter`).
    flags: u8,
    /// Bounce that made it (0 = the emitter itself).
    pub depth: u8,
    _pad: u8,
}
const _: () = assert!(std::mem::size_of::<VirtualLight>() == 48);

/// [`VirtualLight`] flag: an `Emitter` point that emits from both faces.
const TWO_SIDED: u8 = 1;

impl VirtualLight {
    #[inline]
    pub fn position(&self) -> Vec3 {
        Vec3::from_array(self.p)
    }
    #[inline]
    pub fn power(&self) -> Rgb {
        Vec3::from_array(self.power)
    }
    #[inline]
    pub fn normal(&self) -> Vec3 {
        decode_octahedral(self.n)
    }
    #[inline]
    pub fn incident(&self) -> Vec3 {
        decode_octahedral(self.wi)
    }
    /// A surface light's texture coordinates (where its material is evaluated).
    pub fn uv(&self) -> Vec2 {
        Vec2::new(
            half::f16::from_bits((self.aux & 0xffff) as u16).to_f32(),
            half::f16::from_bits((self.aux >> 16) as u16).to_f32(),
        )
    }
    /// A surface light's material.
    #[inline]
    pub fn material(&self) -> MaterialId {
        MaterialId(self.index)
    }
    /// The emitter a profiled light stands for (its profile is read from it).
    #[inline]
    pub fn profiled_light(&self) -> LightId {
        LightId(self.index)
    }
    /// Whether an emitter point emits from both faces.
    #[inline]
    pub fn two_sided(&self) -> bool {
        self.flags & TWO_SIDED != 0
    }
    /// A surface light's VSL radius (Hašan et al. 2009); 0 for a point light and for every
    /// other kind.
    #[inline]
    pub fn vsl_radius(&self) -> f32 {
        if self.kind == VlKind::Surface {
            self.param
        } else {
            0.0
        }
    }
    /// Makes a surface light a virtual spherical light of radius `r` (0: a point again).
    /// Other kinds are left alone.
    #[inline]
    pub fn set_vsl_radius(&mut self, r: f32) {
        if self.kind == VlKind::Surface {
            self.param = r;
        }
    }
    /// A point surface light (not a VSL): the lights whose glossy spikes the share clamp
    /// cuts.
    #[inline]
    pub fn is_point_vpl(&self) -> bool {
        self.kind == VlKind::Surface && self.param == 0.0
    }
    /// A spot's (cos cutoff, cos beam width).
    #[inline]
    pub fn spot_cone(&self) -> (f32, f32) {
        (self.param, f32::from_bits(self.aux))
    }

    #[allow(clippy::too_many_arguments)]
    pub fn surface(
        p: Vec3,
        n: Vec3,
        wi: Vec3,
        flux: Rgb,
        material: MaterialId,
        uv: Vec2,
        depth: u32,
    ) -> VirtualLight {
        let h = |v: f32| half::f16::from_f32(v).to_bits() as u32;
        VirtualLight {
            p: p.to_array(),
            power: flux.to_array(),
            n: encode_octahedral(n),
            wi: encode_octahedral(wi),
            index: material.0,
            aux: h(uv.x) | (h(uv.y) << 16),
            param: 0.0,
            kind: VlKind::Surface,
            flags: 0,
            depth: depth.min(255) as u8,
            _pad: 0,
        }
    }

    pub fn emitter(p: Vec3, n: Vec3, intensity: Rgb, two_sided: bool) -> VirtualLight {
        VirtualLight {
            p: p.to_array(),
            power: intensity.to_array(),
            n: encode_octahedral(n),
            wi: 0,
            index: 0,
            aux: 0,
            param: 0.0,
            kind: VlKind::Emitter,
            flags: if two_sided { TWO_SIDED } else { 0 },
            depth: 0,
            _pad: 0,
        }
    }

    pub fn omni(p: Vec3, intensity: Rgb) -> VirtualLight {
        VirtualLight {
            kind: VlKind::Omni,
            ..VirtualLight::emitter(p, Vec3::Z, intensity, false)
        }
    }

    pub fn spot(
        p: Vec3,
        axis: Vec3,
        intensity: Rgb,
        cos_cutoff: f32,
        cos_beam: f32,
    ) -> VirtualLight {
        VirtualLight {
            kind: VlKind::Spot,
            param: cos_cutoff,
            aux: cos_beam.to_bits(),
            ..VirtualLight::emitter(p, axis, intensity, false)
        }
    }

    /// The virtual light of profiled emitter `light` (its intensity follows the emitter's
    /// profile, bounded by `peak`).
    pub fn profiled(p: Vec3, axis: Vec3, peak: Rgb, light: LightId) -> VirtualLight {
        VirtualLight {
            kind: VlKind::Profiled,
            index: light.0,
            ..VirtualLight::emitter(p, axis, peak, false)
        }
    }

    pub fn directional(dir: Vec3, irradiance: Rgb) -> VirtualLight {
        VirtualLight {
            kind: VlKind::Directional,
            ..VirtualLight::emitter(dir, dir, irradiance, false)
        }
    }

    /// Total flux this light represents (W per channel), for conservation checks; the
    /// scene radius converts a directional light's irradiance over the scene's disk.
    pub fn flux(&self, lights: &crate::light::Lights) -> Rgb {
        let scene_radius = lights.scene_radius;
        let w = self.power();
        match self.kind {
            VlKind::Surface => w,
            VlKind::Emitter => w * if self.two_sided() { 2.0 * PI } else { PI },
            VlKind::Omni => w * 4.0 * PI,
            VlKind::Spot => {
                let (cc, cb) = self.spot_cone();
                w * (2.0 * PI * ((1.0 - cb) + 0.5 * (cb - cc)))
            }
            VlKind::Directional => w * PI * scene_radius * scene_radius,
            VlKind::Profiled => lights.power(self.profiled_light()),
        }
    }
}
