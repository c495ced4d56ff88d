//! pbrt-v4 syntax: a tokenizer that keeps file:line for every token, and the directive /
//! parameter-list grammar (`Shape "trianglemesh" "point3 P" [ … ] "integer indices" 0`).
//! Parameters remember whether the loader used them, so the rest can be warned about.

use crate::scene::{Location, SceneError, Warning};
use std::cell::Cell;
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub enum Tok {
    /// A quoted string (unescaped).
    Str(String),
    /// A bare word: directive name, number, `true`/`false`.
    Word(String),
    Open,
    Close,
}

#[derive(Clone, Debug)]
pub struct Token {
    pub tok: Tok,
    pub line: u32,
}

fn syntax(path: &Path, line: u32, msg: impl Into<String>) -> SceneError {
    SceneError::Syntax {
        loc: Location::new(path, line),
        message: msg.into(),
    }
}

pub fn tokenize(src: &str, path: &Path) -> Result<Vec<Token>, SceneError> {
    let b = src.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut line) = (0usize, 1u32);
    while i < b.len() {
        let c = b[i];
        match c {
            b'\n' => {
                line += 1;
                i += 1;
            }
            b' ' | b'\t' | b'\r' => i += 1,
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'[' => {
                out.push(Token {
                    tok: Tok::Open,
                    line,
                });
                i += 1;
            }
            b']' => {
                out.push(Token {
                    tok: Tok::Close,
                    line,
                });
                i += 1;
            }
            b'"' => {
                let start_line = line;
                i += 1;
                let mut s = Vec::new();
                loop {
                    let Some(&c) = b.get(i) else {
                        return Err(syntax(path, start_line, "unterminated string"));
                    };
                    i += 1;
                    match c {
                        b'"' => break,
                        b'\n' => return Err(syntax(path, start_line, "newline inside a string")),
                        b'\\' => {
                            let e = b
                                .get(i)
                                .copied()
                                .ok_or_else(|| syntax(path, start_line, "unterminated string"))?;
                            i += 1;
                            s.push(match e {
                                b'n' => b'\n',
                                b't' => b'\t',
                                b'b' => 8,
                                b'f' => 12,
                                b'r' => b'\r',
                                other => other,
                            });
                        }
                        c => s.push(c),
                    }
                }
                out.push(Token {
                    tok: Tok::Str(String::from_utf8_lossy(&s).into_owned()),
                    line: start_line,
                });
            }
            _ => {
                let start = i;
                while i < b.len()
                    && !matches!(
                        b[i],
                        b' ' | b'\t' | b'\r' | b'\n' | b'"' | b'[' | b']' | b'#'
                    )
                {
                    i += 1;
                }
                out.push(Token {
                    tok: Tok::Word(String::from_utf8_lossy(&b[start..i]).into_owned()),
                    line,
                });
            }
        }
    }
    Ok(out)
}

#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    Num(Vec<f64>),
    Str(Vec<String>),
    Bool(Vec<bool>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::Num(v) => v.len(),
            Values::Str(v) => v.len(),
            Values::Bool(v) => v.len(),
        }
    }
}

#[derive(Debug)]
pub struct Param {
    pub ty: String,
    pub name: String,
    pub vals: Values,
    pub loc: Location,
    used: Cell<bool>,
}

/// A directive's parameter list.
#[derive(Debug, Default)]
pub struct Params {
    pub list: Vec<Param>,
}

pub type R<T> = Result<T, SceneError>;

impl Params {
    /// The parameter called `name` (of any type), marked used.
    pub fn get(&self, name: &str) -> Option<&Param> {
        let p = self.list.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }

    pub fn has(&self, name: &str) -> bool {
        self.list.iter().any(|p| p.name == name)
    }

    /// Marks parameters as used without reading them (they have no effect here).
    pub fn ignore(&self, names: &[&str]) {
        for n in names {
            let _ = self.get(n);
        }
    }

