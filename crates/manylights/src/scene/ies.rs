//! IES photometric files (IESNA LM-63-1986, -1991, -1995, -2002, IES LM-63-2019): the
//! intensity distribution in which luminaire makers ship their fixtures.
//!
//! A file is free text up to its `TILT=` line (the LM-63-1995/2002 keyword lines, or the
//! 1986 layout's plain lines), then numbers separated by blanks, commas or line breaks:
//! lamps, lumens per lamp, candela multiplier, the numbers of vertical and horizontal
//! angles, the photometric type, units, the luminous opening's width, length and height,
//! the ballast factor, the ballast-lamp factor (to 1995; "future use" in 2002, the file
//! generation type in 2019, neither a factor), input watts,
//! then the vertical angles, the horizontal angles and one row of candela values per
//! horizontal angle.
//!
//! The light is a point at the fixture's photometric centre (its luminous opening is not
//! modelled, as in Cycles and most renderers); its intensity is the candela values ×
//! multiplier × ballast factor (× ballast-lamp factor), one renderer unit of intensity
//! (W/sr) per candela, interpolated bilinearly in the file's angles. Lamp-tilt factors
//! (`TILT=INCLUDE` or a tilt file) apply only to a fixture tilted away from how it was
//! measured and are not applied.
//!
//! ## Frame
//! In the light's own frame (local +z the fixture's axis: the nadir of type C, the
//! (0°, 0°) aiming direction of types A and B):
//!
//! | type | polar axis | direction of (horizontal H, vertical V) |
//! |---|---|---|
//! | C (architectural) | the axis, V = 0 along +z | (sin V cos H, −sin V sin H, cos V): H = 0 along +x, 90° along −y (counter-clockwise seen from above a hanging fixture, as LM-63 defines) |
//! | B (floodlights) | local y (the width) | (cos V sin H, −sin V, cos V cos H) |
//! | A (automotive) | local x (the length) | (sin V, −cos V sin H, cos V cos H) |
//!
//! Symmetries as LM-63 states them. Type C: one horizontal angle (rotationally symmetric),
//! 0–90° (each quadrant the same), 0–180° (symmetric about the 0–180° plane), 90–270°
//! (about the 90–270° plane), 0–360° (none; a last angle short of 360° wraps to the
//! first). Types A and B: horizontal and vertical angles from 0 are mirrored to the
//! negative side. Vertical angles the file does not cover carry no light.
//!
//! The distribution becomes an equal-area [`Profile`] (as pbrt-v4's goniometric light),
//! of at most [`MAX_RES`]² pixels about an eighth of the file's finest angle step across,
//! each pixel the mean of 2 × 2 lookups, so it is sampled by its intensity and bounded by
//! a cone.

use crate::image::Image;
use crate::light::profile::{equal_area_square_to_sphere, Profile};
use crate::scene::{Location, SceneError, Warning};
use glam::{Vec2, Vec3};
use std::path::Path;
use std::sync::Arc;

/// Largest side of the equal-area image a distribution is rasterised to.
pub const MAX_RES: usize = 512;
const MIN_RES: usize = 64;
/// More angles than any goniophotometer measures (LM-63 files have tens to a few hundred).
const MAX_ANGLES: usize = 100_000;
const MAX_VALUES: usize = 4_000_000;
/// Far above any luminaire (a stadium floodlight peaks near 10⁷ cd), far below where
/// sums over a raster overflow f32.
const MAX_CANDELA: f64 = 1e20;
/// The largest file read (bytes).
const MAX_BYTES: u64 = 64 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Photometry {
    A,
    B,
    C,
}

/// How a query's horizontal angle folds into the file's range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fold {
    /// One horizontal angle: the same in every plane.
    Rotational,
    /// Type C 0–90°.
    Quadrant,
    /// Type C 0–180°.
    Bilateral,
    /// Type C 90–270°.
    Bilateral90,
    /// Type C 0–360° (the table closed at 360°).
    Full,
    /// Types A and B: angles as given, a range starting at 0 mirrored to negative angles.
    Mirrored,
}

