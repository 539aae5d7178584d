//! `retake verify`: whether a video came out of retake and which time ranges were
//! synthesized — from the pixels (the invisible mark) even when the metadata was stripped,
//! with the signed C2PA manifest (validated against retake's local CA and any trust
//! anchors given), the MP4 tags and the provenance record reported beside when they are
//! there.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::engine::job::JobContext;
use crate::engine::media::{container_tags, MediaError, RgbaConverter, VideoReader};
use crate::engine::watermark::{frame_evidence, DetectedRange, Detector, Payload};

/// Frames are scaled to this longer side before detection (the mark lives in low and middle
/// frequencies, so nothing of it is lost, and decoding dominates anyway).
const DETECT_SIDE: u32 = 1024;

#[derive(Debug, Clone, Serialize)]
pub struct VerifyReport {
    pub file: PathBuf,
    /// The invisible mark was found in the pixels.
    pub watermarked: bool,
    pub synthetic_ranges: Vec<[f64; 2]>,
    /// The payload of the first range whose payload decoded.
    pub payload: Option<Payload>,
    pub ranges: Vec<DetectedRange>,
    pub max_score: f32,
    pub threshold: f32,
    pub frames_checked: u32,
    /// The C2PA manifest: present, valid (signature and content hashes), trusted, issuer,
    /// the synthetic ranges it declares.
    pub c2pa: crate::engine::signing::C2paReport,
    pub metadata: Metadata,
}

#[derive(Debug, Clone, Serialize)]
pub struct Metadata {
    /// The MP4 says it is synthetically edited (`retake_synthetic` tag).
    pub synthetic_tag: bool,
    pub tags: Vec<(String, String)>,
    /// The provenance record beside the file, when present, readable and about this file
    /// (its `output.sha256` is the file's).
    pub provenance: Option<serde_json::Value>,
    /// Why a provenance record beside the file was not taken (e.g. it describes another
    /// version of the file).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub provenance_problem: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error("verify cancelled")]
    Cancelled,
    #[error("{}: {detail}", path.display())]
    Frame { path: PathBuf, detail: String },
}

/// Verifies `path`, trusting retake's local CA (when this machine has one).
pub fn verify(path: &Path, ctx: &JobContext) -> Result<VerifyReport, VerifyError> {
    verify_trusting(path, &[], ctx)
}

/// Verifies `path`, trusting retake's local CA and the PEM certificates `anchors`.
pub fn verify_trusting(
    path: &Path,
    anchors: &[String],
    ctx: &JobContext,
) -> Result<VerifyReport, VerifyError> {
    let tags = container_tags(path)?;
    let mut trusted: Vec<String> = anchors.to_vec();
    trusted.extend(crate::engine::signing::local_trust_anchor());
    let mut c2pa = crate::engine::signing::read_manifest(path, &trusted);
    let mut reader = VideoReader::open(path)?;
    let fps = reader.info().fps.max(1e-3);
    let total = reader.info().frames.max(1);
    let mut conv = RgbaConverter::default();
    let mut det = Detector::new();
    let mut n = 0u32;
    while let Some((i, frame)) = reader.next_frame()? {
        if ctx.cancel_token().is_cancelled() {
            return Err(VerifyError::Cancelled);
        }
        let img = conv.convert(&frame, DETECT_SIDE)?;
        let ev =
            frame_evidence(&img.pixels, img.width, img.height).map_err(|e| VerifyError::Frame {
                path: path.to_path_buf(),
                detail: format!("frame {i}: {e}"),
            })?;
        det.push(f64::from(i) / fps, ev);
        n += 1;
        if n.is_multiple_of(30) {
            ctx.report(n as f32 / total as f32, "checking frames");
        }
    }
    let d = det.finish();
    let pixel_project = d
        .ranges
        .iter()
        .find_map(|r| r.payload)
        .map(|p| p.project_id);
    c2pa.mark_matches = c2pa
        .mark_project_id
        .zip(pixel_project)
        .map(|(named, found)| named == found);
    let (provenance, provenance_problem) = provenance_of(path);
    Ok(VerifyReport {
        file: path.to_path_buf(),
        watermarked: d.watermarked,
        synthetic_ranges: d.ranges.iter().map(|r| [r.start_s, r.end_s]).collect(),
        payload: d.ranges.iter().find_map(|r| r.payload),
        max_score: d.max_score,
        threshold: d.threshold,
        ranges: d.ranges,
        frames_checked: n,
        c2pa,
        metadata: Metadata {
            synthetic_tag: tags
                .iter()
                .any(|(k, v)| k == "retake_synthetic" && v == "1"),
            tags,
            provenance,
            provenance_problem,
        },
    })
}

/// The provenance record beside `path` when it describes this very file, else why not
/// (`(None, None)`: there is none).
fn provenance_of(path: &Path) -> (Option<serde_json::Value>, Option<String>) {
    let record_path = super::provenance_path(path);
    let Ok(bytes) = std::fs::read(&record_path) else {
        return (None, None);
    };
    let Ok(record) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
        return (
            None,
            Some(format!(
                "{}: not a JSON provenance record",
                record_path.display()
            )),
        );
    };
    let Some(claimed) = record
        .pointer("/output/sha256")
        .and_then(|v| v.as_str())
        .map(str::to_owned)
    else {
        return (
            None,
            Some(format!(
                "{}: has no output.sha256, so it cannot be tied to this file; ignored",
                record_path.display()
            )),
        );
    };
    match crate::engine::project::sha256_file(path) {
        Ok(actual) if actual == claimed => (Some(record), None),
        Ok(_) => (
            None,
            Some(format!(
                "{}: describes another file (its output sha256 differs from this file's); ignored",
                record_path.display()
            )),
        ),
        Err(e) => (None, Some(format!("{}: cannot hash: {e}", path.display()))),
    }
}
