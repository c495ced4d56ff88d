//! pbrt-v4 scene files.
use super::desc::SceneDesc;
use super::{LoadOptions, SceneError};
use std::path::Path;

pub fn load(path: &Path, _opts: &LoadOptions) -> Result<SceneDesc, SceneError> {
    Err(SceneError::io(path, "pbrt: not yet"))
}
