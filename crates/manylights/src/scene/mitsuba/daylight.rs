//! Mitsuba's daylight emitters → [`SunSky`]: Mitsuba 3's `sunsky` (+z up in its frame) and
//! Mitsuba 0.6's `sunsky`, `sun` and `sky` (+y up; camelCase names arrive here upgraded to
//! snake_case). The sun comes from `sun_direction` (world, towards the sun) or from
//! place, date and time; both given: the direction wins, with a warning (as Mitsuba 0.6
//! decides; Mitsuba 3 refuses the file).

use super::props::Props;
use super::Loader;
use crate::light::sunsky::{
    self, sun_direction_y_up, sun_direction_z_up, sun_position, DateTime, Location, SunSky,
    SUN_APERTURE_DEG, TURBIDITY_RANGE,
};
use crate::math::{Rgb, Transform};
use crate::scene::desc::LightDesc;
use crate::scene::SceneError;
use glam::Vec3;

const TIME_PARAMS: &[&str] = &[
    "latitude",
    "longitude",
    "timezone",
    "year",
    "month",
    "day",
    "hour",
    "minute",
    "second",
];

impl<'a> Loader<'a> {
    /// `ty` is `sunsky`, `sun` or `sky`; `v3`: a Mitsuba 3 file.
    pub(super) fn daylight(
        &mut self,
        p: &Props,
        ty: &str,
        v3: bool,
        to_world: Option<Transform>,
    ) -> Result<Vec<LightDesc>, SceneError> {
        let loc = p.loc().clone();
        let what = format!("emitter '{ty}'");
        // the model's frame (+z up) in the world
        let frame = if v3 {
            to_world.unwrap_or_default()
        } else {
            sunsky::y_up().then(&to_world.unwrap_or_default())
        };
        let mut turbidity = p.float("turbidity", 3.0)?;
        if !(TURBIDITY_RANGE.0..=TURBIDITY_RANGE.1).contains(&turbidity) {
            let t = turbidity.clamp(TURBIDITY_RANGE.0, TURBIDITY_RANGE.1);
            self.warn(
                &loc,
                format!(
                    "{what}: turbidity {turbidity} is outside the model's range 1–10; using {t}"
                ),
            );
            turbidity = t;
        }
        let default_albedo = if v3 { 0.3 } else { 0.2 };
        let mut albedo = p
            .color("albedo", &mut self.desc.warnings)?
            .unwrap_or(Rgb::splat(default_albedo));
        if albedo.min_element() < 0.0 || albedo.max_element() > 1.0 {
            let a = albedo.clamp(Rgb::ZERO, Rgb::ONE);
            self.warn(
                &loc,
                format!("{what}: albedo {albedo} must lie in [0, 1]; using {a}"),
            );
            albedo = a;
        }
        // scales: Mitsuba 0.6's `scale` is the default of both (and the whole of `sun`/`sky`)
        let scale = p.float("scale", 1.0)?;
        let mut sun_scale = p.float("sun_scale", scale)?;
        let mut sky_scale = p.float("sky_scale", scale)?;
        for (name, v) in [("sun_scale", sun_scale), ("sky_scale", sky_scale)] {
            if v < 0.0 {
                return Err(SceneError::invalid(
                    &loc,
                    format!("{what}: '{name}' must not be negative (got {v})"),
                ));
            }
        }
        match ty {
            "sun" => sky_scale = 0.0,
            "sky" => sun_scale = 0.0,
            _ => {}
        }
        let aperture = if v3 {
            p.float("sun_aperture", SUN_APERTURE_DEG)?
        } else {
            SUN_APERTURE_DEG * p.float("sun_radius_scale", 1.0)?
        };
        if !(0.0..180.0).contains(&aperture) {
            return Err(SceneError::invalid(
                &loc,
                format!("{what}: the sun's aperture must lie in [0°, 180°) (0: a directional sun; got {aperture}°)"),
            ));
        }
        if p.bool("complex_sun", false)? {
            self.warn(
                &loc,
                format!("{what}: 'complex_sun' (limb darkening) is not modelled; the sun's disk is uniform"),
            );
        }
        if !v3 {
            if p.float("stretch", 1.0)? != 1.0 {
                self.warn(&loc, format!("{what}: 'stretch' is not supported; ignored"));
            }
            if p.bool("extend", false)? {
                self.warn(
                    &loc,
                    format!("{what}: 'extend' (sky below the horizon) is not supported; the ground is black"),
                );
            }
            p.ignore(&["resolution", "sampling_weight"]);
        }
        let sun = self.sun_local(p, &what, v3, &frame)?;
        let sky = SunSky {
            to_world: frame,
            sun,
            turbidity,
            albedo,
            sun_scale,
            sky_scale,
            sun_aperture_deg: aperture,
        };
        if sky.sun_elevation() < 0.0 && sun_scale > 0.0 {
            self.warn(
                &loc,
                format!(
                    "{what}: the sun is {:.1}° below the horizon: no sun, and the sky of a sun on the horizon",
                    -sky.sun_elevation().to_degrees()
                ),
            );
        }
        let mut out = Vec::new();
        if aperture == 0.0 {
            // (Mitsuba 0.6's sunRadiusScale 0: a directional sun of the same irradiance)
            let e = sunsky::sun_irradiance(sky.turbidity, sky.sun_elevation()) * sun_scale;
            if e.max_element() > 0.0 {
                out.push(LightDesc::Directional {
                    direction: -sky.sun_world(),
                    irradiance: e,
                });
            }
            out.push(LightDesc::SunSky(SunSky {
                sun_scale: 0.0,
                sun_aperture_deg: SUN_APERTURE_DEG,
                ..sky
            }));
        } else {
            out.push(LightDesc::SunSky(sky));
        }
        Ok(out)
    }