    fn nums(&self, name: &str) -> R<Option<(&[f64], &Param)>> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match &p.vals {
                Values::Num(v) => Ok(Some((v, p))),
                _ => Err(SceneError::invalid(
                    &p.loc,
                    format!("parameter '{}' needs numbers", p.name),
                )),
            },
        }
    }

    pub fn floats(&self, name: &str) -> R<Option<Vec<f32>>> {
        Ok(self
            .nums(name)?
            .map(|(v, _)| v.iter().map(|&x| x as f32).collect()))
    }

    /// Numbers in groups of `n` (points, normals, uvs).
    pub fn tuples<const N: usize>(&self, name: &str) -> R<Option<Vec<[f32; N]>>> {
        let Some((v, p)) = self.nums(name)? else {
            return Ok(None);
        };
        if v.len() % N != 0 {
            return Err(SceneError::invalid(
                &p.loc,
                format!("'{}' has {} values, not a multiple of {N}", p.name, v.len()),
            ));
        }
        Ok(Some(
            v.chunks_exact(N)
                .map(|c| std::array::from_fn(|i| c[i] as f32))
                .collect(),
        ))
    }

    pub fn float(&self, name: &str, default: f32) -> R<f32> {
        match self.nums(name)? {
            None => Ok(default),
            Some((v, p)) => match v.first() {
                Some(&x) if x.is_finite() => Ok(x as f32),
                _ => Err(SceneError::invalid(
                    &p.loc,
                    format!("'{}' needs a finite number", p.name),
                )),
            },
        }
    }

    pub fn ints(&self, name: &str) -> R<Option<Vec<i64>>> {
        let Some((v, p)) = self.nums(name)? else {
            return Ok(None);
        };
        v.iter()
            .map(|&x| {
                if x.fract() == 0.0 && x.abs() < 9e15 {
                    Ok(x as i64)
                } else {
                    Err(SceneError::invalid(
                        &p.loc,
                        format!("'{}': {x} is not an integer", p.name),
                    ))
                }
            })
            .collect::<R<Vec<i64>>>()
            .map(Some)
    }

    pub fn int(&self, name: &str, default: i64) -> R<i64> {
        Ok(self
            .ints(name)?
            .and_then(|v| v.first().copied())
            .unwrap_or(default))
    }

    pub fn bool(&self, name: &str, default: bool) -> R<bool> {
        match self.get(name) {
            None => Ok(default),
            Some(p) => match &p.vals {
                Values::Bool(v) if !v.is_empty() => Ok(v[0]),
                Values::Str(v) if v.first().is_some_and(|s| s == "true" || s == "false") => {
                    Ok(v[0] == "true")
                }
                _ => Err(SceneError::invalid(
                    &p.loc,
                    format!("'{}' needs true or false", p.name),
                )),
            },
        }
    }

    /// A string parameter and where it was given.
    pub fn string(&self, name: &str) -> R<Option<(String, Location)>> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match &p.vals {
                Values::Str(v) if !v.is_empty() => Ok(Some((v[0].clone(), p.loc.clone()))),
                _ => Err(SceneError::invalid(
                    &p.loc,
                    format!("'{}' needs a string", p.name),
                )),
            },
        }
    }

    pub fn strings(&self, name: &str) -> Vec<String> {
        match self.get(name).map(|p| &p.vals) {
            Some(Values::Str(v)) => v.clone(),
            _ => Vec::new(),
        }
    }

    /// Warns about every parameter nobody read.
    pub fn finish(&self, what: &str, warnings: &mut Vec<Warning>) {
        for p in &self.list {
            if !p.used.get() {
                warnings.push(Warning {
                    loc: Some(p.loc.clone()),
                    message: format!(
                        "{what}: parameter \"{} {}\" is not supported; ignored",
                        p.ty, p.name
                    ),
                });
            }
        }
    }
}

/// One directive with its positional arguments and parameters.
#[derive(Debug)]
pub struct Directive {
    pub name: String,
    pub loc: Location,
    pub strs: Vec<String>,
    pub nums: Vec<f64>,
    pub params: Params,
}

