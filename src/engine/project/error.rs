//! Errors of the project store; each names the project file or folder involved.

use std::path::PathBuf;

use crate::engine::media::MediaError;

#[derive(Debug, thiserror::Error)]
pub enum ProjectError {
    #[error("{}: not a retake project (expected a folder with project.json)", dir.display())]
    NotAProject { dir: PathBuf },
    #[error("{}: project folder name must end in .retake", dir.display())]
    BadName { dir: PathBuf },
    #[error("{}: already exists; choose another output folder or pass --force to replace it", dir.display())]
    Exists { dir: PathBuf },
    #[error("{}: exists and is not a retake project (no project.json in it); refusing to replace it, choose another output folder", dir.display())]
    ExistsNotAProject { dir: PathBuf },
    #[error("{}: damaged project file: {detail}", file.display())]
    Corrupt { file: PathBuf, detail: String },
    #[error("{}: written by a newer retake (format {found}, this build reads up to {supported})", file.display())]
    NewerFormat {
        file: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("{}: the project's source video {} is missing", dir.display(), source_path.display())]
    SourceMissing { dir: PathBuf, source_path: PathBuf },
    #[error(
        "{}: the source video {} changed since the project was created (SHA-256 {expected}, now {found}); refusing to open against different footage",
        dir.display(), source_path.display()
    )]
    SourceChanged {
        dir: PathBuf,
        source_path: PathBuf,
        expected: String,
        found: String,
    },
    #[error("{}: the project must not be written into the source video's own path", dir.display())]
    OverlapsSource { dir: PathBuf },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Media(#[from] MediaError),
}

impl ProjectError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
