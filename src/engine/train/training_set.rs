//! `retake export-training-set`: the paired corpus T = {(f_i, r_i)} of sec. 3.5.1 written
//! from the engine itself, so training and synthesis see the same inputs by construction:
//! r_i is made by `compose::FrameComposer` (the `composite` renderer, the frame's own
//! tracked parameters) exactly as at synthesis time, and so is the second input x_i (the
//! `transfer` renderer: a donor frame's real lower face on the same geometry; the donor is
//! a training frame at least a second away, the rule `reenact` and `eval` use, so the
//! network never sees the answer in its input). Every image is cropped by
//! `FaceRig::crop_box`. Layout and fields: `model_training/CONTRACT.md` §1.
//!
//! The last part of the clip (default 20 %) is held out: marked `held_out` in the manifest,
//! never a training frame.

use std::collections::BTreeSet;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::engine::compose::{
    collect_crops, ComposeError, DonorIndex, DonorPolicy, FaceRig, FrameComposer, FrameRequest,
    RendererKind, OUTER_LIPS,
};
use crate::engine::job::JobContext;
use crate::engine::media::{MediaError, RgbaConverter, VideoReader};
use crate::engine::neural::{mouth_mask, sample, CropBox, HISTORY};
use crate::engine::project::{Project, ProjectError};
use crate::gpu::{GpuContext, GpuError};

pub const MANIFEST_FORMAT: &str = "retake-training-set";
pub const MANIFEST_VERSION: u32 = 2;
pub const MANIFEST_FILE: &str = "manifest.json";
/// Default fraction of the clip (its end) never used for training.
pub const DEFAULT_HELD_OUT: f64 = 0.2;

#[derive(Debug, thiserror::Error)]
pub enum TrainingSetError {
    #[error(transparent)]
    Project(#[from] ProjectError),
    #[error(transparent)]
    Compose(#[from] ComposeError),
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("{}: {detail}", path.display())]
    Invalid { path: PathBuf, detail: String },
    #[error("{}: cannot write: {detail}", path.display())]
    Write { path: PathBuf, detail: String },
    #[error("cancelled")]
    Cancelled,
}

/// What to export.
#[derive(Debug, Clone)]
pub struct TrainingSetOptions {
    /// Source frames (default: the whole clip).
    pub frames: Option<Range<u32>>,
    /// Crop side in pixels (the model's input size).
    pub crop_size: u32,
    /// Fraction of the clip, at its end, that is held out.
    pub held_out: f64,
}

impl Default for TrainingSetOptions {
    fn default() -> Self {
        Self {
            frames: None,
            crop_size: 128,
            held_out: DEFAULT_HELD_OUT,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FrameEntry {
    pub index: u32,
    pub split: &'static str,
    pub composite: String,
    pub transfer: String,
    /// The donor frame of `transfer`.
    pub donor: u32,
    pub target: String,
    pub mouth: String,
    pub mask: String,
    pub crop: CropBox,
}

/// `manifest.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    pub format: &'static str,
    pub version: u32,
    pub source: PathBuf,
    pub source_sha256: String,
    pub fps: f64,
    pub frame_size: [u32; 2],
    pub crop_size: u32,
    pub history: usize,
    pub held_out_from: u32,
    /// Transfer donors are training frames at least this many frames away.
    pub donor_min_gap: u32,
    pub frames: Vec<FrameEntry>,
}

/// What was written.
#[derive(Debug, Clone, Serialize)]
pub struct TrainingSetSummary {
    pub manifest: PathBuf,
    pub train_frames: u32,
    pub held_out_frames: u32,
    /// Frames without a usable face, left out.
    pub skipped_frames: u32,
    pub held_out_from: u32,
    pub crop_size: u32,
}

fn png(path: &Path, data: &[u8], c: u32, color: png::ColorType) -> Result<(), TrainingSetError> {
    let err = |detail: String| TrainingSetError::Write {
        path: path.to_path_buf(),
        detail,
    };
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, c, c);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header().map_err(|e| err(e.to_string()))?;
        w.write_image_data(data).map_err(|e| err(e.to_string()))?;
    }
    crate::engine::atomic::write_atomic(path, &bytes).map_err(|e| err(e.to_string()))
}

/// The first held-out frame of a clip of `frames` frames.
pub fn held_out_from(frames: u32, held_out: f64) -> u32 {
    let keep = (f64::from(frames) * (1.0 - held_out.clamp(0.0, 1.0))).floor();
    keep as u32
}

fn check_dir(dir: &Path) -> Result<(), TrainingSetError> {
    let invalid = |detail: &str| TrainingSetError::Invalid {
        path: dir.to_path_buf(),
        detail: detail.to_string(),
    };
    if dir.is_file() {
        return Err(invalid("is a file; expected a folder for the training set"));
    }
    if dir.is_dir() {
        let empty = std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none());
        if !empty && !dir.join(MANIFEST_FILE).is_file() {
            return Err(invalid(
                "is not empty and holds no training set; choose an empty or new folder",
            ));
        }
    }
    Ok(())
}

