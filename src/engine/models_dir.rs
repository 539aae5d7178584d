//! Where a development checkout keeps the models that set-up made (`models/`): the first
//! folder, among the executable's ancestors, the current folder and the source tree this
//! was built from, whose `models/` holds a given file. One rule for the face models, ONNX
//! Runtime and Whisper (the installed-package resolver of the packaging work replaces it).

use std::path::{Path, PathBuf};

/// The folder whose `models/<probe>` exists, else the source tree (so error messages name
/// the place set-up writes to).
pub fn root_holding(probe: &Path) -> PathBuf {
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        for dir in exe.ancestors().skip(1).take(4) {
            roots.push(dir.to_path_buf());
        }
    }
    if let Ok(cwd) = std::env::current_dir() {
        roots.push(cwd);
    }
    let source = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    roots.push(source.clone());
    roots
        .into_iter()
        .find(|r| r.join("models").join(probe).exists())
        .unwrap_or(source)
}
