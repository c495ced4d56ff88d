//! Scene uploads: the files of a `multipart/form-data` request (a scene file with its
//! meshes and textures, or one `.zip` / `.tar.gz` / `.tar` bundle) received into a fresh
//! folder under the data folder's `tmp/`, with every size limited and every path confined
//! to that folder: an absolute path, a `..`, a link or a device in a bundle is refused,
//! as is a bundle whose entries or unpacked bytes are over the limits (zip bombs: the
//! bytes are counted as they are written, not taken from the headers).

use crate::error::{ApiError, ApiResult};
use crate::Limits;
use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};

/// Scene files by kind, the first the most likely to be the scene where a bundle has
/// several (a Mitsuba scene's `.obj` meshes are not the scene).
const SCENE_EXTENSIONS: &[&[&str]] = &[&["xml"], &["gltf", "glb"], &["pbrt"], &["obj"], &["ply"]];

/// A relative path inside an upload, checked: no root, no `..`, no empty or odd parts.
pub fn confined(name: &str) -> ApiResult<PathBuf> {
    let bad = |why: &str| {
        ApiError::bad_request(format!(
            "file name '{name}' {why}: paths must stay inside the upload"
        ))
        .field("file")
    };
    if name.is_empty() || name.len() > 512 {
        return Err(bad("is empty or longer than 512 bytes"));
    }
    if name.contains('\\') || name.contains('\0') {
        return Err(bad("contains a backslash or a NUL"));
    }
    let mut out = PathBuf::new();
    for c in Path::new(name).components() {
        match c {
            Component::Normal(p) => {
                let s = p.to_string_lossy();
                if s.chars().any(char::is_control) {
                    return Err(bad("contains a control character"));
                }
                out.push(p);
            }
            Component::CurDir => {}
            Component::ParentDir => return Err(bad("goes up a folder ('..')")),
            Component::RootDir | Component::Prefix(_) => return Err(bad("is absolute")),
        }
    }
    if out.as_os_str().is_empty() {
        return Err(bad("names no file"));
    }
    Ok(out)
}

/// Counts what an upload has written against the limits.
pub struct Budget<'l> {
    limits: &'l Limits,
    pub files: usize,
    pub bytes: u64,
}

impl<'l> Budget<'l> {
    pub fn new(limits: &'l Limits) -> Budget<'l> {
        Budget {
            limits,
            files: 0,
            bytes: 0,
        }
    }

    pub fn file(&mut self) -> ApiResult<()> {
        self.files += 1;
        if self.files > self.limits.files {
            return Err(ApiError::too_large(format!(
                "the upload has more than {} files",
                self.limits.files
            )));
        }
        Ok(())
    }

    pub fn add(&mut self, n: u64, limit: u64, what: &str) -> ApiResult<()> {
        self.bytes += n;
        if self.bytes > limit {
            return Err(ApiError::too_large(format!(
                "the {what} is over {} MiB",
                limit >> 20
            )));
        }
        Ok(())
    }
}

/// Creates `root/rel`'s folders and the file, refusing to write over one already there.
pub fn create_file(root: &Path, rel: &Path) -> ApiResult<std::fs::File> {
    let path = root.join(rel);
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => {
                ApiError::bad_request(format!("the upload has '{}' twice", rel.display()))
                    .field("file")
            }
            _ => ApiError::from(e),
        })
}

/// What a bundle's name says it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bundle {
    Zip,
    TarGz,
    Tar,
}

impl Bundle {
    pub fn of(name: &str) -> Option<Bundle> {
        let n = name.to_ascii_lowercase();
        if n.ends_with(".zip") {
            Some(Bundle::Zip)
        } else if n.ends_with(".tar.gz") || n.ends_with(".tgz") {
            Some(Bundle::TarGz)
        } else if n.ends_with(".tar") {
            Some(Bundle::Tar)
        } else {
            None
        }
    }
}

/// Copies `from` into a new file `root/rel`, counting its bytes against the bundle's
/// unpacked limit.
fn unpack_file(root: &Path, rel: &Path, from: &mut dyn Read, budget: &mut Budget) -> ApiResult<()> {
    budget.file()?;
    let mut out = create_file(root, rel)?;
    let limit = budget.limits.unpacked_bytes;
    let mut buf = vec![0u8; 64 << 10];
    loop {
        let n = from
            .read(&mut buf)
            .map_err(|e| bad_bundle(format!("'{}' cannot be read: {e}", rel.display())))?;
        if n == 0 {
            break;
        }
        budget.add(n as u64, limit, "bundle unpacked")?;
        out.write_all(&buf[..n])?;
    }
    Ok(())
}

fn bad_bundle(message: String) -> ApiError {
    ApiError::unprocessable(format!("the bundle is not valid: {message}")).field("file")
}