    /// The unit direction towards the sun in the model's frame.
    fn sun_local(
        &mut self,
        p: &Props,
        what: &str,
        v3: bool,
        frame: &Transform,
    ) -> Result<Vec3, SceneError> {
        let loc = p.loc().clone();
        let timed: Vec<&str> = TIME_PARAMS.iter().copied().filter(|n| p.has(n)).collect();
        if let Some(d) = p.point("sun_direction")? {
            if !(d.length_squared() > 0.0) || !d.is_finite() {
                return Err(SceneError::invalid(
                    &loc,
                    format!("{what}: 'sun_direction' must be a non-zero vector"),
                ));
            }
            if !timed.is_empty() {
                self.warn(
                    &loc,
                    format!(
                        "{what}: both 'sun_direction' and a place/time ({}) are given; the direction wins",
                        timed.join(", ")
                    ),
                );
                p.ignore(TIME_PARAMS);
            }
            return Ok(frame.inv.transform_vector3(d).normalize());
        }
        let f = |name: &str, default: f64| -> Result<f64, SceneError> {
            Ok(p.float(name, default as f32)? as f64)
        };
        let at = Location {
            latitude: f("latitude", sunsky::TOKYO.latitude)?,
            longitude: f("longitude", sunsky::TOKYO.longitude)?,
            timezone: f("timezone", sunsky::TOKYO.timezone)?,
        };
        let d = sunsky::DEFAULT_DATE;
        let when = DateTime {
            year: p.int("year", d.year as i64)? as i32,
            month: p.int("month", d.month as i64)? as i32,
            day: p.int("day", d.day as i64)? as i32,
            hour: f("hour", d.hour)?,
            minute: f("minute", d.minute)?,
            second: f("second", d.second)?,
        };
        sunsky::check_place_and_time(&at, &when)
            .map_err(|m| SceneError::invalid(&loc, format!("{what}: {m}")))?;
        let (zenith, azimuth) = sun_position(&when, &at);
        Ok(if v3 {
            sun_direction_z_up(zenith, azimuth)
        } else {
            // Mitsuba 0.6's +y-up frame, turned into the model's
            sunsky::y_up()
                .inv
                .transform_vector3(sun_direction_y_up(zenith, azimuth))
        })
    }
}
