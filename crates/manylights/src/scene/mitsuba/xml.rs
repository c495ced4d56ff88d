//! Stage 1 for Mitsuba XML: the file (and its `<include>`s) parsed into an owned element
//! tree that remembers file:line, with `<default>` and `$name` substitution applied and
//! Mitsuba 0.6 camelCase parameter names upgraded to 3.x snake_case.

use crate::scene::{Location, SceneError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Largest scene file read (a hostile file cannot make us allocate more).
const MAX_FILE_BYTES: u64 = 512 << 20;
const MAX_INCLUDE_DEPTH: usize = 16;

#[derive(Clone, Debug)]
pub struct Element {
    pub tag: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    pub loc: Location,
    /// Directory that relative file names in this element resolve against.
    pub dir: PathBuf,
}

impl Element {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Scene-level information gathered while parsing.
pub struct Parsed {
    pub root: Element,
    /// Major version of the format (0 for 0.x files).
    pub version_major: u32,
}

fn read_text(path: &Path) -> Result<String, SceneError> {
    let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, e))?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(SceneError::io(
            path,
            format!("file is too large ({} bytes)", meta.len()),
        ));
    }
    std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))
}

/// Mitsuba 3's upgrade rule for 0.x names: `toWorld` → `to_world`, `intIOR` → `int_ior`.
pub fn snake_case(name: &str) -> String {
    let mut out = String::with_capacity(name.len() + 4);
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if c.is_ascii_uppercase()
            && i > 0
            && (chars[i - 1].is_ascii_lowercase() || chars[i - 1].is_ascii_digit())
        {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// Byte offsets of a text's line breaks, to find a position's line in O(log n) (roxmltree's
/// `text_pos_at` scans from the start: per element, quadratic — a hall of 100,000 lamps
/// took four minutes to parse).
fn line_breaks(text: &str) -> Vec<usize> {
    text.bytes()
        .enumerate()
        .filter(|&(_, b)| b == b'\n')
        .map(|(i, _)| i)
        .collect()
}

/// The 1-based line of byte position `pos`.
fn line_at(breaks: &[usize], pos: usize) -> u32 {
    (breaks.partition_point(|&b| b < pos) + 1) as u32
}

fn convert(node: roxmltree::Node, breaks: &[usize], file: &Path, dir: &Path) -> Element {
    let line = line_at(breaks, node.range().start);
    Element {
        tag: node.tag_name().name().to_string(),
        attrs: node
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string()))
            .collect(),
        children: node
            .children()
            .filter(|c| c.is_element())
            .map(|c| convert(c, breaks, file, dir))
            .collect(),
        loc: Location::new(file, line),
        dir: dir.to_path_buf(),
    }
}

fn parse_file(path: &Path) -> Result<(Element, u32), SceneError> {
    let text = read_text(path)?;
    let opts = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: 50_000_000,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, opts).map_err(|e| {
        let pos = e.pos();
        SceneError::Syntax {
            loc: Location::new(path, pos.row),
            message: format!("malformed XML: {e}"),
        }
    })?;
    let root = doc.root_element();
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let el = convert(root, &line_breaks(&text), path, &dir);
    if el.tag != "scene" {
        return Err(SceneError::Syntax {
            loc: el.loc.clone(),
            message: format!("expected a <scene> root element, found <{}>", el.tag),
        });
    }
    let version = el.attr("version").unwrap_or("");
    let major = version
        .split('.')
        .next()
        .and_then(|v| v.trim().parse::<u32>().ok())
        .unwrap_or(3);
    Ok((el, major))
}

/// Replaces `<include filename="…"/>` by the children of the included scene.
fn expand_includes(el: &mut Element, stack: &mut Vec<PathBuf>) -> Result<(), SceneError> {
    let mut out = Vec::with_capacity(el.children.len());
    for mut c in std::mem::take(&mut el.children) {
        if c.tag == "include" {
            let Some(f) = c.attr("filename") else {
                return Err(SceneError::invalid(&c.loc, "<include> needs a filename"));
            };
            let path = c.dir.join(f);
            let canon = path.canonicalize().map_err(|e| SceneError::Io {
                path: path.clone(),
                message: format!("included from {}: {e}", c.loc),
            })?;
            if stack.contains(&canon) {
                return Err(SceneError::invalid(
                    &c.loc,
                    format!("recursive include of {}", path.display()),
                ));
            }
            if stack.len() >= MAX_INCLUDE_DEPTH {
                return Err(SceneError::invalid(&c.loc, "includes nested too deeply"));
            }
            let (mut inc, _) = parse_file(&path)?;
            stack.push(canon);
            expand_includes(&mut inc, stack)?;
            stack.pop();
            out.extend(inc.children);
        } else {
            expand_includes(&mut c, stack)?;
            out.push(c);
        }
    }
    el.children = out;
    Ok(())
}

fn substitute(el: &mut Element, params: &HashMap<String, String>) -> Result<(), SceneError> {
    for (_, v) in el.attrs.iter_mut() {
        if !v.contains('$') {
            continue;
        }
        let mut out = String::new();
        let mut rest = v.as_str();
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let tail = &rest[i + 1..];
            let end = tail
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(tail.len());
            let name = &tail[..end];
            if name.is_empty() {
                out.push('$');
                rest = tail;
                continue;
            }
            match params.get(name) {
                Some(val) => out.push_str(val),
                None => {
                    return Err(SceneError::invalid(
                        &el.loc,
                        format!(
                            "parameter ${name} has no value (give it a <default> or -D {name}=…)"
                        ),
                    ))
                }
            }
            rest = &tail[end..];
        }
        out.push_str(rest);
        *v = out;
    }
    for c in &mut el.children {
        substitute(c, params)?;
    }
    Ok(())
}

fn upgrade_names(el: &mut Element) {
    for (k, v) in el.attrs.iter_mut() {
        if k == "name" {
            *v = snake_case(v);
        }
    }
    for c in &mut el.children {
        upgrade_names(c);
    }
}

/// Parses `path` with `params` (from the command line) overriding `<default>`s.
pub fn parse(path: &Path, params: &[(String, String)]) -> Result<Parsed, SceneError> {
    let (mut root, major) = parse_file(path)?;
    let canon = path.canonicalize().unwrap_or(path.to_path_buf());
    expand_includes(&mut root, &mut vec![canon])?;
    let mut values: HashMap<String, String> = HashMap::new();
    for c in &root.children {
        if c.tag == "default" {
            let (Some(n), Some(v)) = (c.attr("name"), c.attr("value")) else {
                return Err(SceneError::invalid(
                    &c.loc,
                    "<default> needs name and value",
                ));
            };
            values.entry(n.to_string()).or_insert_with(|| v.to_string());
        }
    }
    for (k, v) in params {
        values.insert(k.clone(), v.clone());
    }
    root.children.retain(|c| c.tag != "default");
    substitute(&mut root, &values)?;
    if major < 2 {
        upgrade_names(&mut root);
    }
    Ok(Parsed {
        root,
        version_major: major,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camel_case_upgrade() {
        assert_eq!(snake_case("toWorld"), "to_world");
        assert_eq!(snake_case("intIOR"), "int_ior");
        assert_eq!(snake_case("sampleCount"), "sample_count");
        assert_eq!(snake_case("diffuseReflectance"), "diffuse_reflectance");
        assert_eq!(snake_case("max_depth"), "max_depth");
        assert_eq!(snake_case("uoffset"), "uoffset");
    }
}
