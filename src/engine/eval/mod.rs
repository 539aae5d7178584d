//! `retake eval`: self-reenactment of the held-out tail of a clip (never trained on) with
//! every available renderer, under the no-leak rule of `reenact` (inside the mask only
//! pixels of training frames: `composite` uses none, `transfer` takes its donors from the
//! training frames, `neural` was trained on them), measured against the real frames: RMSE on
//! the full frame (the paper's measure) and in the mouth box, PSNR, SSIM in the mouth box,
//! and the lip-aperture error from landmarks re-tracked on the output. Writes `eval.json`,
//! `eval.md` and a side-by-side strip (`eval-strip.png`: truth / composite / transfer /
//! neural, with the visible "AI-edited" label) into the report folder.
//!
//! `retake eval --leave-one-out` measures the planned mouth instead ([`leave_one_out()`]):
//! every sentence re-planned from its own text without its own frames, planned against real
//! mouth opening, and the smoothness of the plans' seams.

pub mod leave_one_out;
mod metrics;
pub mod reenact;
mod strip;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::Serialize;

pub use leave_one_out::{
    leave_one_out, LeaveOneOutError, LeaveOneOutOptions, LeaveOneOutReport, SentenceScore,
    SkippedSentence, Warp,
};
pub use metrics::{lip_aperture, psnr, sharpness, ssim};
pub use strip::{Strip, TILE};