/// A parsed LM-63 file: its angles (degrees) and candela values, scaled.
#[derive(Clone, Debug)]
pub struct Ies {
    pub photometry: Photometry,
    /// Vertical angles, non-decreasing.
    vertical: Vec<f32>,
    /// Horizontal angles, non-decreasing (type C 0–360° closed at 360°).
    horizontal: Vec<f32>,
    /// `candela[h * vertical.len() + v]`, scaled by the multiplier and ballast factors.
    candela: Vec<f32>,
    fold: Fold,
    /// Rated lumens of all lamps (None: absolute photometry, lumens −1).
    pub lumens: Option<f32>,
}

/// The numbers after `TILT=`, each with its 1-based line.
struct Numbers<'a> {
    tokens: Vec<(&'a str, u32)>,
    next: usize,
    file: &'a Path,
    last_line: u32,
}

impl<'a> Numbers<'a> {
    fn loc(&self, line: u32) -> Location {
        Location::new(self.file, line)
    }

    fn here(&self) -> Location {
        let line = self.tokens.get(self.next).map_or(self.last_line, |t| t.1);
        self.loc(line)
    }

    fn number(&mut self, what: &str) -> Result<(f64, u32), SceneError> {
        let Some(&(tok, line)) = self.tokens.get(self.next) else {
            return Err(SceneError::invalid(
                &self.loc(self.last_line),
                format!("the file ends where {what} should be"),
            ));
        };
        self.next += 1;
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok((v, line)),
            _ => Err(SceneError::invalid(
                &self.loc(line),
                format!("{what}: \"{tok}\" is not a number"),
            )),
        }
    }

    fn count(&mut self, what: &str, max: usize) -> Result<usize, SceneError> {
        let (v, line) = self.number(what)?;
        if v.fract() != 0.0 || v < 0.0 || v > max as f64 {
            return Err(SceneError::invalid(
                &self.loc(line),
                format!("{what} {v} must be a whole number from 0 to {max}"),
            ));
        }
        Ok(v as usize)
    }

    /// `n` angles, non-decreasing, each within `range`.
    fn angles(&mut self, n: usize, what: &str, range: (f32, f32)) -> Result<Vec<f32>, SceneError> {
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let (v, line) = self.number(&format!("{what} angle {} of {n}", k + 1))?;
            let v = v as f32;
            if !(range.0..=range.1).contains(&v) {
                return Err(SceneError::invalid(
                    &self.loc(line),
                    format!("{what} angle {v}° is outside {}° to {}°", range.0, range.1),
                ));
            }
            if out.last().is_some_and(|&p| v < p) {
                return Err(SceneError::invalid(
                    &self.loc(line),
                    format!(
                        "{what} angles must not decrease ({v}° after {}°)",
                        out[k - 1]
                    ),
                ));
            }
            out.push(v);
        }
        Ok(out)
    }
}