/// Write the training set of the project at `project_dir` into `out_dir`.
pub fn export_training_set(
    project_dir: &Path,
    out_dir: &Path,
    opts: &TrainingSetOptions,
    ctx: &JobContext,
) -> Result<TrainingSetSummary, TrainingSetError> {
    let project = Project::open(project_dir)?;
    let rig = FaceRig::load(project_dir)?;
    let c = opts.crop_size;
    if !(16..=1024).contains(&c) || !c.is_multiple_of(16) {
        return Err(TrainingSetError::Invalid {
            path: out_dir.to_path_buf(),
            detail: format!("crop size {c}: expected a multiple of 16 in 16..=1024"),
        });
    }
    check_dir(out_dir)?;
    let frames_dir = out_dir.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|e| TrainingSetError::Write {
        path: frames_dir.clone(),
        detail: e.to_string(),
    })?;
    let mut reader = VideoReader::open(project.source_path())?;
    let info = reader.info().clone();
    let (w, h) = (info.width, info.height);
    let range = opts.frames.clone().unwrap_or(0..info.frames);
    if range.start >= range.end || range.end > info.frames {
        return Err(TrainingSetError::Invalid {
            path: project_dir.to_path_buf(),
            detail: format!(
                "frames {}..{} are outside the clip's 0..{}",
                range.start, range.end, info.frames
            ),
        });
    }
    let held_from = held_out_from(info.frames, opts.held_out);
    // Transfer donors: training frames only, at least a second away (as in `reenact`).
    let policy = DonorPolicy::a_second_apart(info.fps, Some((0..held_from).collect()));
    let index = DonorIndex::new(&rig);
    let donor_of: Vec<Option<u32>> = range
        .clone()
        .map(|i| {
            let fit = rig.params.smoothed.get(i as usize).filter(|f| f.usable)?;
            index.choose(&rig, &fit.expression, i, &policy)
        })
        .collect();
    let needed: BTreeSet<u32> = donor_of.iter().flatten().copied().collect();
    let crops = collect_crops(project.source_path(), &rig, &needed, &ctx.sub(0.0, 0.2))?;
    if ctx.cancel_token().is_cancelled() {
        return Err(TrainingSetError::Cancelled);
    }
    let gpu = GpuContext::headless()?;
    let mut composer = FrameComposer::new(&gpu, RendererKind::Composite, w, h)?;
    let mut transferer = FrameComposer::new(&gpu, RendererKind::Transfer, w, h)?;
    let mut conv = RgbaConverter::default();
    let mut entries = Vec::new();
    let mut skipped = 0u32;
    let total = (range.end - range.start).max(1) as f32;
    for i in range.clone() {
        if ctx.cancel_token().is_cancelled() {
            return Err(TrainingSetError::Cancelled);
        }
        ctx.report(
            0.2 + 0.8 * (i - range.start) as f32 / total,
            "rendering composites",
        );
        let frame = reader.frame_at(i)?;
        let real = conv.convert(&frame, u32::MAX)?;
        let fit = rig.params.smoothed.get(i as usize).filter(|f| f.usable);
        let donor = donor_of[(i - range.start) as usize].and_then(|d| crops.get(&d));
        let (Some(fit), Some(crop), Some(observed), Some(donor)) =
            (fit, rig.crop_box(i), rig.observed(i), donor)
        else {
            skipped += 1;
            continue;
        };
        let req = FrameRequest {
            background: i,
            background_rgba: &real.pixels,
            expression: &fit.expression,
            donor: Some(donor),
        };
        let Some(composite) = composer.render(&rig, &req)?.map(<[u8]>::to_vec) else {
            skipped += 1;
            continue;
        };
        let Some(transfer) = transferer.render(&rig, &req)?.map(<[u8]>::to_vec) else {
            skipped += 1;
            continue;
        };
        let mask = composer.mask(&rig, &req)?.unwrap_or_default();
        if mask.len() != (w * h) as usize {
            skipped += 1;
            continue;
        }
        let lips: Vec<[f64; 2]> = OUTER_LIPS
            .iter()
            .filter_map(|&l| observed.pixels.get(l))
            .map(|p| [p[0], p[1]])
            .collect();
        let stem = format!("{i:06}");
        let names = ["r", "f", "m", "a", "t"].map(|k| format!("frames/{stem}_{k}.png"));
        png(
            &out_dir.join(&names[0]),
            &sample(&composite, w, h, 4, 3, &crop, c),
            c,
            png::ColorType::Rgb,
        )?;
        png(
            &out_dir.join(&names[1]),
            &sample(&real.pixels, w, h, 4, 3, &crop, c),
            c,
            png::ColorType::Rgb,
        )?;
        png(
            &out_dir.join(&names[2]),
            &mouth_mask(&lips, &crop, c),
            c,
            png::ColorType::Grayscale,
        )?;
        png(
            &out_dir.join(&names[3]),
            &sample(&mask, w, h, 1, 1, &crop, c),
            c,
            png::ColorType::Grayscale,
        )?;
        png(
            &out_dir.join(&names[4]),
            &sample(&transfer, w, h, 4, 3, &crop, c),
            c,
            png::ColorType::Rgb,
        )?;
        let [composite_name, target, mouth, mask_name, transfer_name] = names;
        entries.push(FrameEntry {
            index: i,
            split: if i >= held_from { "held_out" } else { "train" },
            composite: composite_name,
            transfer: transfer_name,
            donor: donor.index,
            target,
            mouth,
            mask: mask_name,
            crop,
        });
    }
    let manifest = Manifest {
        format: MANIFEST_FORMAT,
        version: MANIFEST_VERSION,
        source: project.source_path().to_path_buf(),
        source_sha256: project.meta.source.sha256.clone(),
        fps: info.fps,
        frame_size: [w, h],
        crop_size: c,
        history: HISTORY,
        held_out_from: held_from,
        donor_min_gap: policy.min_gap_frames,
        frames: entries,
    };
    let path = out_dir.join(MANIFEST_FILE);
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| TrainingSetError::Write {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    crate::engine::atomic::write_atomic(&path, &json).map_err(|e| TrainingSetError::Write {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    ctx.report(1.0, "done");
    let train = manifest
        .frames
        .iter()
        .filter(|f| f.split == "train")
        .count() as u32;
    Ok(TrainingSetSummary {
        manifest: path,
        train_frames: train,
        held_out_frames: manifest.frames.len() as u32 - train,
        skipped_frames: skipped,
        held_out_from: held_from,
        crop_size: c,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_fifth_is_held_out() {
        assert_eq!(held_out_from(600, 0.2), 480);
        assert_eq!(held_out_from(283, 0.2), 226);
        assert_eq!(held_out_from(10, 0.0), 10);
        assert_eq!(held_out_from(10, 1.0), 0);
    }

    #[test]
    fn refuses_a_folder_that_is_not_a_training_set() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("notes.txt"), "x").unwrap();
        let e = check_dir(d.path()).unwrap_err().to_string();
        assert!(e.contains("not empty"), "{e}");
        std::fs::write(d.path().join(MANIFEST_FILE), "{}").unwrap();
        assert!(check_dir(d.path()).is_ok(), "re-export over an old set");
        assert!(check_dir(&d.path().join("notes.txt")).is_err());
    }
}
