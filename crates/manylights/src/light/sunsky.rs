//! Sun and sky: the Hošek–Wilkie sky (2012) and solar irradiance (2013), in the RGB units of
//! Mitsuba 3's `sunsky` emitter, and the sun's position from a place, a date and a time
//! (Blanco-Muriel et al. 2001, "Computing the solar vector").
//!
//! The sky is smooth, so it becomes an environment map rasterised from the model
//! ([`SunSky::bake_sky`], [`SKY_WIDTH`] × [`SKY_HEIGHT`]: 0.35° per pixel) and then takes
//! part in everything an environment map does (importance sampling, virtual lights, light
//! cuts). The sun is a disk of uniform radiance, [`Light::Sun`](super::Light::Sun): one
//! light, sampled over its cone, whose irradiance does not depend on its aperture.
//!
//! Frame: the model's local +z is up (Mitsuba 3's convention); `to_world` places it.
//! The tables (`data/hosek_wilkie_rgb.bin`, 18 kB) come from the model's authors (3-clause
//! BSD, `data/HOSEK_WILKIE_LICENSE`) through `tools/sunsky/make_dataset.py`.

use crate::image::Image;
use crate::math::{latlong_to_dir, Rgb, Transform, PI};
use glam::{DVec3, Mat4, Vec3};

const DATA: &[u8] = include_bytes!("../../data/hosek_wilkie_rgb.bin");
const TURBIDITIES: usize = 10;
const CONTROL_POINTS: usize = 6;
const PARAMS: usize = 9;
/// Sun elevations of the irradiance table: 2°, 5°, …, 89°.
const SUN_ELEVATIONS: usize = 30;
const SKY_PARAMS_LEN: usize = TURBIDITIES * 2 * CONTROL_POINTS * 3 * PARAMS;
const SKY_RADIANCE_LEN: usize = TURBIDITIES * 2 * CONTROL_POINTS * 3;
const SUN_LEN: usize = TURBIDITIES * SUN_ELEVATIONS * 3;
const _: () = assert!(DATA.len() == 4 * (SKY_PARAMS_LEN + SKY_RADIANCE_LEN + SUN_LEN));

/// Mitsuba 3's RGB scale of the sky model (1 / ∫ȳ of its spectral tables).
const CIE_Y_NORMALIZATION: f64 = 1.0 / 106.750_259_399_414_06;
/// The sun's apparent diameter (degrees), Mitsuba 3's `sun_aperture` default.
pub const SUN_APERTURE_DEG: f32 = 0.5358;
/// Resolution of the rasterised sky (lat-long, 2:1).
pub const SKY_WIDTH: usize = 1024;
pub const SKY_HEIGHT: usize = 512;
/// The model's range of turbidity.
pub const TURBIDITY_RANGE: (f32, f32) = (1.0, 10.0);

#[inline]
fn table(i: usize) -> f64 {
    let b = &DATA[4 * i..4 * i + 4];
    f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64
}

/// Index and weight of the linear interpolation at fractional position `x` in `n` levels.
#[inline]
fn lerp_index(x: f64, n: usize) -> (usize, f64) {
    let x = x.clamp(0.0, (n - 1) as f64);
    let i = (x.floor() as usize).min(n - 2);
    (i, x - i as f64)
}

/// A sun-and-sky emitter, as scene files describe it.
#[derive(Clone, Debug, PartialEq)]
pub struct SunSky {
    /// The model's frame (local +z up) in the world.
    pub to_world: Transform,
    /// Unit direction towards the sun, in the local frame.
    pub sun: Vec3,
    /// Atmospheric turbidity, 1 (clear, arctic) to 10 (hazy).
    pub turbidity: f32,
    /// Ground albedo per channel, 0–1.
    pub albedo: Rgb,
    pub sun_scale: f32,
    pub sky_scale: f32,
    /// The sun's apparent diameter (degrees); a larger sun keeps its irradiance.
    pub sun_aperture_deg: f32,
}

impl Default for SunSky {
    fn default() -> SunSky {
        SunSky {
            to_world: Transform::IDENTITY,
            sun: Vec3::new(0.0, 0.0, 1.0),
            turbidity: 3.0,
            albedo: Rgb::splat(0.3),
            sun_scale: 1.0,
            sky_scale: 1.0,
            sun_aperture_deg: SUN_APERTURE_DEG,
        }
    }
}