/// Unpacks the bundle `archive` into `root`.
pub fn unpack(archive: &Path, kind: Bundle, root: &Path, limits: &Limits) -> ApiResult<()> {
    let mut budget = Budget::new(limits);
    let file = std::fs::File::open(archive)?;
    match kind {
        Bundle::Zip => {
            let mut zip = zip::ZipArchive::new(std::io::BufReader::new(file))
                .map_err(|e| bad_bundle(format!("not a zip archive ({e})")))?;
            if zip.len() > limits.files {
                return Err(ApiError::too_large(format!(
                    "the bundle has {} entries, more than {}",
                    zip.len(),
                    limits.files
                )));
            }
            for i in 0..zip.len() {
                let mut entry = zip
                    .by_index(i)
                    .map_err(|e| bad_bundle(format!("entry {i}: {e}")))?;
                let name = entry.name().to_string();
                if entry.is_symlink() {
                    return Err(bad_bundle(format!("'{name}' is a symbolic link")));
                }
                let rel = confined(&name)?;
                if entry.is_dir() {
                    std::fs::create_dir_all(root.join(&rel))?;
                    continue;
                }
                unpack_file(root, &rel, &mut entry, &mut budget)?;
            }
        }
        Bundle::TarGz | Bundle::Tar => {
            let reader: Box<dyn Read> = if kind == Bundle::TarGz {
                Box::new(flate2::read::GzDecoder::new(std::io::BufReader::new(file)))
            } else {
                Box::new(std::io::BufReader::new(file))
            };
            let mut tar = tar::Archive::new(reader);
            let entries = tar
                .entries()
                .map_err(|e| bad_bundle(format!("not a tar archive ({e})")))?;
            for entry in entries {
                let mut entry = entry.map_err(|e| bad_bundle(e.to_string()))?;
                let name = entry
                    .path()
                    .map_err(|e| bad_bundle(e.to_string()))?
                    .to_string_lossy()
                    .to_string();
                use tar::EntryType as T;
                match entry.header().entry_type() {
                    T::Directory => {
                        std::fs::create_dir_all(root.join(confined(&name)?))?;
                    }
                    T::Regular | T::Continuous => {
                        let rel = confined(&name)?;
                        unpack_file(root, &rel, &mut entry, &mut budget)?;
                    }
                    // PAX and GNU extension headers are read by the tar crate itself
                    T::XHeader | T::XGlobalHeader | T::GNULongName | T::GNULongLink => {}
                    T::Symlink | T::Link => {
                        return Err(bad_bundle(format!("'{name}' is a link")));
                    }
                    other => {
                        return Err(bad_bundle(format!(
                            "'{name}' is not a plain file ({other:?})"
                        )));
                    }
                }
            }
        }
    }
    if budget.files == 0 {
        return Err(bad_bundle("it holds no files".into()));
    }
    Ok(())
}

/// Every file under `root`, relative to it.
fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let t = e.file_type()?;
        if t.is_dir() {
            walk(root, &e.path(), out)?;
        } else if t.is_file() {
            if let Ok(rel) = e.path().strip_prefix(root) {
                out.push(rel.to_path_buf());
            }
        }
    }
    Ok(())
}

/// The scene file of an upload in `root`: `main` where the form names it, otherwise the
/// one scene file nearest the top (Mitsuba XML before glTF, pbrt, OBJ and PLY, whose
/// files may be a scene's meshes).
pub fn find_scene(root: &Path, main: Option<&str>) -> ApiResult<PathBuf> {
    let mut files = Vec::new();
    walk(root, root, &mut files)?;
    if let Some(m) = main {
        let rel = confined(m).map_err(|e| e.field("main"))?;
        if !files.contains(&rel) {
            return Err(ApiError::unprocessable(format!(
                "the upload has no file '{m}' (the 'main' field names the scene file)"
            ))
            .field("main"));
        }
        return Ok(rel);
    }
    let kind = |p: &Path| {
        let ext = p.extension()?.to_str()?.to_ascii_lowercase();
        SCENE_EXTENSIONS
            .iter()
            .position(|k| k.contains(&ext.as_str()))
    };
    let best = files
        .iter()
        .filter_map(|f| Some((f.components().count(), kind(f)?, f)))
        .min_by_key(|(depth, k, _)| (*depth, *k));
    let Some((depth, k, _)) = best else {
        return Err(ApiError::unprocessable(
            "the upload has no scene file (.xml, .gltf, .glb, .pbrt, .obj or .ply)",
        )
        .field("file"));
    };
    let mut same: Vec<&PathBuf> = files
        .iter()
        .filter(|f| f.components().count() == depth && kind(f) == Some(k))
        .collect();
    same.sort();
    if same.len() > 1 {
        let names: Vec<String> = same.iter().map(|p| p.display().to_string()).collect();
        return Err(ApiError::unprocessable(format!(
            "the upload has several scene files ({}): name the scene with the 'main' field",
            names.join(", ")
        ))
        .field("main"));
    }
    Ok(same[0].clone())
}

/// Bytes of every file under `root`.
pub fn folder_bytes(root: &Path) -> u64 {
    let mut files = Vec::new();
    let _ = walk(root, root, &mut files);
    files
        .iter()
        .filter_map(|f| std::fs::metadata(root.join(f)).ok())
        .map(|m| m.len())
        .sum()
}