impl Ies {
    /// Reads an LM-63 file; warnings (negative candela values, ignored tilt data) name
    /// the file and line.
    pub fn read(path: &Path, warnings: &mut Vec<Warning>) -> Result<Ies, SceneError> {
        let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, e))?;
        if meta.len() > MAX_BYTES {
            return Err(SceneError::io(
                path,
                format!(
                    "{} bytes: larger than any IES file ({MAX_BYTES})",
                    meta.len()
                ),
            ));
        }
        let bytes = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
        // LM-63 is ASCII; makers' files carry Latin-1 text in their keywords
        let text = String::from_utf8_lossy(&bytes);
        Ies::parse(&text, path, warnings)
    }

    /// Parses the text of an LM-63 file (`file` names it in errors).
    pub fn parse(text: &str, file: &Path, warnings: &mut Vec<Warning>) -> Result<Ies, SceneError> {
        let mut lines = text.lines().enumerate();
        // LM-63-2002 reserves the ballast-lamp factor's field (1) and LM-63-2019 gives it to
        // the file-generation type: a factor only in the earlier versions
        let first = text.trim_start_matches('\u{feff}').trim_start();
        let lamp_factor_field =
            !(first.starts_with("IESNA:LM-63-2002") || first.starts_with("IES:LM-63-2019"));
        let mut tilt = None;
        for (i, line) in lines.by_ref() {
            let l = line.trim_start_matches('\u{feff}').trim();
            if let Some(rest) = l.strip_prefix("TILT") {
                if let Some(value) = rest.trim_start().strip_prefix('=') {
                    tilt = Some((value.trim().to_string(), i as u32 + 1));
                    break;
                }
            }
        }
        let Some((tilt, tilt_line)) = tilt else {
            return Err(SceneError::invalid(
                &Location::new(file, 0),
                "no TILT= line: not an IES LM-63 photometric file",
            ));
        };
        let mut tokens = Vec::new();
        let mut last_line = tilt_line;
        for (i, line) in lines {
            last_line = i as u32 + 1;
            tokens.extend(
                line.split(|c: char| c.is_whitespace() || c == ',')
                    .filter(|t| !t.is_empty())
                    .map(|t| (t, last_line)),
            );
        }
        let mut n = Numbers {
            tokens,
            next: 0,
            file,
            last_line,
        };
        match tilt.to_ascii_uppercase().as_str() {
            "NONE" => {}
            "INCLUDE" => {
                // lamp-to-luminaire geometry, the tilt angles and their multipliers
                n.number("the lamp-to-luminaire geometry")?;
                let k = n.count("the number of tilt angles", MAX_ANGLES)?;
                for i in 0..2 * k {
                    n.number(&format!("tilt value {} of {}", i + 1, 2 * k))?;
                }
                warnings.push(Warning {
                    loc: Some(Location::new(file, tilt_line)),
                    message: "lamp-tilt factors (TILT=INCLUDE) are not applied: the fixture \
                              is lit as it was measured"
                        .into(),
                });
            }
            _ => warnings.push(Warning {
                loc: Some(Location::new(file, tilt_line)),
                message: format!(
                    "lamp-tilt file \"{tilt}\" is not read: the fixture is lit as it was measured"
                ),
            }),
        }
        let lamps = n.number("the number of lamps")?.0;
        let lumens_per_lamp = n.number("the lumens per lamp")?.0;
        let multiplier = n.number("the candela multiplier")?;
        let nv = n.count("the number of vertical angles", MAX_ANGLES)?;
        let nh_loc = n.here();
        let nh = n.count("the number of horizontal angles", MAX_ANGLES)?;
        let (ty, ty_line) = n.number("the photometric type")?;
        let photometry = match ty as i64 {
            1 => Photometry::C,
            2 => Photometry::B,
            3 => Photometry::A,
            _ => {
                return Err(SceneError::invalid(
                    &n.loc(ty_line),
                    format!("photometric type {ty} must be 1 (C), 2 (B) or 3 (A)"),
                ))
            }
        };
        for what in ["the units type", "the width", "the length", "the height"] {
            n.number(what)?;
        }
        let ballast = n.number("the ballast factor")?;
        let ballast_lamp = n.number("the ballast-lamp factor")?;
        n.number("the input watts")?;
        if nv < 2 || nh == 0 {
            return Err(SceneError::invalid(
                &nh_loc,
                format!(
                    "{nv} vertical and {nh} horizontal angles: a distribution needs at least \
                     two vertical angles and one horizontal"
                ),
            ));
        }
        if nv * nh > MAX_VALUES {
            return Err(SceneError::invalid(
                &nh_loc,
                format!("{nv} × {nh} candela values: more than {MAX_VALUES}"),
            ));
        }
        for (v, line) in [multiplier, ballast] {
            if v <= 0.0 {
                return Err(SceneError::invalid(
                    &n.loc(line),
                    format!("a candela multiplier or ballast factor of {v} must be positive"),
                ));
            }
        }
        // the ballast-lamp factor of 1986–1995 (some writers put 0 for "none")
        let scale = multiplier.0
            * ballast.0
            * if lamp_factor_field && ballast_lamp.0 > 0.0 {
                ballast_lamp.0
            } else {
                1.0
            };
        let (vrange, hrange) = match photometry {
            Photometry::C => ((0.0, 180.0), (0.0, 360.0)),
            _ => ((-90.0, 90.0), (-90.0, 90.0)),
        };
        let vertical = n.angles(nv, "vertical", vrange)?;
        let h_loc = n.here();
        let mut horizontal = n.angles(nh, "horizontal", hrange)?;
        let mut candela = Vec::with_capacity(nv * nh);
        let mut negative = None;
        for k in 0..nv * nh {
            let (v, line) = n.number(&format!("candela value {} of {}", k + 1, nv * nh))?;
            if v < 0.0 && negative.is_none() {
                negative = Some((v, line));
            }
            let c = v.max(0.0) * scale;
            if c > MAX_CANDELA {
                return Err(SceneError::invalid(
                    &n.loc(line),
                    format!("candela value {v:e} × the file's factors {scale} is beyond {MAX_CANDELA:e}"),
                ));
            }
            candela.push(c as f32);
        }
        if let Some((v, line)) = negative {
            warnings.push(Warning {
                loc: Some(n.loc(line)),
                message: format!("negative candela value {v} (and any later ones) taken as 0"),
            });
        }
        let fold = match photometry {
            _ if nh == 1 => Fold::Rotational,
            Photometry::A | Photometry::B => Fold::Mirrored,
            Photometry::C => {
                let (first, last) = (horizontal[0], horizontal[nh - 1]);
                if first == 0.0 && last == 90.0 {
                    Fold::Quadrant
                } else if first == 0.0 && last == 180.0 {
                    Fold::Bilateral
                } else if first == 90.0 && last == 270.0 {
                    Fold::Bilateral90
                } else if first == 0.0 && last > 180.0 {
                    if last < 360.0 {
                        // close the circle: 360° is the first plane again
                        horizontal.push(360.0);
                        candela.extend_from_within(0..nv);
                    }
                    Fold::Full
                } else {
                    return Err(SceneError::invalid(
                        &h_loc,
                        format!(
                            "type C horizontal angles {first}° to {last}°: LM-63 allows one \
                             angle, 0–90°, 0–180°, 90–270° or 0–360°"
                        ),
                    ));
                }
            }
        };
        let lumens = (lumens_per_lamp > 0.0).then_some((lumens_per_lamp * lamps.max(1.0)) as f32);
        Ok(Ies {
            photometry,
            vertical,
            horizontal,
            candela,
            fold,
            lumens,
        })
    }

    /// The largest candela value (scaled).
    pub fn peak(&self) -> f32 {
        self.candela.iter().copied().fold(0.0, f32::max)
    }

    /// The file's (horizontal, vertical) angles of local direction `d` (unit), in degrees.
    fn angles_of(&self, d: Vec3) -> (f32, f32) {
        let deg = |x: f32| x.to_degrees();
        match self.photometry {
            Photometry::C => {
                let v = deg(d.z.clamp(-1.0, 1.0).acos());
                let h = deg((-d.y).atan2(d.x));
                (if h < 0.0 { h + 360.0 } else { h }, v)
            }
            Photometry::B => (deg(d.x.atan2(d.z)), deg((-d.y).clamp(-1.0, 1.0).asin())),
            Photometry::A => (deg((-d.y).atan2(d.z)), deg(d.x.clamp(-1.0, 1.0).asin())),
        }
    }

    /// Intensity (candela, scaled) towards local direction `d` (unit).
    pub fn candela(&self, d: Vec3) -> f32 {
        let (h, v) = self.angles_of(d);
        let h = match self.fold {
            Fold::Rotational => self.horizontal[0],
            Fold::Quadrant => {
                let h = if h > 180.0 { 360.0 - h } else { h };
                if h > 90.0 {
                    180.0 - h
                } else {
                    h
                }
            }
            Fold::Bilateral => {
                if h > 180.0 {
                    360.0 - h
                } else {
                    h
                }
            }
            Fold::Bilateral90 => {
                if h < 90.0 {
                    180.0 - h
                } else if h > 270.0 {
                    540.0 - h
                } else {
                    h
                }
            }
            Fold::Full => h,
            Fold::Mirrored if self.horizontal[0] >= 0.0 => h.abs(),
            Fold::Mirrored => h,
        };
        let v = match self.photometry {
            Photometry::A | Photometry::B if self.vertical[0] >= 0.0 => v.abs(),
            _ => v,
        };
        let (Some((hi, ht)), Some((vi, vt))) =
            (segment(&self.horizontal, h), segment(&self.vertical, v))
        else {
            return 0.0;
        };
        let nv = self.vertical.len();
        let at = |i: usize, j: usize| {
            let i = i.min(self.horizontal.len() - 1);
            let j = j.min(nv - 1);
            self.candela[i * nv + j]
        };
        let lo = at(hi, vi) * (1.0 - vt) + at(hi, vi + 1) * vt;
        let hi_ = at(hi + 1, vi) * (1.0 - vt) + at(hi + 1, vi + 1) * vt;
        lo * (1.0 - ht) + hi_ * ht
    }

    /// The finest step between distinct angles (degrees): what the raster must resolve.
    fn finest_step(&self) -> f32 {
        let step = |a: &[f32]| {
            a.windows(2)
                .map(|w| w[1] - w[0])
                .filter(|&s| s > 1e-3)
                .fold(f32::INFINITY, f32::min)
        };
        step(&self.vertical).min(step(&self.horizontal))
    }

    /// Side of the equal-area image: pixels about an eighth of the finest angle step
    /// across (nearest-pixel lookups are then within a sixteenth of a step of the file:
    /// about 2% of a smooth distribution's value at 5° steps), at most [`MAX_RES`].
    pub fn resolution(&self) -> usize {
        // an N² equal-area image has pixels of √(4π)/N radians
        let step = self.finest_step().to_radians();
        let n = if step.is_finite() {
            (8.0 * (4.0 * std::f32::consts::PI).sqrt() / step).ceil() as usize
        } else {
            MIN_RES
        };
        (n.clamp(MIN_RES, MAX_RES) + 1) & !1
    }

    /// The distribution as an equal-area profile (local frame as the module says).
    pub fn profile(&self) -> Profile {
        let n = self.resolution();
        let mut img = Image::new(n, n);
        const SUB: usize = 2;
        for y in 0..n {
            for x in 0..n {
                let mut sum = 0.0;
                for k in 0..SUB * SUB {
                    let st = Vec2::new(
                        (x as f32 + ((k % SUB) as f32 + 0.5) / SUB as f32) / n as f32,
                        (y as f32 + ((k / SUB) as f32 + 0.5) / SUB as f32) / n as f32,
                    );
                    sum += self.candela(equal_area_square_to_sphere(st).normalize());
                }
                img.set(x, y, Vec3::splat(sum / (SUB * SUB) as f32));
            }
        }
        Profile::equal_area(Arc::new(img), "ies")
    }
}

