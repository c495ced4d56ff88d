//! The library's modules import only from the stages below them (ARCHITECTURE.md): the
//! data flows one way, scene → rows and columns → solve → compensation → film → session,
//! and no module reaches up. Read from the sources: every `crate::module` path outside
//! comments and test modules.

use std::collections::BTreeMap;
use std::path::Path;

/// The stages, lowest first; a module may use any module of a lower rank.
const LAYERS: &[&[&str]] = &[
    &["math", "stats"],
    &["sampling", "image"],
    &["material"],
    &["geometry"],
    &["light", "camera"],
    &["scene"],
    &["gather"],
    &["vpl"],
    &["solve"],
    &["compensate"],
    &["film"],
    &["render"],
    &["reference"],
    &["manylight"],
    &["auto"],
    &["session"],
];

fn rank(m: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&m))
}

/// `crate::X` references of a source file, without comments and `#[cfg(test)]` modules.
fn references(src: &str) -> Vec<String> {
    let code = src.split("#[cfg(test)]").next().unwrap_or("");
    let mut out = Vec::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            out.push(name);
        }
    }
    out
}

fn walk(dir: &Path, files: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, files);
        } else if p.extension().is_some_and(|x| x == "rs") {
            files.push(p);
        }
    }
}

#[test]
fn no_module_imports_from_a_stage_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    walk(&src, &mut files);
    let mut checked: BTreeMap<String, usize> = BTreeMap::new();
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" {
            continue;
        }
        let r = rank(&top).unwrap_or_else(|| panic!("module {top} is in no layer"));
        for m in references(&std::fs::read_to_string(f).unwrap()) {
            let Some(mr) = rank(&m) else { continue };
            *checked.entry(top.clone()).or_default() += 1;
            if mr > r {
                bad.push(format!("{} uses crate::{m}", rel.display()));
            }
        }
    }
    assert!(checked.len() > 12, "too few modules read: {checked:?}");
    assert!(
        bad.is_empty(),
        "imports from a higher stage:\n{}",
        bad.join("\n")
    );
}
