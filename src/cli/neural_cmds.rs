//! `retake export-training-set`, `retake train` and `retake eval`: thin wrappers over
//! `engine::neural`, `engine::train` and `engine::eval`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use retake::engine::eval::{evaluate, EvalOptions};
use retake::engine::train::training_set::{export_training_set, TrainingSetOptions};
use retake::engine::train::{train, TrainOptions};

use super::export_cmds::parse_range;
use super::progress::stderr_context;

pub fn export_training_set_cmd(
    project: &Path,
    dir: &Path,
    frames: Option<&str>,
    crop: u32,
    held_out: f64,
    json: bool,
) -> Result<()> {
    anyhow::ensure!(
        (0.0..1.0).contains(&held_out),
        "--held-out {held_out}: expected a fraction in [0, 1)"
    );
    let opts = TrainingSetOptions {
        frames: frames.map(parse_range).transpose()?,
        crop_size: crop,
        held_out,
    };
    let s = export_training_set(project, dir, &opts, &stderr_context("export-training-set"))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        eprintln!(
            "export-training-set: wrote {} ({} training frames, {} held out from frame {}, {} without a face left out; crop {}²)",
            s.manifest.display(),
            s.train_frames,
            s.held_out_frames,
            s.held_out_from,
            s.skipped_frames,
            s.crop_size
        );
    }
    Ok(())
}

pub struct TrainArgs {
    pub project: PathBuf,
    pub preset: String,
    pub minutes: Option<f64>,
    pub steps: Option<u64>,
    pub resume: bool,
    pub frames: Option<String>,
    pub device: String,
    pub nproc: u32,
    pub json: bool,
}

pub fn train_cmd(a: TrainArgs) -> Result<()> {
    let opts = TrainOptions {
        preset: a.preset,
        minutes: match (a.minutes, a.steps) {
            (None, None) => Some(15.0),
            (m, _) => m,
        },
        steps: a.steps,
        resume: a.resume,
        frames: a.frames.as_deref().map(parse_range).transpose()?,
        device: a.device,
        nproc: a.nproc,
    };
    let s = train(&a.project, &opts, &stderr_context("train"))?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        eprintln!(
            "train: installed {} ({} preset, {} parameters, {} steps on {} frames, {:.0} s)",
            s.sidecar.display(),
            s.preset,
            s.parameters,
            s.steps,
            s.train_frames,
            s.seconds
        );
    }
    Ok(())
}

pub fn eval_cmd(
    project: &Path,
    out: Option<PathBuf>,
    max_frames: Option<u32>,
    json: bool,
) -> Result<()> {
    let out = out.unwrap_or_else(|| project.join("cache/eval"));
    let mut opts = EvalOptions::new(out);
    opts.max_frames = max_frames;
    let r = evaluate(project, &opts, &stderr_context("eval"))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "held-out frames {}..{}; strip {}",
        r.held_out[0],
        r.held_out[1],
        r.strip.display()
    );
    for (name, s) in &r.renderers {
        outln!(
            "{name:>9}: RMSE full {:.4}, mouth {:.4}; PSNR {:.2} dB; SSIM mouth {:.3}; lip aperture error {}; {:.1} ms/frame ({} frames)",
            s.rmse_full,
            s.rmse_mouth,
            s.psnr,
            s.ssim,
            s.lip_aperture_error.map_or("–".into(), |e| format!("{e:.4}")),
            s.ms_per_frame,
            s.frames
        );
    }
    for (name, why) in &r.skipped {
        outln!("{name:>9}: not evaluated: {why}");
    }
    Ok(())
}

pub fn train_setup_cmd() -> Result<()> {
    let python = retake::engine::train::setup_training_env()?;
    eprintln!(
        "train: the training environment is ready ({})",
        python.display()
    );
    Ok(())
}
