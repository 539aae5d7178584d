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
    /// Output time ranges that are synthesized (re-rendered or retimed), seconds.
    pub synthetic_ranges: Vec<[f64; 2]>,
    pub renderer: RendererKind,
    /// Who speaks the new words: own voice, espeak-ng TTS, or a recorded take.
    pub voice: String,
    pub watermark: WatermarkInfo,
    pub consent: String,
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
    pub edited_text: &'a str,
    pub plan: &'a Plan,
    pub out: &'a Path,
    pub renderer: RendererKind,
    pub consent: &'a str,
    pub watermark: &'a WatermarkOptions,
    pub project_id: u32,
    pub synthetic_ranges: &'a [[f64; 2]],
}

fn corner_name(c: Corner) -> &'static str {
    match c {
        Corner::TopLeft => "top_left",
        Corner::TopRight => "top_right",
        Corner::BottomLeft => "bottom_left",
        Corner::BottomRight => "bottom_right",
    }
}

impl Provenance {
    pub fn new(i: Inputs<'_>) -> Result<Self, String> {
        let original: Vec<String> = i
            .project
            .transcript
            .words
            .iter()
            .map(|w| w.text.clone())
            .collect();
        let edited = crate::transcript::words_from_text(i.edited_text);
        let tx = crate::transcript::diff(&i.project.transcript.words, &edited);
        let label = i.watermark.label.clamped();
        let sha = sha256_file(i.out).map_err(|e| format!("hashing the output: {e}"))?;
        Ok(Self {
            format: PROVENANCE_FORMAT,
            statement: "This video was synthetically edited with retake: the time ranges below contain frames whose lower face was re-rendered (and speech retimed or synthesized) from an edited transcript.",
            tool: format!("retake {}", env!("CARGO_PKG_VERSION")),
            created_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            output: OutputRef {
                file: i
                    .out
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                sha256: sha,
                duration_s: i.plan.duration_s,
            },
            source: SourceInfo {
                file: i.project.source_path().display().to_string(),
                sha256: i.project.meta.source.sha256.clone(),
            },
            edit: EditInfo {
                original_text: original.join(" "),
                edited_text: i.edited_text.trim().to_owned(),
                operations: tx.ops(),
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
            synthetic_ranges: i.synthetic_ranges.to_vec(),
            renderer: i.renderer,
            voice: i.plan.voice.clone(),
            watermark: WatermarkInfo {
                visible_label: label.text.clone(),
                label_corner: corner_name(label.corner),
                label_height_frac: label.height_frac,
                label_opacity: label.opacity,
                label_scope: i.watermark.scope,
                invisible: "retake spread-spectrum luma mark (pilot + CRC-16 payload), in every synthesized frame",
                project_id: format!("{:08x}", i.project_id),
                segments: i.synthetic_ranges.len(),
                mp4_tags: "comment, retake_synthetic, retake_synthetic_ranges, retake_source_sha256, retake_project_id, retake_provenance",
            },
            consent: i.consent.to_owned(),
        })
    }

    /// Write the record beside `out`, atomically; returns its path.
    pub fn write_beside(&self, out: &Path) -> Result<PathBuf, ExportError> {
        let path = provenance_path(out);
        let json = serde_json::to_vec_pretty(self).map_err(|e| ExportError::Write {
            path: path.clone(),
            detail: e.to_string(),
        })?;
        crate::engine::atomic::write_atomic(&path, &json).map_err(|e| ExportError::Write {
            path: path.clone(),
            detail: e.to_string(),
        })?;
        Ok(path)
    }
}
