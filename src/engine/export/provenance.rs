//! The provenance record written beside every export with synthesized frames
//! (`OUT.provenance.json`): what tool made it from which source, the edit, which output times
//! are synthesized, how they are watermarked, and the consent statement.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::engine::compose::RendererKind;
use crate::engine::project::{sha256_file, Project};
use crate::engine::watermark::Corner;
use crate::timeline::plan::{Plan, RegionKind};

use super::{ExportError, LabelScope, WatermarkOptions};

pub const PROVENANCE_FORMAT: &str = "retake-provenance/1";

/// `clip.mp4` → `clip.provenance.json` beside it.
pub fn provenance_path(out: &Path) -> PathBuf {
    out.with_extension("provenance.json")
}

#[derive(Debug, Clone, Serialize)]
pub struct Provenance {
    pub format: &'static str,
    pub statement: &'static str,
    pub tool: String,
    pub created_unix_s: u64,
    pub output: OutputRef,
    pub source: SourceInfo,
    pub edit: EditInfo,
    /// A self-reenactment's source frames `[start, end)` (its output frame k is source
    /// frame start + k, re-rendered); absent for edits.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reenacted_source_frames: Option<[u32; 2]>,
    /// Output time ranges that are synthesized (re-rendered or retimed), seconds.
    pub synthetic_ranges: Vec<[f64; 2]>,
    pub renderer: RendererKind,
    /// Who speaks the new words: own voice, espeak-ng TTS, or a recorded take.
    pub voice: String,
    pub watermark: WatermarkInfo,
    pub consent: String,
    /// Other people's recordings that shaped the new words' mouths (`retake mouth-prior`);
    /// absent when the speaker's own footage alone did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mouth_prior: Option<MouthPriorInfo>,
}

