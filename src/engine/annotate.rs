//! Annotate: the once-per-video job that turns a source video (and optionally its
//! transcript) into a project. Today it records the media facts and the transcript's words;
//! alignment (#4) and face tracking (#6) add their stages here.
//!
//! Must not modify the source video, and must not leave a half-made project behind.

use std::path::PathBuf;

use crate::engine::job::{Cancelled, JobContext};
use crate::engine::media::{self, MediaError};
use crate::engine::project::{
    Project, ProjectError, TranscriptDoc, TranscriptOrigin, FORMAT_VERSION,
};
use crate::engine::render::{read_transcript_text, RenderError};
use crate::transcript;

#[derive(Debug, thiserror::Error)]
pub enum AnnotateError {
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error(transparent)]
    Project(#[from] ProjectError),
    #[error("{}: contains no audio stream; retake needs the speech to edit by transcript", path.display())]
    NoAudio { path: PathBuf },
    #[error(transparent)]
    Transcript(#[from] RenderError),
    #[error("annotate cancelled")]
    Cancelled(#[from] Cancelled),
}

#[derive(Debug, Clone)]
pub struct AnnotateRequest {
    pub video: PathBuf,
    pub transcript: Option<PathBuf>,
    pub out: PathBuf,
    pub language: String,
    /// Replace an existing project at `out`.
    pub replace: bool,
}

pub fn annotate(req: &AnnotateRequest, ctx: &JobContext) -> Result<Project, AnnotateError> {
    ctx.report(0.0, "probing video");
    let info = media::probe(&req.video)?;
    if info.audio.is_none() {
        return Err(AnnotateError::NoAudio {
            path: req.video.clone(),
        });
    }
    ctx.check_cancelled()?;
    let doc = match &req.transcript {
        Some(file) => {
            let text = read_transcript_text(file)?;
            TranscriptDoc {
                format_version: FORMAT_VERSION,
                origin: TranscriptOrigin::User {
                    file: std::fs::canonicalize(file).unwrap_or_else(|_| file.clone()),
                },
                words: transcript::words_from_text(&text),
                text,
            }
        }
        None => TranscriptDoc {
            format_version: FORMAT_VERSION,
            origin: TranscriptOrigin::None,
            text: String::new(),
            words: Vec::new(),
        },
    };
    ctx.report(0.5, "hashing source and writing project");
    let project = Project::create(&req.out, &req.video, info, doc, &req.language, req.replace)?;
    ctx.report(1.0, "done");
    Ok(project)
}
