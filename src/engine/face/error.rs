//! The error type of face tracking: every variant names the file or model involved and says
//! what was expected.

use std::path::PathBuf;

use crate::engine::media::MediaError;

#[derive(Debug, thiserror::Error)]
pub enum FaceError {
    #[error(transparent)]
    Runtime(#[from] crate::engine::onnx_runtime::OrtError),
    #[error(
        "{}: face model not found; expected the ONNX conversion of MediaPipe 0.10.21's {what}; {}",
        path.display(), crate::engine::data_dir::Layout::get().remedy()
    )]
    ModelMissing { path: PathBuf, what: &'static str },
    #[error("{}: cannot load face model: {detail}", path.display())]
    ModelLoad { path: PathBuf, detail: String },
    #[error("{}: expected {expected}, but the model has {got}", path.display())]
    ModelShape {
        path: PathBuf,
        expected: String,
        got: String,
    },
    #[error("{}: inference failed: {detail}", path.display())]
    Inference { path: PathBuf, detail: String },
    #[error(
        "{}: frame {index} is {width}x{height}; expected a picture of at least 1x1 pixel",
        path.display()
    )]
    BadFrame {
        path: PathBuf,
        index: u32,
        width: u32,
        height: u32,
    },
    #[error("{}: cannot convert frame {index} to RGB: {detail}", path.display())]
    Convert {
        path: PathBuf,
        index: u32,
        detail: String,
    },
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("face tracking cancelled")]
    Cancelled,
    #[error(
        "{}: none of its {frames} frames has a usable face (a face-presence score of at least \
         the threshold); cannot fit the face model",
        path.display()
    )]
    NoUsableFace { path: PathBuf, frames: usize },
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a valid retake face file: {detail}", path.display())]
    Format { path: PathBuf, detail: String },
    #[error(
        "{}: face data format version {found}, but this retake reads version {expected}; \
         run `retake annotate` again to refit the face",
        path.display()
    )]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
}
