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

/// Tokens on demand, so that a file of millions of numbers is never held as tokens.
pub struct Lexer<'a> {
    b: &'a [u8],
    i: usize,
    line: u32,
    path: &'a Path,
}

impl<'a> Lexer<'a> {
    pub fn new(src: &'a str, path: &'a Path) -> Lexer<'a> {
        Lexer {
            b: src.as_bytes(),
            i: 0,
            line: 1,
            path,
        }
    }

    /// The next token, or `None` at the end.
    pub fn next_token(&mut self) -> R<Option<Token>> {
        let b = self.b;
        while self.i < b.len() {
            let c = b[self.i];
            let line = self.line;
            match c {
                b'\n' => {
                    self.line += 1;
                    self.i += 1;
                }
                b' ' | b'\t' | b'\r' => self.i += 1,
                b'#' => {
                    while self.i < b.len() && b[self.i] != b'\n' {
                        self.i += 1;
                    }
                }
                b'[' | b']' => {
                    self.i += 1;
                    let tok = if c == b'[' { Tok::Open } else { Tok::Close };
                    return Ok(Some(Token { tok, line }));
                }
                b'"' => {
                    self.i += 1;
                    let mut s = Vec::new();
                    loop {
                        let Some(&c) = b.get(self.i) else {
                            return Err(syntax(self.path, line, "unterminated string"));
                        };
                        self.i += 1;
                        match c {
                            b'"' => break,
                            b'\n' => {
                                return Err(syntax(self.path, line, "newline inside a string"))
                            }
                            b'\\' => {
                                let e = b.get(self.i).copied().ok_or_else(|| {
                                    syntax(self.path, line, "unterminated string")
                                })?;
                                self.i += 1;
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
                    let tok = Tok::Str(String::from_utf8_lossy(&s).into_owned());
                    return Ok(Some(Token { tok, line }));
                }
                _ => {
                    let start = self.i;
                    while self.i < b.len()
                        && !matches!(
                            b[self.i],
                            b' ' | b'\t' | b'\r' | b'\n' | b'"' | b'[' | b']' | b'#'
                        )
                    {
                        self.i += 1;
                    }
                    let w = String::from_utf8_lossy(&b[start..self.i]).into_owned();
                    return Ok(Some(Token {
                        tok: Tok::Word(w),
                        line,
                    }));
                }
            }
        }
        Ok(None)
    }
}

/// All tokens of `src` (for tests and tools; the loader streams them).
pub fn tokenize(src: &str, path: &Path) -> Result<Vec<Token>, SceneError> {
    let mut l = Lexer::new(src, path);
    let mut out = Vec::new();
    while let Some(t) = l.next_token()? {
        out.push(t);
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

    /// Marks every parameter used (for a feature that is skipped with one warning).
    pub fn ignore_all(&self) {
        for p in &self.list {
            p.used.set(true);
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

/// Reads directives from a token stream.
pub struct Parser<'a> {
    lex: Lexer<'a>,
    /// Tokens looked at but not consumed.
    ahead: std::collections::VecDeque<Token>,
    path: &'a Path,
}

/// What a parameter's values are read as.
enum Want {
    Num,
    Str,
    Bool,
}

impl<'a> Parser<'a> {
    pub fn new(src: &'a str, path: &'a Path) -> Parser<'a> {
        Parser {
            lex: Lexer::new(src, path),
            ahead: Default::default(),
            path,
        }
    }

    fn loc(&self, line: u32) -> Location {
        Location::new(self.path, line)
    }

    /// The `k`-th token ahead, without consuming it.
    fn peek(&mut self, k: usize) -> R<Option<&Token>> {
        while self.ahead.len() <= k {
            match self.lex.next_token()? {
                Some(t) => self.ahead.push_back(t),
                None => return Ok(None),
            }
        }
        Ok(self.ahead.get(k))
    }

    fn bump(&mut self) -> R<Option<Token>> {
        self.peek(0)?;
        Ok(self.ahead.pop_front())
    }

    fn num(&self, s: &str, line: u32) -> R<f64> {
        s.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| syntax(self.path, line, format!("'{s}' is not a number")))
    }

    /// The next directive, or `None` at the end.
    pub fn next_directive(&mut self) -> R<Option<Directive>> {
        let Some(t) = self.bump()? else {
            return Ok(None);
        };
        let line = t.line;
        let name = match t.tok {
            Tok::Word(w) => w,
            other => {
                return Err(syntax(
                    self.path,
                    line,
                    format!("expected a directive, found {}", describe(&other)),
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
        let medium = d.name == "MediumInterface";
        for k in 0..nstr {
            let is_str = matches!(self.peek(0)?.map(|t| &t.tok), Some(Tok::Str(_)));
            if medium && k == 1 && !is_str {
                break;
            }
            if !is_str {
                return Err(syntax(
                    self.path,
                    line,
                    format!("{} needs {nstr} quoted name(s)", d.name),
                ));
            }
            if let Some(Token {
                tok: Tok::Str(s), ..
            }) = self.bump()?
            {
                d.strs.push(s);
            }
        }
        if !has_params {
            // bare numbers, possibly in brackets (Translate 1 2 3, Transform [ … ])
            let mut bracket = false;
            loop {
                let (is_open, is_close, word, tline) = match self.peek(0)? {
                    None => break,
                    Some(t) => (
                        t.tok == Tok::Open,
                        t.tok == Tok::Close,
                        match &t.tok {
                            Tok::Word(w) => Some(w.parse::<f64>().is_ok()),
                            _ => None,
                        },
                        t.line,
                    ),
                };
                if is_open && !bracket && d.nums.is_empty() {
                    bracket = true;
                } else if is_close && bracket {
                    self.bump()?;
                    break;
                } else if word == Some(true) || (bracket && word.is_some()) {
                    if let Some(Token {
                        tok: Tok::Word(w),
                        line,
                    }) = self.bump()?
                    {
                        d.nums.push(self.num(&w, line)?);
                    }
                    continue;
                } else if bracket {
                    return Err(syntax(self.path, tline, "expected a number or ']'"));
                } else {
                    break;
                }
                self.bump()?;
            }
            return Ok(Some(d));
        }
        while matches!(self.peek(0)?.map(|t| &t.tok), Some(Tok::Str(_))) {
            let Some(Token {
                tok: Tok::Str(decl),
                line: pline,
            }) = self.bump()?
            else {
                break;
            };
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
        Ok(Some(d))
    }

    /// A parameter's value: one token, or several in brackets.
    fn values(&mut self, ty: &str, line: u32) -> R<Values> {
        let bracket = match self.peek(0)?.map(|t| &t.tok) {
            Some(Tok::Open) => {
                self.bump()?;
                true
            }
            Some(Tok::Word(_)) | Some(Tok::Str(_)) => false,
            _ => return Err(syntax(self.path, line, "parameter without a value")),
        };
        let first_is_str = matches!(self.peek(0)?.map(|t| &t.tok), Some(Tok::Str(_)));
        let want = match ty {
            "bool" => Want::Bool,
            "string" | "texture" => Want::Str,
            "spectrum" if first_is_str => Want::Str,
            _ => Want::Num,
        };
        let (mut nums, mut strs, mut bools) = (Vec::new(), Vec::new(), Vec::new());
        loop {
            let Some(t) = self.bump()? else {
                return Err(syntax(self.path, line, "unterminated '['"));
            };
            match (t.tok, &want) {
                (Tok::Close, _) if bracket => break,
                (Tok::Open, _) => return Err(syntax(self.path, t.line, "nested '['")),
                (Tok::Close, _) => return Err(syntax(self.path, t.line, "unexpected ']'")),
                (Tok::Str(s) | Tok::Word(s), Want::Bool) => match s.as_str() {
                    "true" => bools.push(true),
                    "false" => bools.push(false),
                    _ => return Err(syntax(self.path, t.line, "expected true or false")),
                },
                (Tok::Str(s), Want::Str) => strs.push(s),
                (Tok::Word(w), Want::Num) => nums.push(self.num(&w, t.line)?),
                (other, Want::Str) => {
                    return Err(syntax(
                        self.path,
                        t.line,
                        format!("expected a quoted string, found {}", describe(&other)),
                    ))
                }
                (other, Want::Num) => {
                    return Err(syntax(
                        self.path,
                        t.line,
                        format!("expected a number, found {}", describe(&other)),
                    ))
                }
            }
            if !bracket {
                break;
            }
        }
        Ok(match want {
            Want::Num => Values::Num(nums),
            Want::Str => Values::Str(strs),
            Want::Bool => Values::Bool(bools),
        })
    }

    /// Skips to the next bare word (after an unknown directive).
    pub fn skip_to_directive(&mut self) -> R<()> {
        while let Some(t) = self.peek(0)? {
            if let Tok::Word(w) = &t.tok {
                if w.parse::<f64>().is_err() && w != "true" && w != "false" {
                    return Ok(());
                }
            }
            self.bump()?;
        }
        Ok(())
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
        let src = "# c\nShape \"trianglemesh\"\n \"point3 P\" [ 0 0 0 1 0 0\n 0 1 0 ]\n \"integer indices\" 0 \"bool x\" true\nTranslate 1 2 3\n";
        let toks = tokenize(src, p).unwrap();
        assert_eq!(toks[0].line, 2);
        let mut ps = Parser::new(src, p);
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