/// The sky's radiance function for one sun position: the model's nine parameters and its
/// mean radiance per channel, interpolated over turbidity, albedo and solar elevation.
#[derive(Clone, Debug)]
pub struct SkyModel {
    params: [[f64; PARAMS]; 3],
    radiance: [f64; 3],
    sun: DVec3,
}

impl SkyModel {
    /// `sun`: unit direction towards the sun, local frame; below the horizon the sky is
    /// the one of a sun on the horizon (twilight is beyond the model).
    pub fn new(turbidity: f32, albedo: Rgb, sun: Vec3) -> SkyModel {
        let sun = sun.as_dvec3().normalize();
        let elevation = sun.z.clamp(0.0, 1.0).asin();
        // the model's control points are spaced in (elevation / 90°)^(1/3)
        let x = (elevation * 2.0 / std::f64::consts::PI)
            .cbrt()
            .min(1.0 - f64::EPSILON);
        let bezier = [1.0, 5.0, 10.0, 10.0, 5.0, 1.0];
        let (ti, tf) = lerp_index(turbidity as f64 - 1.0, TURBIDITIES);
        // value at [turbidity][albedo][control point][channel][k] of a table of `width`
        let interp = |base: usize, width: usize, c: usize, k: usize| -> f64 {
            let mut v = 0.0;
            for (t, wt) in [(ti, 1.0 - tf), (ti + 1, tf)] {
                for (a, wa) in [(0usize, 1.0 - albedo[c] as f64), (1, albedo[c] as f64)] {
                    for (p, b) in bezier.iter().enumerate() {
                        let wb = b * x.powi(p as i32) * (1.0 - x).powi(5 - p as i32);
                        let i = (((t * 2 + a) * CONTROL_POINTS + p) * 3 + c) * width + k;
                        v += wt * wa * wb * table(base + i);
                    }
                }
            }
            v
        };
        let mut params = [[0.0; PARAMS]; 3];
        let mut radiance = [0.0; 3];
        for c in 0..3 {
            for (k, p) in params[c].iter_mut().enumerate() {
                *p = interp(0, PARAMS, c, k);
            }
            radiance[c] = interp(SKY_PARAMS_LEN, 1, c, 0);
        }
        SkyModel {
            params,
            radiance,
            sun,
        }
    }

    /// Radiance from local unit direction `d` (zero below the horizon).
    pub fn eval(&self, d: Vec3) -> Rgb {
        let d = d.as_dvec3();
        let cos_theta = d.z;
        if cos_theta < 0.0 {
            return Rgb::ZERO;
        }
        let cos_gamma = d.dot(self.sun).clamp(-1.0, 1.0);
        let gamma = cos_gamma.acos();
        let mut out = [0.0f32; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let [a, b, cc, dd, e, f, g, i, h] = self.params[c];
            let chi = (1.0 + cos_gamma * cos_gamma) / (1.0 + h * h - 2.0 * h * cos_gamma).powf(1.5);
            let c1 = 1.0 + a * (b / (cos_theta + 0.01)).exp();
            let c2 = cc
                + dd * (e * gamma).exp()
                + f * cos_gamma * cos_gamma
                + g * chi
                + i * cos_theta.sqrt();
            *o = (c1 * c2 * self.radiance[c] * CIE_Y_NORMALIZATION).max(0.0) as f32;
        }
        Rgb::from_array(out)
    }
}

/// The sun's irradiance (W m⁻² in Mitsuba 3's RGB units) at `elevation` radians above the
/// horizon through an atmosphere of `turbidity`; zero below the horizon.
pub fn sun_irradiance(turbidity: f32, elevation: f32) -> Rgb {
    if elevation < 0.0 {
        return Rgb::ZERO;
    }
    let (ti, tf) = lerp_index(turbidity as f64 - 1.0, TURBIDITIES);
    let (ei, ef) = lerp_index((elevation.to_degrees() as f64 - 2.0) / 3.0, SUN_ELEVATIONS);
    let base = SKY_PARAMS_LEN + SKY_RADIANCE_LEN;
    let mut out = [0.0f32; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut v = 0.0;
        for (t, wt) in [(ti, 1.0 - tf), (ti + 1, tf)] {
            for (e, we) in [(ei, 1.0 - ef), (ei + 1, ef)] {
                v += wt * we * table(base + (t * SUN_ELEVATIONS + e) * 3 + c);
            }
        }
        *o = v.max(0.0) as f32;
    }
    Rgb::from_array(out)
}