/// The segment of sorted `a` holding `x` and the position in it (None outside `a`'s
/// range; one angle holds only itself, to within rounding).
fn segment(a: &[f32], x: f32) -> Option<(usize, f32)> {
    let (first, last) = (a[0], a[a.len() - 1]);
    const EPS: f32 = 1e-3;
    if x < first - EPS || x > last + EPS {
        return None;
    }
    if a.len() == 1 {
        return Some((0, 0.0));
    }
    let x = x.clamp(first, last);
    // the last i with a[i] <= x, below the final angle
    let i = a
        .partition_point(|&v| v <= x)
        .saturating_sub(1)
        .min(a.len() - 2);
    let w = a[i + 1] - a[i];
    Some((i, if w > 0.0 { (x - a[i]) / w } else { 1.0 }))
}

/// Reads `path` once per loader: fixtures sharing a file share its profile.
pub fn cached_profile(
    cache: &mut std::collections::HashMap<std::path::PathBuf, Arc<Profile>>,
    path: &Path,
    warnings: &mut Vec<Warning>,
) -> Result<Arc<Profile>, SceneError> {
    if let Some(p) = cache.get(path) {
        return Ok(p.clone());
    }
    let p = Arc::new(Ies::read(path, warnings)?.profile());
    cache.insert(path.to_path_buf(), p.clone());
    Ok(p)
}

#[cfg(test)]
mod tests;