/// What the record says of a mouth prior: how much footage of how many other recordings,
/// named by their videos' SHA-256 only (their paths are the user's, not for publishing).
#[derive(Debug, Clone, Serialize)]
pub struct MouthPriorInfo {
    pub recordings: usize,
    pub frames: usize,
    pub source_sha256: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct OutputRef {
    pub file: String,
    pub sha256: String,
    pub duration_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SourceInfo {
    pub file: String,
    pub sha256: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct EditInfo {
    pub original_text: String,
    pub edited_text: String,
    pub operations: Vec<crate::transcript::EditOp>,
    pub regions: Vec<RegionInfo>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RegionInfo {
    pub kind: RegionKind,
    pub out_start_s: f64,
    pub out_end_s: f64,
    pub source_start_s: f64,
    pub source_end_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct WatermarkInfo {
    pub visible_label: String,
    pub label_corner: &'static str,
    pub label_height_frac: f32,
    pub label_opacity: f32,
    pub label_scope: LabelScope,
    pub invisible: &'static str,
    pub project_id: String,
    pub segments: usize,
    pub mp4_tags: &'static str,
}

pub struct Inputs<'a> {
    pub project: &'a Project,
    pub edited: &'a crate::transcript::word_edit::EditedTranscript,
    pub plan: &'a Plan,
    pub out: &'a Path,
    pub renderer: RendererKind,
    pub consent: &'a str,
    pub watermark: &'a WatermarkOptions,
    pub project_id: u32,
    pub synthetic_ranges: &'a [[f64; 2]],
    /// The mouth prior the plan's mouth model was pulled towards, if any.
    pub mouth_prior: Option<&'a crate::engine::blend::MouthPrior>,
}

/// What [`Provenance::reenactment`] records.
pub struct Reenactment<'a> {
    pub project: &'a Project,
    pub out: &'a Path,
    /// Source frames re-rendered, in order.
    pub frames: std::ops::Range<u32>,
    pub renderer: RendererKind,
    pub consent: &'a str,
    pub watermark: &'a WatermarkOptions,
    pub project_id: u32,
}

fn now_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// The project's original transcript as one line.
fn transcript_text(project: &Project) -> String {
    let words: Vec<&str> = project
        .transcript
        .words
        .iter()
        .map(|w| w.text.as_str())
        .collect();
    words.join(" ")
}

fn output_ref(out: &Path, duration_s: f64) -> Result<OutputRef, String> {
    Ok(OutputRef {
        file: file_name(out),
        sha256: sha256_file(out).map_err(|e| format!("hashing the output: {e}"))?,
        duration_s,
    })
}

fn source_info(project: &Project) -> SourceInfo {
    SourceInfo {
        file: project.source_path().display().to_string(),
        sha256: project.meta.source.sha256.clone(),
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn watermark_info(w: &WatermarkOptions, project_id: u32, segments: usize) -> WatermarkInfo {
    let label = w.label.clamped();
    WatermarkInfo {
        visible_label: label.text.clone(),
        label_corner: corner_name(label.corner),
        label_height_frac: label.height_frac,
        label_opacity: label.opacity,
        label_scope: w.scope,
        invisible: "retake spread-spectrum luma mark (pilot + CRC-16 payload), in every synthesized frame",
        project_id: format!("{project_id:08x}"),
        segments,
        mp4_tags: "comment, retake_synthetic, retake_synthetic_ranges, retake_source_sha256, retake_project_id, retake_provenance",
    }
}

fn corner_name(c: Corner) -> &'static str {
    match c {
        Corner::TopLeft => "top_left",
        Corner::TopRight => "top_right",
        Corner::BottomLeft => "bottom_left",
        Corner::BottomRight => "bottom_right",
    }
}

/// The facts of `out`'s C2PA manifest (`kind`: "edited" or "reenacted").
pub fn manifest_facts(
    project: &Project,
    out: &Path,
    synthetic_ranges: &[[f64; 2]],
    consent: &str,
    renderer: RendererKind,
    voice: &str,
    kind: &'static str,
) -> crate::engine::signing::ManifestFacts {
    let source = source_info(project);
    crate::engine::signing::ManifestFacts {
        title: file_name(out),
        source_file: file_name(Path::new(&source.file)),
        source_sha256: source.sha256,
        synthetic_ranges: synthetic_ranges.to_vec(),
        consent: consent.to_owned(),
        renderer: renderer.name().to_owned(),
        voice: voice.to_owned(),
        project_id: super::project_id(project),
        kind,
    }
}

impl Provenance {
    pub fn new(i: Inputs<'_>) -> Result<Self, String> {
        Ok(Self {
            format: PROVENANCE_FORMAT,
            statement: "This video was synthetically edited with retake: the time ranges below contain frames whose lower face was re-rendered (and speech retimed or synthesized) from an edited transcript.",
            tool: format!("retake {}", env!("CARGO_PKG_VERSION")),
            created_unix_s: now_s(),
            output: output_ref(i.out, i.plan.duration_s)?,
            source: source_info(i.project),
            edit: EditInfo {
                original_text: transcript_text(i.project),
                edited_text: i.edited.text(),
                operations: i.edited.edit.ops(),
                regions: i
                    .plan
                    .regions
                    .iter()
                    .filter(|r| r.kind != RegionKind::Copy)
                    .map(|r| RegionInfo {
                        kind: r.kind,
                        out_start_s: r.start_s,
                        out_end_s: r.end_s,
                        source_start_s: r.source_start_s,
                        source_end_s: r.source_end_s,
                    })
                    .collect(),
            },
            reenacted_source_frames: None,
            synthetic_ranges: i.synthetic_ranges.to_vec(),
            renderer: i.renderer,
            voice: i.plan.voice.clone(),
            watermark: watermark_info(i.watermark, i.project_id, i.synthetic_ranges.len()),
            consent: i.consent.to_owned(),
            mouth_prior: i.mouth_prior.map(|p| MouthPriorInfo {
                recordings: p.sources.len(),
                frames: p.frames,
                source_sha256: p.source_sha256.clone(),
            }),
        })
    }

    /// The record of a self-reenactment (`retake reenact --out`): every frame of `out`
    /// re-rendered from the tracked parameters of source frames `frames`, no edit, no audio.
    pub fn reenactment(r: Reenactment<'_>) -> Result<Self, String> {
        let text = transcript_text(r.project);
        let duration_s = r.frames.len() as f64 / r.project.meta.media.fps.max(1e-9);
        Ok(Self {
            format: PROVENANCE_FORMAT,
            statement: "This video is a synthetic self-reenactment made with retake: every frame's lower face was re-rendered from the face parameters tracked in the source frames below (no transcript edit, no audio).",
            tool: format!("retake {}", env!("CARGO_PKG_VERSION")),
            created_unix_s: now_s(),
            output: output_ref(r.out, duration_s)?,
            source: source_info(r.project),
            edit: EditInfo {
                original_text: text.clone(),
                edited_text: text,
                operations: Vec::new(),
                regions: Vec::new(),
            },
            reenacted_source_frames: Some([r.frames.start, r.frames.end]),
            synthetic_ranges: vec![[0.0, duration_s]],
            renderer: r.renderer,
            voice: "none (video only)".into(),
            watermark: watermark_info(r.watermark, r.project_id, 1),
            consent: r.consent.trim().to_owned(),
            mouth_prior: None,
        })
    }

    /// Write the record beside `out`, atomically; returns its path. When it cannot be
    /// written (a full disk), `out` is removed: a synthetic video is never left without the
    /// record its tags name.
    pub fn write_beside(&self, out: &Path) -> Result<PathBuf, ExportError> {
        let path = provenance_path(out);
        let written = serde_json::to_vec_pretty(self)
            .map_err(|e| e.to_string())
            .and_then(|json| {
                crate::engine::atomic::write_atomic(&path, &json).map_err(|e| e.to_string())
            });
        match written {
            Ok(()) => Ok(path),
            Err(detail) => {
                let _ = std::fs::remove_file(out);
                Err(ExportError::Write {
                    path,
                    detail: format!(
                        "{detail}; {} was removed, as it does not go without this record",
                        out.display()
                    ),
                })
            }
        }
    }
}