/// A rotation taking an environment map's local frame (+y up, [`latlong_to_dir`]) to the
/// model's (+z up): (x, y, z) → (z, x, y).
fn envmap_to_model() -> Transform {
    Transform::new(Mat4::from_cols(
        glam::Vec4::new(0.0, 1.0, 0.0, 0.0),
        glam::Vec4::new(0.0, 0.0, 1.0, 0.0),
        glam::Vec4::new(1.0, 0.0, 0.0, 0.0),
        glam::Vec4::W,
    ))
}

impl SunSky {
    /// The sun's elevation above the local horizon (radians; negative below it).
    pub fn sun_elevation(&self) -> f32 {
        self.sun.normalize_or_zero().z.clamp(-1.0, 1.0).asin()
    }

    /// The sun's half aperture (radians) and 1 − its cosine, to full precision.
    pub fn sun_cone(&self) -> (f32, f32) {
        let half = (0.5 * self.sun_aperture_deg as f64).to_radians();
        (half as f32, (2.0 * (0.5 * half).sin().powi(2)) as f32)
    }

    /// Radiance of the sun's disk (zero when it is below the horizon or scaled off).
    pub fn sun_radiance(&self) -> Rgb {
        let (_, one_minus_cos) = self.sun_cone();
        let omega = 2.0 * PI * one_minus_cos;
        sun_irradiance(self.turbidity, self.sun_elevation()) * (self.sun_scale / omega)
    }

    /// World direction towards the sun.
    pub fn sun_world(&self) -> Vec3 {
        self.to_world.vector(self.sun).normalize_or_zero()
    }

    pub fn sky_model(&self) -> SkyModel {
        SkyModel::new(self.turbidity, self.albedo, self.sun)
    }

    /// Sky radiance (without the sun) arriving from world direction `d`.
    pub fn sky_radiance(&self, model: &SkyModel, d: Vec3) -> Rgb {
        let local = self.to_world.inv.transform_vector3(d).normalize_or_zero();
        model.eval(local) * self.sky_scale
    }

    /// The sky rasterised as a lat-long environment map (pixel centres across, rows from
    /// the zenith to the nadir as [`crate::light::Envmap`] reads them), with the frame
    /// that places it: `Envmap::new(image, to_world, 1)` is this sky.
    pub fn bake_sky(&self, width: usize, height: usize) -> (Image, Transform) {
        let model = self.sky_model();
        let to_model = envmap_to_model();
        let mut image = Image::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let uv = glam::Vec2::new(
                    (x as f32 + 0.5) / width as f32,
                    y as f32 / (height.max(2) - 1) as f32,
                );
                let local = to_model.vector(latlong_to_dir(uv));
                image.pixels[y * width + x] = model.eval(local) * self.sky_scale;
            }
        }
        (image, to_model.then(&self.to_world))
    }
}

/// A place on Earth: degrees north and east, and its time zone (hours ahead of UTC).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Location {
    pub latitude: f64,
    pub longitude: f64,
    pub timezone: f64,
}

/// A local date and time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DateTime {
    pub year: i32,
    pub month: i32,
    pub day: i32,
    pub hour: f64,
    pub minute: f64,
    pub second: f64,
}

/// Mitsuba's defaults (both versions): Tokyo, 10 July 2010, 15:00.
pub const TOKYO: Location = Location {
    latitude: 35.6894,
    longitude: 139.6917,
    timezone: 9.0,
};
pub const DEFAULT_DATE: DateTime = DateTime {
    year: 2010,
    month: 7,
    day: 10,
    hour: 15.0,
    minute: 0.0,
    second: 0.0,
};

/// Ranges of a place and a date: latitude ±90°, longitude −180° to 360°, time zone ±14 h, month
/// 1–12, day 1–31, hour 0–24, minute and second 0–60, year 1–9999.
pub fn check_place_and_time(at: &Location, when: &DateTime) -> Result<(), String> {
    let checks: [(&str, f64, f64, f64); 9] = [
        ("latitude", at.latitude, -90.0, 90.0),
        ("longitude", at.longitude, -180.0, 360.0),
        ("timezone", at.timezone, -14.0, 14.0),
        ("year", when.year as f64, 1.0, 9999.0),
        ("month", when.month as f64, 1.0, 12.0),
        ("day", when.day as f64, 1.0, 31.0),
        ("hour", when.hour, 0.0, 24.0),
        ("minute", when.minute, 0.0, 60.0),
        ("second", when.second, 0.0, 60.0),
    ];
    for (name, v, lo, hi) in checks {
        if !(lo..=hi).contains(&v) {
            return Err(format!("'{name}' = {v} is outside {lo}–{hi}"));
        }
    }
    Ok(())
}

