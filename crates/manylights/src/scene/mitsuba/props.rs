//! Typed access to a Mitsuba plugin element's parameters, remembering which were used so
//! that the rest can be reported (with file:line) instead of being silently ignored.

use super::xml::Element;
use crate::math::{Rgb, Transform};
use crate::scene::{Location, SceneError, Warning};
use glam::{Mat4, Vec3};
use std::cell::RefCell;

/// Tags that hold a parameter value (the rest are nested plugins).
pub const PROPERTY_TAGS: &[&str] = &[
    "float",
    "integer",
    "boolean",
    "string",
    "rgb",
    "srgb",
    "spectrum",
    "point",
    "vector",
    "transform",
    "blackbody",
];

pub struct Props<'a> {
    pub el: &'a Element,
    /// "bsdf 'roughplastic'" — for messages.
    pub what: String,
    used: RefCell<Vec<bool>>,
}

pub fn parse_floats(s: &str, loc: &Location, what: &str) -> Result<Vec<f32>, SceneError> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f32>()
                .map_err(|_| SceneError::invalid(loc, format!("{what}: '{t}' is not a number")))
        })
        .collect()
}

fn parse_vec3(s: &str, loc: &Location, what: &str) -> Result<Vec3, SceneError> {
    let v = parse_floats(s, loc, what)?;
    match v.len() {
        1 => Ok(Vec3::splat(v[0])),
        3 => Ok(Vec3::new(v[0], v[1], v[2])),
        n => Err(SceneError::invalid(
            loc,
            format!("{what}: expected 3 numbers, found {n}"),
        )),
    }
}

fn finite(v: f32, loc: &Location, what: &str) -> Result<f32, SceneError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SceneError::invalid(
            loc,
            format!("{what} must be finite, got {v}"),
        ))
    }
}

/// Parses a `<transform>` element's operations (applied in order, each after the last).
pub fn parse_transform(el: &Element) -> Result<Transform, SceneError> {
    let mut m = Mat4::IDENTITY;
    for op in &el.children {
        let loc = &op.loc;
        let xyz = |dflt: f32| -> Result<Vec3, SceneError> {
            if let Some(v) = op.attr("value") {
                return parse_vec3(v, loc, &op.tag);
            }
            let c = |n: &str| -> Result<f32, SceneError> {
                match op.attr(n) {
                    Some(s) => s.trim().parse::<f32>().map_err(|_| {
                        SceneError::invalid(loc, format!("<{}> {n}='{s}' is not a number", op.tag))
                    }),
                    None => Ok(dflt),
                }
            };
            Ok(Vec3::new(c("x")?, c("y")?, c("z")?))
        };
        let t = match op.tag.as_str() {
            "translate" => Mat4::from_translation(xyz(0.0)?),
            "scale" => Mat4::from_scale(xyz(1.0)?),
            "rotate" => {
                let angle: f32 = op
                    .attr("angle")
                    .ok_or_else(|| SceneError::invalid(loc, "<rotate> needs an angle"))?
                    .trim()
                    .parse()
                    .map_err(|_| SceneError::invalid(loc, "<rotate> angle is not a number"))?;
                let axis = xyz(0.0)?;
                if axis.length_squared() == 0.0 {
                    return Err(SceneError::invalid(loc, "<rotate> axis is zero"));
                }
                Mat4::from_axis_angle(axis.normalize(), angle.to_radians())
            }
            "matrix" => {
                let v = parse_floats(op.attr("value").unwrap_or(""), loc, "<matrix>")?;
                match v.len() {
                    16 => Mat4::from_cols_array(&[
                        v[0], v[4], v[8], v[12], v[1], v[5], v[9], v[13], v[2], v[6], v[10], v[14],
                        v[3], v[7], v[11], v[15],
                    ]),
                    9 => Mat4::from_cols_array(&[
                        v[0], v[3], v[6], 0.0, v[1], v[4], v[7], 0.0, v[2], v[5], v[8], 0.0, 0.0,
                        0.0, 0.0, 1.0,
                    ]),
                    n => {
                        return Err(SceneError::invalid(
                            loc,
                            format!("<matrix> needs 16 (or 9) numbers, found {n}"),
                        ))
                    }
                }
            }
            "lookat" => {
                let g = |n: &str| -> Result<Vec3, SceneError> {
                    parse_vec3(
                        op.attr(n).ok_or_else(|| {
                            SceneError::invalid(loc, format!("<lookat> needs '{n}'"))
                        })?,
                        loc,
                        "<lookat>",
                    )
                };
                let up = match op.attr("up") {
                    Some(u) => parse_vec3(u, loc, "<lookat>")?,
                    None => Vec3::Y,
                };
                Transform::look_at(g("origin")?, g("target")?, up)
                    .ok_or_else(|| {
                        SceneError::invalid(
                            loc,
                            "<lookat>: origin equals target or up is parallel to the view",
                        )
                    })?
                    .m
            }
            other => {
                return Err(SceneError::invalid(
                    loc,
                    format!("unknown transform operation <{other}>"),
                ))
            }
        };
        m = t * m;
    }
    let t = Transform::new(m);
    if !t.is_valid() {
        return Err(SceneError::invalid(
            &el.loc,
            "transform is singular or not finite",
        ));
    }
    Ok(t)
}

