//! Annotate: the once-per-video job that turns a source video (and optionally its
//! transcript) into a project: media facts, the transcript's words (or Whisper's draft,
//! labelled as such) force-aligned to the speech with phones, and the face tracked and
//! fitted in every frame (pose, expression δ, illumination γ) into `face/`.
//!
//! Must not modify the source video, and must not leave a half-made project behind.

use std::path::{Path, PathBuf};

use crate::engine::align::{self, AlignFileError};
use crate::engine::face::{fit_video_params, FaceError, FitVideoOptions};
use crate::engine::job::{Cancelled, JobContext};
use crate::engine::media::{self, MediaError};
use crate::engine::project::{
    Project, ProjectError, TranscriptDoc, TranscriptOrigin, WordFacts, FORMAT_VERSION,
};
use crate::engine::render::{read_transcript_text, require_words, RenderError};
use crate::engine::transcribe::{transcribe_file, TranscribeError, TranscribeOptions};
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
    Transcribe(#[from] TranscribeError),
    #[error(transparent)]
    Face(#[from] FaceError),
    #[error("{}: none of its {words} words could be aligned to the speech in {}; is it the transcript of this recording (plain text, the words as spoken)?", transcript.display(), video.display())]
    NothingAligned {
        transcript: PathBuf,
        video: PathBuf,
        words: usize,
    },
    #[error("{}: is inside the project folder {}, which --force replaces whole; move it out of the project first", input.display(), dir.display())]
    InputInsideProject { input: PathBuf, dir: PathBuf },
    #[error("language {lang}: retake aligns English speech only (the PocketSphinx en-us acoustic model); a recording in another language cannot be aligned yet (new words can still be spoken in any espeak-ng language with --voice tts:VOICE)")]
    UnsupportedLanguage { lang: String },
    #[error("{}: cannot be edited: {reason}", path.display())]
    Unsupported { path: PathBuf, reason: String },
    #[error("annotate cancelled")]
    Cancelled(#[from] Cancelled),
}

#[derive(Debug, Clone)]
pub struct AnnotateRequest {
    pub video: PathBuf,
    pub transcript: Option<PathBuf>,
    pub out: PathBuf,
    /// Language of the speech; `None`: English with a transcript, detected by Whisper
    /// without one.
    pub language: Option<String>,
    /// Replace an existing project at `out`.
    pub replace: bool,
}

pub fn annotate(req: &AnnotateRequest, ctx: &JobContext) -> Result<Project, AnnotateError> {
    // Refused requests are refused now, not after minutes of alignment and tracking.
    if let Some(lang) = req
        .language
        .as_deref()
        .filter(|l| !crate::transcript::g2p::is_english(l))
    {
        return Err(AnnotateError::UnsupportedLanguage {
            lang: lang.to_owned(),
        });
    }
    let replacing = check_destination(req)?;
    ctx.report(0.0, "probing video");
    let info = media::probe(&req.video)?;
    if let Some(reason) = info.unsupported() {
        return Err(AnnotateError::Unsupported {
            path: req.video.clone(),
            reason,
        });
    }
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
    let mut detected: Option<String> = None;
    let doc = match &req.transcript {
        Some(file) => {
            let text = read_transcript_text(file)?;
            require_words(file, &text)?;
            let words = transcript::words_from_text(&text);
            let aligned = align::align_file(&req.video, &words, &stage("align", 0.05, 0.3))?;
            let alignment = aligned.alignment;
            if !alignment.words.is_empty()
                && alignment.unaligned_words.len() == alignment.words.len()
            {
                return Err(AnnotateError::NothingAligned {
                    transcript: file.clone(),
                    video: req.video.clone(),
                    words: alignment.words.len(),
                });
            }
            TranscriptDoc {
                format_version: FORMAT_VERSION,
                origin: TranscriptOrigin::User {
                    file: std::fs::canonicalize(file).unwrap_or_else(|_| file.clone()),
                },
                words: alignment.timed_words(),
                alignment: Some(alignment),
                text,
                language: None,
                word_facts: Vec::new(),
            }
        }
        None => {
            let opts = TranscribeOptions {
                language: req.language.clone(),
                ..TranscribeOptions::default()
            };
            let draft = transcribe_file(&req.video, &opts, &stage("transcribe", 0.05, 0.3))?;
            if !draft.words.is_empty() && !crate::transcript::g2p::is_english(&draft.language) {
                return Err(AnnotateError::UnsupportedLanguage {
                    lang: format!("{} (detected by Whisper)", draft.language),
                });
            }
            detected = Some(draft.language.clone());
            if draft.words.is_empty() {
                ctx.report(0.3, "no speech heard: the project starts without words");
            }
            let origin = if draft.words.is_empty() {
                TranscriptOrigin::None
            } else {
                TranscriptOrigin::Draft
            };
            let words = draft
                .alignment
                .as_ref()
                .map(|a| a.timed_words())
                .unwrap_or_default();
            let word_facts = if words.len() == draft.words.len() {
                draft
                    .words
                    .iter()
                    .map(|w| WordFacts {
                        confidence: w.confidence.clamp(0.0, 1.0) as f32,
                        filler: w.filler,
                    })
                    .collect()
            } else {
                Vec::new()
            };
            TranscriptDoc {
                format_version: FORMAT_VERSION,
                origin,
                text: draft.text,
                words,
                alignment: draft.alignment,
                language: Some(draft.language),
                word_facts,
            }
        }
    };
    ctx.check_cancelled()?;
    let (face_params, lighting) = fit_video_params(
        &req.video,
        &FitVideoOptions::default(),
        &stage("face", 0.3, 0.95),
    )?;
    ctx.check_cancelled()?;
    ctx.report(0.95, "hashing source and writing project");
    // The project is built in a hidden sibling folder and renamed into place when complete,
    // so a failure leaves nothing half-made; a replaced project is swapped out whole, so
    // nothing of it (edits, autosave, a renderer trained for the old transcript) survives
    // into the new one, and a failure leaves it as it was.
    let staging = Staging::new(&req.out, replacing);
    let language = detected
        .or_else(|| req.language.clone())
        .unwrap_or_else(|| "en".to_owned());
    let project = Project::create(staging.dir(), &req.video, info, doc, &language, false)?;
    let face_dir = project.dir().join("face");
    face_params.save(&face_dir)?;
    if let Some(lighting) = &lighting {
        lighting.save(&face_dir)?;
    }
    let project = staging.commit(project)?;
    // The face data (an hour's fits) is saved; it is not held while the audio is decoded.
    drop((face_params, lighting));
    ctx.report(0.99, "caching the audio and the pauses");
    warm_caches(&project);
    ctx.report(1.0, "done");
    Ok(project)
}

/// Fills the project's caches that make planning fast (best effort: a failure here returns at
/// plan time, with its message): the source audio at its own rate (`cache/audio-*`, so
/// planning does not decode it) and where edits may cut it (`cache/cuts.json`, every pause
/// scanned once). `annotate` does this; a project made before a cache existed gets it here.
pub fn warm_caches(project: &Project) {
    let _ = crate::engine::project::audio_cache::warm(project);
    if let Ok(planner) = crate::engine::blend::Planner::open(project, None, Default::default()) {
        let key = planner.cuts_key();
        if crate::engine::project::cuts_cache::read(project, &key).is_none() {
            let _ =
                crate::engine::project::cuts_cache::write(project, &key, &planner.source_cuts());
        }
    }
}

/// Whether `req.out` is an existing project to replace (`req.replace` given); `Err` when it
/// may not be written: a name without `.retake`, an existing project without `replace` (or
/// with the video or transcript inside it), or anything else that is not an empty folder.
fn check_destination(req: &AnnotateRequest) -> Result<bool, AnnotateError> {
    let out = req.out.as_path();
    if out.extension().and_then(|e| e.to_str()) != Some("retake") {
        return Err(ProjectError::BadName {
            dir: out.to_path_buf(),
        }
        .into());
    }
    if !out.exists() {
        return Ok(false);
    }
    let empty_dir = std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_none());
    if empty_dir {
        return Ok(false);
    }
    if !out.join("project.json").is_file() {
        return Err(ProjectError::ExistsNotAProject {
            dir: out.to_path_buf(),
        }
        .into());
    }
    if !req.replace {
        return Err(ProjectError::Exists {
            dir: out.to_path_buf(),
        }
        .into());
    }
    let inputs = std::iter::once(&req.video).chain(req.transcript.as_ref());
    if let Ok(dir) = std::fs::canonicalize(out) {
        for input in inputs {
            if std::fs::canonicalize(input).is_ok_and(|p| p.starts_with(&dir)) {
                return Err(AnnotateError::InputInsideProject {
                    input: input.clone(),
                    dir: out.to_path_buf(),
                });
            }
        }
    }
    Ok(true)
}

/// Removes `.new-PID-N-NAME` folders beside `out` that a killed annotate of the same
/// destination left (see [`crate::engine::atomic::left_behind_beside`]). An `.old-`
/// folder is never touched: it may be the only copy of a replaced project.
fn remove_orphaned_staging(out: &Path) {
    let Some(name) = out.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    // `.new-PID-N-NAME`
    let pid_of = |file: &str| {
        let mut parts = file.strip_prefix(".new-")?.splitn(3, '-');
        let (pid, n, rest) = (parts.next()?, parts.next()?, parts.next()?);
        (n.parse::<u64>().is_ok() && rest == name).then_some(())?;
        pid.parse::<u32>().ok()
    };
    for orphan in crate::engine::atomic::left_behind_beside(out, pid_of) {
        let _ = std::fs::remove_dir_all(orphan);
    }
}

/// Where a project is built: a hidden sibling of `out` that becomes `out` on
/// [`Staging::commit`] (removed if the annotation fails or is cancelled).
struct Staging {
    out: PathBuf,
    /// The sibling folder (taken by `commit`).
    temp: Option<PathBuf>,
    /// `out` is an existing project to move away first.
    replacing: bool,
}

impl Staging {
    fn new(out: &Path, replacing: bool) -> Self {
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let name = out.file_name().unwrap_or_default().to_string_lossy();
        let temp = out.with_file_name(format!(".new-{}-{n}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&temp);
        remove_orphaned_staging(out);
        Self {
            out: out.to_path_buf(),
            temp: Some(temp),
            replacing,
        }
    }

    fn dir(&self) -> &Path {
        self.temp.as_deref().unwrap_or(&self.out)
    }

    /// Moves the built project to `out`, swapping out (and then removing) the old one
    /// when replacing.
    fn commit(mut self, built: Project) -> Result<Project, ProjectError> {
        let Some(temp) = self.temp.take() else {
            return Ok(built);
        };
        let io = |e| ProjectError::io(&self.out, e);
        let fail = |e| {
            let _ = std::fs::remove_dir_all(&temp);
            Err(io(e))
        };
        if !self.replacing {
            // `out` is absent or an empty folder (removed first: rename replaces one only
            // on some systems).
            if self.out.is_dir() {
                if let Err(e) = std::fs::remove_dir(&self.out) {
                    return fail(e);
                }
            }
            if let Some(parent) = self.out.parent().filter(|p| !p.as_os_str().is_empty()) {
                if let Err(e) = std::fs::create_dir_all(parent) {
                    return fail(e);
                }
            }
            return match std::fs::rename(&temp, &self.out) {
                Ok(()) => Ok(built.moved_to(&self.out)),
                Err(e) => fail(e),
            };
        }
        let name = self.out.file_name().unwrap_or_default().to_string_lossy();
        let old = self
            .out
            .with_file_name(format!(".old-{}-{name}", std::process::id()));
        if let Err(e) = std::fs::rename(&self.out, &old) {
            return fail(e);
        }
        if let Err(e) = std::fs::rename(&temp, &self.out) {
            let _ = std::fs::remove_dir_all(&temp);
            if std::fs::rename(&old, &self.out).is_err() {
                // Say where the old project is rather than lose it.
                return Err(ProjectError::io(
                    &self.out,
                    std::io::Error::other(format!(
                        "{e}; the previous project is kept at {}",
                        old.display()
                    )),
                ));
            }
            return Err(io(e));
        }
        let _ = std::fs::remove_dir_all(&old);
        Ok(built.moved_to(&self.out))
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if let Some(temp) = &self.temp {
            let _ = std::fs::remove_dir_all(temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(target_os = "linux")]
    fn staging_folders_of_killed_annotates_are_removed_and_old_projects_kept() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("p.retake");
        // A pid above the kernel's maximum (2^22) never runs.
        let orphan = dir.path().join(".new-4194999-0-p.retake");
        let recent = dir.path().join(".new-4194999-1-p.retake");
        let other = dir.path().join(".new-4194999-0-q.retake");
        let old_project = dir.path().join(".old-4194999-p.retake");
        let long_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(120);
        for d in [&orphan, &recent, &other, &old_project] {
            std::fs::create_dir(d).unwrap();
            std::fs::write(d.join("project.json"), b"{}").unwrap();
            if d != &recent {
                std::fs::File::open(d)
                    .unwrap()
                    .set_modified(long_ago)
                    .unwrap();
            }
        }
        let staging = Staging::new(&out, false);
        assert!(
            !orphan.exists(),
            "a killed annotate's staging folder is removed"
        );
        assert!(recent.exists(), "one touched just now may still be written");
        assert!(other.exists(), "another destination's is not touched");
        assert!(
            old_project.exists(),
            "a swapped-out project is never removed"
        );
        drop(staging);
    }
}
