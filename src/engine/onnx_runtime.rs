//! The process's ONNX Runtime: loaded dynamically (ort `load-dynamic`) once per process
//! with `ort::init_from` from the library the data resolver names, which reports a missing
//! or broken library as an error instead of panicking. Shared by every model: face tracking
//! (`engine::face`) and the neural renderer (`engine::neural`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;

use crate::engine::data_dir::Layout;

#[derive(Debug, Clone, thiserror::Error)]
pub enum OrtError {
    #[error(
        "{}: ONNX Runtime library not found; expected libonnxruntime.so.1.32.0 from the \
         onnxruntime==1.32.0 wheel; {}",
        path.display(), Layout::get().remedy()
    )]
    Missing { path: PathBuf },
    #[error("{}: cannot load ONNX Runtime: {detail}", path.display())]
    Load { path: PathBuf, detail: String },
}

/// The library the data resolver names (`libonnxruntime.so.1.32.0`).
pub fn library() -> PathBuf {
    Layout::get().ort_dylib.clone()
}

/// The process's environment, created on first use from `dylib` (later calls share it).
pub fn environment(dylib: &Path) -> Result<Environment, OrtError> {
    static ENV: OnceLock<Result<Environment, String>> = OnceLock::new();
    if !dylib.is_file() && ENV.get().is_none() {
        return Err(OrtError::Missing {
            path: dylib.to_path_buf(),
        });
    }
    let env = ENV.get_or_init(|| {
        let builder = ort::init_from(dylib).map_err(|e| e.to_string())?;
        builder
            .with_name("retake")
            .build()
            .map_err(|e| e.to_string())
    });
    env.clone().map_err(|detail| OrtError::Load {
        path: dylib.to_path_buf(),
        detail,
    })
}