/// The sun's zenith angle and azimuth (radians; azimuth from north through east) seen from
/// `at` at local time `when` (the PSA algorithm, accurate to about 0.01° for 1999–2015 and
/// well beyond for rendering elsewhere).
pub fn sun_position(when: &DateTime, at: &Location) -> (f64, f64) {
    let hours = when.hour - at.timezone + (when.minute + when.second / 60.0) / 60.0;
    // Julian day (integer arithmetic truncating towards zero, as the algorithm states)
    let a = (when.month - 14) / 12;
    let jdn = (1461 * (when.year + 4800 + a)) / 4 + (367 * (when.month - 2 - 12 * a)) / 12
        - (3 * ((when.year + 4900 + a) / 100)) / 4
        + when.day
        - 32075;
    let n = jdn as f64 - 0.5 + hours / 24.0 - 2_451_545.0;
    // ecliptic coordinates
    let omega = 2.1429 - 0.001_039_459_4 * n;
    let mean_longitude = 4.895_063 + 0.017_202_791_698 * n;
    let anomaly = 6.240_06 + 0.017_201_969_9 * n;
    let ecliptic_longitude =
        mean_longitude + 0.033_416_07 * anomaly.sin() + 0.000_348_94 * (2.0 * anomaly).sin()
            - 0.000_113_4
            - 0.000_020_3 * omega.sin();
    let obliquity = 0.409_092_8 - 6.214e-9 * n + 0.000_039_6 * omega.cos();
    // celestial coordinates
    let sin_l = ecliptic_longitude.sin();
    let mut right_ascension = (obliquity.cos() * sin_l).atan2(ecliptic_longitude.cos());
    if right_ascension < 0.0 {
        right_ascension += 2.0 * std::f64::consts::PI;
    }
    let declination = (obliquity.sin() * sin_l).asin();
    // local coordinates
    let gmst = 6.697_424_324_2 + 0.065_709_828_3 * n + hours;
    let lmst = (gmst * 15.0 + at.longitude).to_radians();
    let lat = at.latitude.to_radians();
    let hour_angle = lmst - right_ascension;
    let mut zenith = (lat.cos() * hour_angle.cos() * declination.cos()
        + declination.sin() * lat.sin())
    .clamp(-1.0, 1.0)
    .acos();
    let mut azimuth =
        (-hour_angle.sin()).atan2(declination.tan() * lat.cos() - lat.sin() * hour_angle.cos());
    if azimuth < 0.0 {
        azimuth += 2.0 * std::f64::consts::PI;
    }
    // parallax (Earth's mean radius over the astronomical unit, km)
    zenith += 6371.01 / 149_597_890.0 * zenith.sin();
    (zenith, azimuth)
}

/// The direction towards the sun in Mitsuba 3's `sunsky` frame (+z up, azimuth measured
/// from +x at π past north).
pub fn sun_direction_z_up(zenith: f64, azimuth: f64) -> Vec3 {
    let phi = azimuth - std::f64::consts::PI;
    DVec3::new(
        zenith.sin() * phi.cos(),
        zenith.sin() * phi.sin(),
        zenith.cos(),
    )
    .as_vec3()
}

/// The direction towards the sun in Mitsuba 0.6's frame (+y up, north −z, east +x).
pub fn sun_direction_y_up(zenith: f64, azimuth: f64) -> Vec3 {
    DVec3::new(
        azimuth.sin() * zenith.sin(),
        zenith.cos(),
        -azimuth.cos() * zenith.sin(),
    )
    .as_vec3()
}

/// The transform from the model's frame (+z up) to a +y-up frame ((x, y, z) → (y, z, x)):
/// a Mitsuba 0.6 sky's `toWorld` is applied after it.
pub fn y_up() -> Transform {
    Transform::new(envmap_to_model().inv)
}