use crate::engine::compose::{bounds_of, ComposeError, FaceRig, RendererKind, OUTER_LIPS};
use crate::engine::face::{FaceModels, FacePaths, FaceTracker, RgbView, TrackMode, TrackerOptions};
use crate::engine::job::JobContext;
use crate::engine::neural::{sample, CropBox};
use crate::engine::project::{Project, ProjectError};
use crate::engine::train::training_set::{held_out_from, DEFAULT_HELD_OUT};
use crate::gpu::{GpuContext, GpuError};
use reenact::{reenact, ReenactError, ReenactOptions};

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Project(#[from] ProjectError),
    #[error(transparent)]
    Compose(#[from] ComposeError),
    #[error(transparent)]
    Reenact(#[from] ReenactError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(transparent)]
    Watermark(#[from] crate::engine::watermark::WatermarkError),
    #[error("{}: {detail}", path.display())]
    Io { path: PathBuf, detail: String },
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Fraction of the clip, at its end, that is held out (as in training).
    pub held_out: f64,
    /// Evaluate at most this many held-out frames (from the start of the tail).
    pub max_frames: Option<u32>,
    /// Folder for the report and the strip.
    pub out_dir: PathBuf,
    /// Rows of the strip.
    pub strip_frames: usize,
}

impl EvalOptions {
    pub fn new(out_dir: PathBuf) -> Self {
        Self {
            held_out: DEFAULT_HELD_OUT,
            max_frames: None,
            out_dir,
            strip_frames: 3,
        }
    }
}

/// One renderer's scores (RGB in [0, 1]).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Score {
    pub rmse_full: f64,
    pub rmse_mouth: f64,
    pub psnr: f64,
    /// Mean SSIM in the mouth box.
    pub ssim: f64,
    /// Sharpness in the mouth box (the variance of the luma's Laplacian, [`sharpness`]) over
    /// all frames, relative to the real frames' (1: as sharp as the footage; below: blurred).
    pub sharpness_mouth: Option<f64>,
    /// Mean |aperture(output) − aperture(truth)|, aperture = inner-lip gap / eye-corner
    /// distance, both re-tracked; `None` when the face models are missing.
    pub lip_aperture_error: Option<f64>,
    /// Render time per frame: GPU composite and read-back (+ generator for neural).
    pub ms_per_frame: f64,
    /// Of that, the generator through ONNX Runtime (neural only).
    pub model_ms_per_frame: Option<f64>,
    pub frames: u32,
}

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Source frames evaluated, `[start, end)`.
    pub held_out: [u32; 2],
    pub renderers: BTreeMap<String, Score>,
    /// Why a renderer was not evaluated.
    pub skipped: BTreeMap<String, String>,
    pub strip: PathBuf,
    pub strip_frames: Vec<u32>,
    pub report: PathBuf,
}

fn io(path: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::Io {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

fn rgb_of(rgba: &[u8]) -> Vec<u8> {
    rgba.chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Aperture of the face in an RGBA frame, re-tracked.
fn aperture(tracker: &mut FaceTracker, i: u32, rgba: &[u8], w: u32, h: u32) -> Option<f64> {
    let rgb = rgb_of(rgba);
    let view = RgbView::packed(w, h, &rgb)?;
    tracker.reset();
    let f = tracker.process(i, &view).ok()?;
    f.face.then(|| lip_aperture(&f.landmarks)).flatten()
}

/// The strip tile of frame `i`: its lower face, a little wider than the model's crop.
fn tile_of(rig: &FaceRig, i: u32, rgba: &[u8], w: u32, h: u32) -> Option<Vec<u8>> {
    let c = rig.crop_box(i)?;
    let grow = 0.15 * c.size;
    let b = CropBox {
        x0: c.x0 - grow,
        y0: c.y0 - grow,
        size: c.size + 2.0 * grow,
    };
    Some(sample(rgba, w, h, 4, 3, &b, TILE))
}

/// Evaluate every available renderer on the held-out tail of the project's clip.
pub fn evaluate(
    project_dir: &Path,
    opts: &EvalOptions,
    ctx: &JobContext,
) -> Result<EvalReport, EvalError> {
    let project = Project::open(project_dir)?;
    let rig = FaceRig::load(project_dir)?;
    let gpu = GpuContext::headless()?;
    let media = &project.meta.media;
    let (w, h) = (media.width, media.height);
    let start = held_out_from(media.frames, opts.held_out);
    let end = opts
        .max_frames
        .map_or(media.frames, |m| media.frames.min(start.saturating_add(m)));
    if start >= end {
        return Err(io(
            project_dir,
            "the held-out tail is empty (clip too short)",
        ));
    }
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| io(&opts.out_dir, e))?;
    let usable: Vec<u32> = (start..end).filter(|&i| rig.pose(i).is_some()).collect();
    let strip_frames: Vec<u32> = (0..opts.strip_frames)
        .filter_map(|k| {
            let at = (2 * k + 1) * usable.len() / (2 * opts.strip_frames.max(1));
            usable.get(at).copied()
        })
        .collect();
    let mut tracker = FaceModels::load(&FacePaths::locate(), 1).ok().map(|m| {
        FaceTracker::new(
            m,
            TrackerOptions {
                mode: TrackMode::Static,
                ..Default::default()
            },
        )
    });
    let mut kinds = vec![RendererKind::Composite, RendererKind::Transfer];
    let mut skipped = BTreeMap::new();
    if crate::engine::neural::has_trained_model(project_dir) {
        kinds.push(RendererKind::Neural);
    } else {
        skipped.insert(
            "neural".to_string(),
            "no trained model (run `retake train`)".to_string(),
        );
    }
    let mut truth_aperture: HashMap<u32, Option<f64>> = HashMap::new();
    let mut truth_tiles: HashMap<u32, Vec<u8>> = HashMap::new();
    let mut tiles: HashMap<(usize, u32), Vec<u8>> = HashMap::new();
    let mut renderers = BTreeMap::new();
    let n = kinds.len() as f32;
    for (col, &kind) in kinds.iter().enumerate() {
        let ropts = ReenactOptions {
            renderer: kind,
            frames: Some(start..end),
            train_frames: Some(0..start),
            neural: Some((
                project_dir.to_path_buf(),
                project.meta.source.sha256.clone(),
            )),
        };
        let (mut ssim_sum, mut ssim_n) = (0.0, 0u32);
        let (mut sharp_out, mut sharp_real) = (0.0, 0.0);
        let (mut ap_sum, mut ap_n) = (0.0, 0u32);
        let sub = ctx.sub(col as f32 / n, (col + 1) as f32 / n);
        let result = reenact(
            project.source_path(),
            &rig,
            &gpu,
            &ropts,
            &sub,
            |i, out, real, rendered| {
                if !rendered {
                    return Ok(());
                }
                if let Some(b) = rig
                    .observed(i)
                    .and_then(|p| bounds_of(OUTER_LIPS.iter().map(|&l| p.pixels[l]), 0.25, w, h))
                {
                    if let Some(s) = ssim(out, real, w, b) {
                        ssim_sum += s;
                        ssim_n += 1;
                    }
                    if let (Some(o), Some(r)) = (sharpness(out, w, b), sharpness(real, w, b)) {
                        sharp_out += o;
                        sharp_real += r;
                    }
                }
                if let Some(t) = tracker.as_mut() {
                    let truth = *truth_aperture
                        .entry(i)
                        .or_insert_with(|| aperture(t, i, real, w, h));
                    if let (Some(a), Some(b)) = (aperture(t, i, out, w, h), truth) {
                        ap_sum += (a - b).abs();
                        ap_n += 1;
                    }
                }
                if strip_frames.contains(&i) {
                    if let Some(t) = tile_of(&rig, i, out, w, h) {
                        tiles.insert((col, i), t);
                    }
                    if let std::collections::hash_map::Entry::Vacant(slot) = truth_tiles.entry(i) {
                        if let Some(t) = tile_of(&rig, i, real, w, h) {
                            slot.insert(t);
                        }
                    }
                }
                Ok(())
            },
        );
        let report = match result {
            Ok(r) => r,
            Err(e) if kind == RendererKind::Neural => {
                skipped.insert("neural".into(), e.to_string());
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        renderers.insert(
            kind.name().to_string(),
            Score {
                rmse_full: report.rmse_full,
                rmse_mouth: report.rmse_mouth,
                psnr: psnr(report.rmse_full * report.rmse_full),
                ssim: if ssim_n > 0 {
                    ssim_sum / f64::from(ssim_n)
                } else {
                    0.0
                },
                sharpness_mouth: (sharp_real > 0.0).then(|| sharp_out / sharp_real),
                lip_aperture_error: (ap_n > 0).then(|| ap_sum / f64::from(ap_n)),
                ms_per_frame: report.render_ms,
                model_ms_per_frame: report.model_ms,
                frames: report.frames_rendered,
            },
        );
    }
    // The strip: truth, then each renderer that ran.
    let ran: Vec<(usize, RendererKind)> = kinds
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, k)| renderers.contains_key(k.name()))
        .collect();
    let mut labels = vec!["ground truth"];
    labels.extend(ran.iter().map(|(_, k)| k.name()));
    let mut strip = Strip::new(strip_frames.len() as u32, &labels);
    for (row, &i) in strip_frames.iter().enumerate() {
        if let Some(t) = truth_tiles.get(&i) {
            strip.tile(row as u32, 0, t);
        }
        for (c, (col, _)) in ran.iter().enumerate() {
            if let Some(t) = tiles.get(&(*col, i)) {
                strip.tile(row as u32, c as u32 + 1, t);
            }
        }
        strip.text(&format!("frame {i}"), 6, 28 + row as u32 * TILE + 6, 16.0);
    }
    // The strip shows synthesized faces: it carries the visible label like every export.
    crate::engine::watermark::Label::new(
        strip.width,
        strip.height,
        &crate::engine::watermark::LabelOptions::default(),
    )?
    .draw(&mut strip.rgba)?;
    let strip_path = opts.out_dir.join("eval-strip.png");
    write_png(&strip_path, &strip)?;
    let report_path = opts.out_dir.join("eval.json");
    let report = EvalReport {
        held_out: [start, end],
        renderers,
        skipped,
        strip: strip_path,
        strip_frames,
        report: report_path.clone(),
    };
    let json = serde_json::to_vec_pretty(&report).map_err(|e| io(&report_path, e))?;
    crate::engine::atomic::write_atomic(&report_path, &json).map_err(|e| io(&report_path, e))?;
    let md_path = opts.out_dir.join("eval.md");
    crate::engine::atomic::write_atomic(&md_path, markdown(&project, &report).as_bytes())
        .map_err(|e| io(&md_path, e))?;
    Ok(report)
}

fn write_png(path: &Path, s: &Strip) -> Result<(), EvalError> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, s.width, s.height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| io(path, e))?;
        w.write_image_data(&s.rgba).map_err(|e| io(path, e))?;
    }
    crate::engine::atomic::write_atomic(path, &bytes).map_err(|e| io(path, e))
}

