//! Annotate: the once-per-video job that turns a source video (and optionally its
//! transcript) into a project: media facts, the transcript's words (or a recognizer draft,
//! labelled as such) force-aligned to the speech with phones, and the face tracked and
//! fitted in every frame (pose, expression δ, illumination γ) into `face/`.
//!
//! Must not modify the source video, and must not leave a half-made project behind.

use std::path::PathBuf;

use crate::engine::align::{self, AlignFileError};
use crate::engine::face::{fit_video, FaceError, FitVideoOptions};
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
    #[error(transparent)]
    Align(#[from] AlignFileError),
    #[error(transparent)]
    Face(#[from] FaceError),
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
    let stage = |name: &'static str, from: f32, to: f32| {
        let outer = ctx.clone();
        JobContext::new(ctx.cancel_token().clone(), move |p| {
            outer.report(
                from + (to - from) * p.fraction,
                &format!("{name}: {}", p.stage),
            )
        })
    };
    let doc = match &req.transcript {
        Some(file) => {
            let text = read_transcript_text(file)?;
            let words = transcript::words_from_text(&text);
            let aligned = align::align_file(&req.video, &words, &stage("align", 0.05, 0.3))?;
            let alignment = aligned.alignment;
            TranscriptDoc {
                format_version: FORMAT_VERSION,
                origin: TranscriptOrigin::User {
                    file: std::fs::canonicalize(file).unwrap_or_else(|_| file.clone()),
                },
                words: alignment.timed_words(),
                alignment: Some(alignment),
                text,
            }
        }
        None => {
            let draft = align::transcribe_file(&req.video, &stage("transcribe", 0.05, 0.2))?;
            let words = transcript::words_from_text(&draft.text);
            let origin = if words.is_empty() {
                TranscriptOrigin::None
            } else {
                TranscriptOrigin::Draft
            };
            let (words, alignment) = if words.is_empty() {
                (words, None)
            } else {
                let a = align::align_file(&req.video, &words, &stage("align", 0.2, 0.3))?;
                (a.alignment.timed_words(), Some(a.alignment))
            };
            TranscriptDoc {
                format_version: FORMAT_VERSION,
                origin,
                text: draft.text,
                words,
                alignment,
            }
        }
    };
    ctx.check_cancelled()?;
    let face = fit_video(
        &req.video,
        &FitVideoOptions::default(),
        &stage("face", 0.3, 0.95),
    )?;
    ctx.check_cancelled()?;
    ctx.report(0.95, "hashing source and writing project");
    let project = Project::create(&req.out, &req.video, info, doc, &req.language, req.replace)?;
    let face_dir = project.dir().join("face");
    face.params.save(&face_dir)?;
    if let Some(lighting) = &face.lighting {
        lighting.save(&face_dir)?;
    }
    ctx.report(1.0, "done");
    Ok(project)
}