impl<'a> Props<'a> {
    pub fn new(el: &'a Element, kind: &str) -> Props<'a> {
        let ty = el.attr("type").unwrap_or("?");
        Props {
            el,
            what: format!("{kind} '{ty}'"),
            used: RefCell::new(vec![false; el.children.len()]),
        }
    }

    pub fn ty(&self) -> &str {
        self.el.attr("type").unwrap_or("")
    }

    pub fn loc(&self) -> &Location {
        &self.el.loc
    }

    /// Index and element of the parameter `name` (any property tag, or a named plugin/ref).
    fn find(&self, name: &str) -> Option<(usize, &'a Element)> {
        self.el
            .children
            .iter()
            .enumerate()
            .find(|(_, c)| c.attr("name") == Some(name))
    }

    fn take(&self, name: &str) -> Option<&'a Element> {
        let (i, e) = self.find(name)?;
        self.used.borrow_mut()[i] = true;
        Some(e)
    }

    /// Marks parameters as consumed without reading them (cosmetic options we honour by
    /// ignoring, such as an output pixel format).
    pub fn ignore(&self, names: &[&str]) {
        for n in names {
            self.take(n);
        }
    }

    pub fn has(&self, name: &str) -> bool {
        self.find(name).is_some()
    }

    fn raw(&self, name: &str) -> Option<(&'a Element, &'a str)> {
        let e = self.take(name)?;
        Some((
            e,
            e.attrs
                .iter()
                .find(|(k, _)| k == "value")
                .map(|(_, v)| v.as_str())
                .unwrap_or(""),
        ))
    }

    pub fn float(&self, name: &str, default: f32) -> Result<f32, SceneError> {
        match self.raw(name) {
            None => Ok(default),
            Some((e, v)) => {
                if !matches!(e.tag.as_str(), "float" | "integer") {
                    return Err(SceneError::invalid(
                        &e.loc,
                        format!("{}: '{name}' must be a float", self.what),
                    ));
                }
                let f: f32 = v.trim().parse().map_err(|_| {
                    SceneError::invalid(
                        &e.loc,
                        format!("{}: '{name}'='{v}' is not a number", self.what),
                    )
                })?;
                finite(f, &e.loc, name)
            }
        }
    }

    pub fn int(&self, name: &str, default: i64) -> Result<i64, SceneError> {
        match self.raw(name) {
            None => Ok(default),
            Some((e, v)) => {
                let t = v.trim();
                t.parse::<i64>().or_else(|_| {
                    // accept "64.0" as Mitsuba does for integers written as floats
                    match t.parse::<f64>() {
                        Ok(f) if f.fract() == 0.0 && f.abs() < 1e15 => Ok(f as i64),
                        _ => Err(SceneError::invalid(
                            &e.loc,
                            format!("{}: '{name}'='{v}' is not an integer", self.what),
                        )),
                    }
                })
            }
        }
    }

    pub fn bool(&self, name: &str, default: bool) -> Result<bool, SceneError> {
        match self.raw(name) {
            None => Ok(default),
            Some((e, v)) => match v.trim() {
                "true" | "1" => Ok(true),
                "false" | "0" => Ok(false),
                _ => Err(SceneError::invalid(
                    &e.loc,
                    format!("{}: '{name}'='{v}' is not a boolean", self.what),
                )),
            },
        }
    }

    /// A `<string>` parameter (other tags of that name are left for the typed getters).
    pub fn string(&self, name: &str) -> Option<(String, Location)> {
        let (_, e) = self.find(name)?;
        if e.tag != "string" {
            return None;
        }
        let (e, v) = self.raw(name)?;
        Some((v.to_string(), e.loc.clone()))
    }

    pub fn point(&self, name: &str) -> Result<Option<Vec3>, SceneError> {
        match self.take(name) {
            None => Ok(None),
            Some(e) => {
                if let Some(v) = e.attr("value") {
                    return parse_vec3(v, &e.loc, name).map(Some);
                }
                let c = |n: &str| -> Result<f32, SceneError> {
                    e.attr(n).unwrap_or("0").trim().parse().map_err(|_| {
                        SceneError::invalid(&e.loc, format!("{name}.{n} is not a number"))
                    })
                };
                Ok(Some(Vec3::new(c("x")?, c("y")?, c("z")?)))
            }
        }
    }

    pub fn transform(&self, name: &str) -> Result<Option<Transform>, SceneError> {
        match self.take(name) {
            None => Ok(None),
            Some(e) if e.tag == "transform" => parse_transform(e).map(Some),
            Some(e) => Err(SceneError::invalid(
                &e.loc,
                format!("{}: '{name}' must be a <transform>", self.what),
            )),
        }
    }