fn markdown(project: &Project, r: &EvalReport) -> String {
    let mut s = format!(
        "# Self-reenactment of {}\n\nHeld-out source frames {}..{} (never trained on; transfer donors and the neural renderer's training data come from frames before {}).\n\n| renderer | RMSE full | RMSE mouth | PSNR dB | SSIM mouth | sharpness mouth (real = 1) | lip aperture error | ms/frame | generator ms/frame | frames |\n|---|---|---|---|---|---|---|---|---|---|\n",
        project.source_path().display(),
        r.held_out[0],
        r.held_out[1],
        r.held_out[0]
    );
    for (name, v) in &r.renderers {
        s.push_str(&format!(
            "| {name} | {:.4} | {:.4} | {:.2} | {:.3} | {} | {} | {:.1} | {} | {} |\n",
            v.rmse_full,
            v.rmse_mouth,
            v.psnr,
            v.ssim,
            v.sharpness_mouth.map_or("–".into(), |s| format!("{s:.2}")),
            v.lip_aperture_error
                .map_or("–".into(), |e| format!("{e:.4}")),
            v.ms_per_frame,
            v.model_ms_per_frame
                .map_or("–".into(), |m| format!("{m:.1}")),
            v.frames
        ));
    }
    for (name, why) in &r.skipped {
        s.push_str(&format!("\n{name} not evaluated: {why}\n"));
    }
    s.push_str(&format!(
        "\nStrip (`{}`): frames {:?}; columns ground truth, then each renderer.\n",
        r.strip.display(),
        r.strip_frames
    ));
    s
}