/// The up axis of a scene lit by [`daylight`]: +y (north −z, east +x: glTF, OBJ, Mitsuba)
/// or +z (north +y, east +x: pbrt, most CAD exports).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Up {
    #[default]
    Y,
    Z,
}

/// Daylight for any scene, as the command line states it: `sun` is `ELEVATION,AZIMUTH`
/// (degrees above the horizon, and from north through east), `YYYY-MM-DDTHH:MM[:SS]@LAT,LON,TZ`
/// (a place and its local time), or `off` (sky only); None: Mitsuba's default place and
/// time (Tokyo, 10 July 2010, 15:00). `turbidity` defaults to 3.
pub fn daylight(sun: Option<&str>, turbidity: Option<f32>, up: Up) -> Result<SunSky, String> {
    let to_world = match up {
        Up::Y => y_up(),
        Up::Z => Transform::IDENTITY,
    };
    let turbidity = turbidity.unwrap_or(3.0);
    if !(TURBIDITY_RANGE.0..=TURBIDITY_RANGE.1).contains(&turbidity) {
        return Err(format!(
            "--sky: turbidity {turbidity} is outside the model's range 1–10"
        ));
    }
    // (zenith, azimuth from north through east)
    let from_time = |when: &DateTime, at: &Location| -> Result<(f64, f64), String> {
        check_place_and_time(at, when).map_err(|e| format!("--sun: {e}"))?;
        Ok(sun_position(when, at))
    };
    let mut sun_scale = 1.0;
    let (zenith, azimuth) = match sun.map(str::trim) {
        None => from_time(&DEFAULT_DATE, &TOKYO)?,
        Some("off") => {
            sun_scale = 0.0;
            (0.0, 0.0)
        }
        Some(spec) if spec.contains('@') => {
            let (when, at) = parse_place_and_time(spec)?;
            from_time(&when, &at)?
        }
        Some(spec) => {
            let v: Vec<f64> = spec
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| format!("--sun '{spec}': expected ELEVATION,AZIMUTH in degrees, YYYY-MM-DDTHH:MM@LAT,LON,TZ or off"))?;
            match v[..] {
                [e, a] if (-90.0..=90.0).contains(&e) && a.is_finite() => {
                    ((90.0 - e).to_radians(), a.to_radians())
                }
                _ => {
                    return Err(format!(
                        "--sun '{spec}': expected ELEVATION (−90–90) and AZIMUTH in degrees"
                    ))
                }
            }
        }
    };
    let y_up_dir = sun_direction_y_up(zenith, azimuth);
    let world = match up {
        // north −z, east +x
        Up::Y => y_up_dir,
        // north +y, east +x
        Up::Z => Vec3::new(y_up_dir.x, -y_up_dir.z, y_up_dir.y),
    };
    Ok(SunSky {
        sun: to_world.inv.transform_vector3(world).normalize(),
        to_world,
        turbidity,
        sun_scale,
        ..Default::default()
    })
}

/// `YYYY-MM-DDTHH:MM[:SS]@LAT,LON,TZ`.
fn parse_place_and_time(spec: &str) -> Result<(DateTime, Location), String> {
    let bad =
        || format!("--sun '{spec}': expected YYYY-MM-DDTHH:MM[:SS]@LATITUDE,LONGITUDE,TIMEZONE");
    let (date_time, place) = spec.split_once('@').ok_or_else(bad)?;
    let (date, time) = date_time.split_once(['T', ' ']).ok_or_else(bad)?;
    let d: Vec<i32> = date
        .split('-')
        .map(|x| x.parse())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let t: Vec<f64> = time
        .split(':')
        .map(|x| x.parse())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let p: Vec<f64> = place
        .split(',')
        .map(|x| x.trim().parse())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let ([year, month, day], [latitude, longitude, timezone]) = match (&d[..], &p[..]) {
        (&[y, mo, da], &[la, lo, tz]) => ([y, mo, da], [la, lo, tz]),
        _ => return Err(bad()),
    };
    let (hour, minute, second) = match t[..] {
        [h, m] => (h, m, 0.0),
        [h, m, s] => (h, m, s),
        _ => return Err(bad()),
    };
    Ok((
        DateTime {
            year,
            month,
            day,
            hour,
            minute,
            second,
        },
        Location {
            latitude,
            longitude,
            timezone,
        },
    ))
}

#[cfg(test)]
mod mitsuba_values;
#[cfg(test)]
mod tests;