/// How many leading strings a directive takes (before its parameter list), and whether it
/// has a parameter list.
fn shape_of(name: &str) -> (usize, bool) {
    match name {
        "Camera" | "Film" | "Sampler" | "PixelFilter" | "Integrator" | "Accelerator"
        | "Material" | "Shape" | "LightSource" | "AreaLightSource" | "MakeNamedMaterial"
        | "MakeNamedMedium" | "Attribute" => (1, true),
        "Texture" => (3, true),
        "Option" => (0, true),
        "ColorSpace" | "CoordinateSystem" | "CoordSysTransform" | "NamedMaterial"
        | "ObjectBegin" | "ObjectInstance" | "Include" | "Import" => (1, false),
        "MediumInterface" => (2, false),
        _ => (0, false),
    }
}

/// Cursor over a token list that yields directives.
pub struct Parser<'a> {
    toks: &'a [Token],
    pos: usize,
    path: &'a Path,
}

impl<'a> Parser<'a> {
    pub fn new(toks: &'a [Token], path: &'a Path) -> Parser<'a> {
        Parser { toks, pos: 0, path }
    }

    fn loc(&self, line: u32) -> Location {
        Location::new(self.path, line)
    }

    fn num(&self, s: &str, line: u32) -> R<f64> {
        s.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| syntax(self.path, line, format!("'{s}' is not a number")))
    }

    /// The next directive, or `None` at the end.
    pub fn next_directive(&mut self) -> R<Option<Directive>> {
        let Some(t) = self.toks.get(self.pos) else {
            return Ok(None);
        };
        self.pos += 1;
        let line = t.line;
        let name = match &t.tok {
            Tok::Word(w) => w.clone(),
            other => {
                return Err(syntax(
                    self.path,
                    line,
                    format!("expected a directive, found {}", describe(other)),
                ))
            }
        };
        let mut d = Directive {
            name,
            loc: self.loc(line),
            strs: Vec::new(),
            nums: Vec::new(),
            params: Params::default(),
        };
        let (nstr, has_params) = shape_of(&d.name);
        for k in 0..nstr {
            match self.toks.get(self.pos).map(|t| &t.tok) {
                Some(Tok::Str(s)) => {
                    // MediumInterface takes one or two names
                    if d.name == "MediumInterface"
                        && k == 1
                        && matches!(self.toks.get(self.pos + 1).map(|t| &t.tok), Some(Tok::Open))
                    {
                        break;
                    }
                    d.strs.push(s.clone());
                    self.pos += 1;
                }
                _ if d.name == "MediumInterface" && k == 1 => break,
                _ => {
                    return Err(syntax(
                        self.path,
                        line,
                        format!("{} needs {nstr} quoted name(s)", d.name),
                    ))
                }
            }
        }
        // bare numbers, possibly in brackets (Translate 1 2 3, Transform [ … ])
        let mut bracket = false;
        while let Some(t) = self.toks.get(self.pos) {
            match &t.tok {
                Tok::Open if !bracket && d.nums.is_empty() && !has_params => bracket = true,
                Tok::Close if bracket => {
                    self.pos += 1;
                    break;
                }
                Tok::Word(w) if w.parse::<f64>().is_ok() || bracket => {
                    d.nums.push(self.num(w, t.line)?);
                }
                _ if bracket => {
                    return Err(syntax(self.path, t.line, "expected a number or ']'"));
                }
                _ => break,
            }
            self.pos += 1;
        }
        if has_params {
            while let Some(Token {
                tok: Tok::Str(decl),
                line,
            }) = self.toks.get(self.pos)
            {
                let (decl, pline) = (decl.clone(), *line);
                self.pos += 1;
                let mut it = decl.split_whitespace();
                let (Some(ty), Some(pname), None) = (it.next(), it.next(), it.next()) else {
                    return Err(syntax(
                        self.path,
                        pline,
                        format!("parameter \"{decl}\" is not of the form \"type name\""),
                    ));
                };
                let vals = self.values(ty, pline)?;
                if vals.len() == 0 {
                    return Err(syntax(
                        self.path,
                        pline,
                        format!("parameter \"{decl}\" has no values"),
                    ));
                }
                d.params.list.push(Param {
                    ty: ty.to_string(),
                    name: pname.to_string(),
                    vals,
                    loc: self.loc(pline),
                    used: Cell::new(false),
                });
            }
        }
        Ok(Some(d))
    }

    /// A parameter's value: one token, or several in brackets.
    fn values(&mut self, ty: &str, line: u32) -> R<Values> {
        let mut raw: Vec<&Token> = Vec::new();
        match self.toks.get(self.pos) {
            Some(Token { tok: Tok::Open, .. }) => {
                self.pos += 1;
                loop {
                    match self.toks.get(self.pos) {
                        None => return Err(syntax(self.path, line, "unterminated '['")),
                        Some(Token {
                            tok: Tok::Close, ..
                        }) => {
                            self.pos += 1;
                            break;
                        }
                        Some(Token {
                            tok: Tok::Open,
                            line,
                        }) => return Err(syntax(self.path, *line, "nested '['")),
                        Some(t) => {
                            raw.push(t);
                            self.pos += 1;
                        }
                    }
                }
            }
            Some(
                t @ Token {
                    tok: Tok::Word(_), ..
                },
            )
            | Some(
                t @ Token {
                    tok: Tok::Str(_), ..
                },
            ) => {
                raw.push(t);
                self.pos += 1;
            }
            _ => return Err(syntax(self.path, line, "parameter without a value")),
        }
        let is_str = matches!(ty, "string" | "texture" | "spectrum")
            && raw.first().is_some_and(|t| matches!(t.tok, Tok::Str(_)));
        if ty == "bool" {
            let v = raw
                .iter()
                .map(|t| match &t.tok {
                    Tok::Str(s) | Tok::Word(s) if s == "true" => Ok(true),
                    Tok::Str(s) | Tok::Word(s) if s == "false" => Ok(false),
                    _ => Err(syntax(self.path, t.line, "expected true or false")),
                })
                .collect::<R<Vec<bool>>>()?;
            return Ok(Values::Bool(v));
        }
        if is_str || matches!(ty, "string" | "texture") {
            let v = raw
                .iter()
                .map(|t| match &t.tok {
                    Tok::Str(s) => Ok(s.clone()),
                    _ => Err(syntax(self.path, t.line, "expected a quoted string")),
                })
                .collect::<R<Vec<String>>>()?;
            return Ok(Values::Str(v));
        }
        let v = raw
            .iter()
            .map(|t| match &t.tok {
                Tok::Word(s) => self.num(s, t.line),
                other => Err(syntax(
                    self.path,
                    t.line,
                    format!("expected a number, found {}", describe(other)),
                )),
            })
            .collect::<R<Vec<f64>>>()?;
        Ok(Values::Num(v))
    }

    /// Skips to the next bare word (after an unknown directive).
    pub fn skip_to_directive(&mut self) {
        while let Some(t) = self.toks.get(self.pos) {
            if let Tok::Word(w) = &t.tok {
                if w.parse::<f64>().is_err() && w != "true" && w != "false" {
                    return;
                }
            }
            self.pos += 1;
        }
    }
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Str(s) => format!("\"{s}\""),
        Tok::Word(w) => format!("'{w}'"),
        Tok::Open => "'['".into(),
        Tok::Close => "']'".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_keep_lines_and_params_parse() {
        let p = Path::new("t.pbrt");
        let toks = tokenize(
            "# c\nShape \"trianglemesh\"\n \"point3 P\" [ 0 0 0 1 0 0\n 0 1 0 ]\n \"integer indices\" 0 \"bool x\" true\nTranslate 1 2 3\n",
            p,
        )
        .unwrap();
        assert_eq!(toks[0].line, 2);
        let mut ps = Parser::new(&toks, p);
        let d = ps.next_directive().unwrap().unwrap();
        assert_eq!(d.name, "Shape");
        assert_eq!(d.strs, vec!["trianglemesh"]);
        assert_eq!(d.params.tuples::<3>("P").unwrap().unwrap().len(), 3);
        assert_eq!(d.params.list[1].loc.line, 5);
        assert!(d.params.bool("x", false).unwrap());
        let d = ps.next_directive().unwrap().unwrap();
        assert_eq!(d.nums, vec![1.0, 2.0, 3.0]);
        assert!(ps.next_directive().unwrap().is_none());
        assert!(tokenize("Shape \"abc", p).is_err());
    }
}