    /// A colour parameter given as rgb/srgb/spectrum/float. Spectra given as wavelength
    /// samples are reduced to their mean, with a warning.
    pub fn color(
        &self,
        name: &str,
        warnings: &mut Vec<Warning>,
    ) -> Result<Option<Rgb>, SceneError> {
        let Some(e) = self.find(name).map(|(_, e)| e) else {
            return Ok(None);
        };
        if !matches!(
            e.tag.as_str(),
            "rgb" | "srgb" | "spectrum" | "float" | "integer" | "blackbody"
        ) {
            return Ok(None); // a texture: the caller asks for it with `texture_el`
        }
        self.take(name);
        color_value(e, warnings).map(Some)
    }

    /// The element of a parameter that is a nested plugin or reference (`<texture name=…>`,
    /// `<ref name=… id=…>`).
    pub fn plugin(&self, name: &str) -> Option<&'a Element> {
        let (i, e) = self.find(name)?;
        if PROPERTY_TAGS.contains(&e.tag.as_str()) {
            return None;
        }
        self.used.borrow_mut()[i] = true;
        Some(e)
    }

    /// Unnamed nested plugins of the given tag (and unnamed `<ref>`s), marked used.
    pub fn children(&self, tag: &str) -> Vec<&'a Element> {
        let mut out = Vec::new();
        for (i, c) in self.el.children.iter().enumerate() {
            if (c.tag == tag || c.tag == "ref") && c.attr("name").is_none() {
                if c.tag == "ref" && tag != "ref" {
                    continue;
                }
                self.used.borrow_mut()[i] = true;
                out.push(c);
            }
        }
        out
    }

    /// The first nested plugin of the given tag, named or not, marked used (Mitsuba's
    /// `bumpmap` takes its height texture under any name).
    pub fn first_child(&self, tag: &str) -> Option<&'a Element> {
        let i = self.el.children.iter().position(|c| c.tag == tag)?;
        self.used.borrow_mut()[i] = true;
        Some(&self.el.children[i])
    }

    /// Unnamed `<ref id=…/>` children, marked used.
    pub fn refs(&self) -> Vec<&'a Element> {
        self.children("ref")
    }

    /// Reports every parameter or nested element that was never read.
    pub fn finish(self, warnings: &mut Vec<Warning>) {
        let used = self.used.borrow();
        for (i, c) in self.el.children.iter().enumerate() {
            if used[i] {
                continue;
            }
            let what = match c.attr("name") {
                Some(n) => format!("unused parameter '{n}' of {}", self.what),
                None => format!("unused <{}> inside {}", c.tag, self.what),
            };
            warnings.push(Warning {
                loc: Some(c.loc.clone()),
                message: format!("{what} (not supported; ignored)"),
            });
        }
    }
}

/// Value of an rgb/srgb/spectrum/float element as linear RGB.
pub fn color_value(e: &Element, warnings: &mut Vec<Warning>) -> Result<Rgb, SceneError> {
    let v = e.attr("value").unwrap_or("");
    match e.tag.as_str() {
        "rgb" | "float" | "integer" => parse_vec3(v, &e.loc, "colour").and_then(|c| {
            if c.is_finite() {
                Ok(c)
            } else {
                Err(SceneError::invalid(&e.loc, "colour must be finite"))
            }
        }),
        "srgb" => {
            let c = if v.trim_start().starts_with('#') {
                let h = v.trim().trim_start_matches('#');
                let p = |i: usize| {
                    u8::from_str_radix(h.get(i..i + 2).unwrap_or("00"), 16).unwrap_or(0) as f32
                        / 255.0
                };
                Vec3::new(p(0), p(2), p(4))
            } else {
                parse_vec3(v, &e.loc, "colour")?
            };
            Ok(crate::image::srgb_to_linear(c))
        }
        "spectrum" => {
            if e.attr("filename").is_some() {
                warnings.push(Warning {
                    loc: Some(e.loc.clone()),
                    message: "spectra from files are not supported; using 0.5 (grey)".into(),
                });
                return Ok(Vec3::splat(0.5));
            }
            if v.contains(':') {
                let mut vals = Vec::new();
                for pair in v.split(',') {
                    let mut it = pair.split(':');
                    let (Some(_), Some(x)) = (it.next(), it.next()) else {
                        return Err(SceneError::invalid(
                            &e.loc,
                            format!("bad spectrum entry '{pair}'"),
                        ));
                    };
                    vals.push(x.trim().parse::<f32>().map_err(|_| {
                        SceneError::invalid(&e.loc, format!("bad spectrum value '{x}'"))
                    })?);
                }
                let mean = vals.iter().sum::<f32>() / vals.len().max(1) as f32;
                warnings.push(Warning {
                    loc: Some(e.loc.clone()),
                    message: "sampled spectrum reduced to its mean (the renderer is RGB)".into(),
                });
                return Ok(Vec3::splat(mean));
            }
            parse_vec3(v, &e.loc, "spectrum")
        }
        "blackbody" => {
            warnings.push(Warning {
                loc: Some(e.loc.clone()),
                message: "blackbody spectra are approximated by white".into(),
            });
            Ok(Vec3::ONE)
        }
        t => Err(SceneError::invalid(
            &e.loc,
            format!("<{t}> is not a colour"),
        )),
    }
}
