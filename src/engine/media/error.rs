//! The error type of media I/O: every variant names the file and says what was wrong.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum MediaError {
    #[error("{}: file not found", path.display())]
    NotFound { path: PathBuf },
    #[error("{}: file is empty (0 bytes), expected a video file", path.display())]
    Empty { path: PathBuf },
    #[error("{}: not a readable video file ({detail})", path.display())]
    NotMedia { path: PathBuf, detail: String },
    #[error("{}: contains no video stream, expected a talking-head video", path.display())]
    NoVideo { path: PathBuf },
    #[error("{}: file is truncated or damaged ({detail})", path.display())]
    Damaged { path: PathBuf, detail: String },
    #[error("{}: cannot decode {what}: {detail}", path.display())]
    Decode {
        path: PathBuf,
        what: String,
        detail: String,
    },
    #[error("{}: frame {index} is out of range (the video has {frames} frames)", path.display())]
    FrameOutOfRange {
        path: PathBuf,
        index: u32,
        frames: u32,
    },
    #[error("{}: cannot write video: {detail}", path.display())]
    Encode { path: PathBuf, detail: String },
    /// The source's packets are not what stream copying expected (the export falls back to
    /// re-encoding everything).
    #[error("{}: cannot stream-copy its video: {detail}", path.display())]
    StreamCopy { path: PathBuf, detail: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl MediaError {
    pub(crate) fn decode(path: &Path, what: impl Into<String>, e: impl ToString) -> Self {
        Self::Decode {
            path: path.to_path_buf(),
            what: what.into(),
            detail: e.to_string(),
        }
    }

    pub(crate) fn encode(path: &Path, e: impl ToString) -> Self {
        Self::Encode {
            path: path.to_path_buf(),
            detail: e.to_string(),
        }
    }

    pub(crate) fn damaged(path: &Path, detail: impl Into<String>) -> Self {
        Self::Damaged {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }
}

/// Open a media file for reading, turning FFmpeg's and the file system's failures into
/// errors that say what the file is.
pub(crate) fn open_input(path: &Path) -> Result<ffmpeg_next::format::context::Input, MediaError> {
    super::init();
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => MediaError::NotFound {
            path: path.to_path_buf(),
        },
        _ => MediaError::Io {
            path: path.to_path_buf(),
            source: e,
        },
    })?;
    if meta.is_dir() {
        return Err(MediaError::NotMedia {
            path: path.to_path_buf(),
            detail: "it is a folder".into(),
        });
    }
    if meta.len() == 0 {
        return Err(MediaError::Empty {
            path: path.to_path_buf(),
        });
    }
    let input = ffmpeg_next::format::input(path).map_err(|e| MediaError::NotMedia {
        path: path.to_path_buf(),
        detail: describe_open_error(&e),
    })?;
    // FFmpeg's tty demuxer renders arbitrary text files as "video"; that is never footage.
    if input.format().name() == "tty" {
        return Err(MediaError::NotMedia {
            path: path.to_path_buf(),
            detail: "it is a text file".into(),
        });
    }
    Ok(input)
}

fn describe_open_error(e: &ffmpeg_next::Error) -> String {
    match e {
        ffmpeg_next::Error::InvalidData => {
            "unknown format or damaged header; if this is an MP4, it may be truncated".into()
        }
        other => other.to_string(),
    }
}
