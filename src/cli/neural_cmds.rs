//! `retake export-training-set`, `retake train` and `retake eval` (also `--leave-one-out`):
//! thin wrappers over `engine::neural`, `engine::train` and `engine::eval`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use retake::engine::eval::{evaluate, leave_one_out, EvalOptions, LeaveOneOutOptions};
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
            "{name:>9}: RMSE full {:.4}, mouth {:.4}; PSNR {:.2} dB; SSIM mouth {:.3}; sharpness mouth {} (real 1); lip aperture error {}; {:.1} ms/frame ({} frames)",
            s.rmse_full,
            s.rmse_mouth,
            s.psnr,
            s.ssim,
            s.sharpness_mouth.map_or("–".into(), |v| format!("{v:.2}")),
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

/// A prior fitted on `projects` (none of them of `not`'s video), its size printed.
fn fit_prior(
    projects: &[PathBuf],
    not: Option<&retake::engine::project::Project>,
) -> Result<retake::engine::blend::MouthPrior> {
    use retake::engine::project::Project;
    let others = projects
        .iter()
        .map(|o| {
            let other = Project::open(o)?;
            if let Some(p) = not {
                anyhow::ensure!(
                    other.meta.source.sha256 != p.meta.source.sha256,
                    "--prior-from {}: that project is of the same video as {} (the prior must be other footage)",
                    o.display(),
                    p.dir().display()
                );
            }
            Ok(other)
        })
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&Project> = others.iter().collect();
    let prior = retake::engine::blend::MouthPrior::from_projects(&refs)?;
    eprintln!(
        "mouth prior: {} frames of {} recordings, ridge penalty {}",
        prior.frames,
        prior.sources.len(),
        prior.lambda()
    );
    Ok(prior)
}

/// `retake mouth-prior PROJECT... (-o FILE | --install)`.
/// Without `out`, `--install` was given (the parser requires one of them).
pub fn mouth_prior_cmd(projects: &[PathBuf], out: Option<&Path>) -> Result<()> {
    let dest = match out {
        Some(o) => o.to_path_buf(),
        None => retake::engine::blend::installed_mouth_prior().ok_or_else(|| {
            anyhow::anyhow!(
                "--install: neither XDG_DATA_HOME nor HOME is set, so there is no data folder; give -o FILE"
            )
        })?,
    };
    let prior = fit_prior(projects, None)?;
    if let Some(dir) = dest.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", dir.display()))?;
    }
    prior.save(&dest)?;
    outln!("wrote {}", dest.display());
    Ok(())
}

/// `retake eval PROJECT --leave-one-out [--fraction F]`: a table of the sentences, then the
/// frame-weighted totals (or the report as JSON).
pub fn leave_one_out_cmd(
    project: &Path,
    fraction: f64,
    prior_from: &[PathBuf],
    prior_file: Option<&Path>,
    json: bool,
) -> Result<()> {
    use retake::engine::blend::MouthPrior;
    use retake::engine::project::Project;
    anyhow::ensure!(
        fraction > 0.0 && fraction <= 1.0,
        "--fraction {fraction}: expected a fraction of the footage in (0, 1]"
    );
    let p = Project::open(project)?;
    let prior = match prior_file {
        Some(f) => Some(MouthPrior::load(f)?),
        None if prior_from.is_empty() => None,
        None => Some(fit_prior(prior_from, Some(&p))?),
    };
    if let Some(prior) = &prior {
        anyhow::ensure!(
            !prior.source_sha256.contains(&p.meta.source.sha256),
            "the mouth prior was fitted on {}, the video of {} itself (the prior must be other footage)",
            p.source_path().display(),
            project.display()
        );
    }
    let mouth_prior = prior.map(std::sync::Arc::new);
    let opts = LeaveOneOutOptions {
        fraction,
        mouth_prior,
        ..LeaveOneOutOptions::default()
    };
    let r = leave_one_out(&p, &opts, &stderr_context("eval"))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "leave-one-out, corpus {:.0} % of the footage (before {:.2} s)",
        100.0 * r.fraction,
        r.corpus_end_s
    );
    outln!(
        "{:>7} {:>7} {:>7} {:>6}  {:>15}  sentence",
        "r",
        "mae",
        "spread",
        "frames",
        "source s"
    );
    let short = |t: &str| {
        let mut c: String = t.chars().take(48).collect();
        if c.len() < t.len() {
            c.push('…');
        }
        c
    };
    for s in &r.sentences {
        outln!(
            "{:>7.3} {:>7.4} {:>7.3} {:>6}  {:>6.2}–{:<8.2} {}",
            s.r,
            s.mae,
            s.spread,
            s.frames,
            s.start_s,
            s.end_s,
            short(&s.text)
        );
    }
    outln!(
        "{:>7.3} {:>7.4} {:>7} {:>6}  frame-weighted over {} sentences (median r {:.3}; mean real opening {:.4})",
        r.r,
        r.mae,
        "",
        r.frames,
        r.sentences.len(),
        r.median_r,
        r.mean_opening
    );
    match (r.seam_ratio, r.seam_p99) {
        (Some(ratio), Some(seam)) => outln!(
            "seam smoothness: p99 |Δδ| at seams {seam:.4} ({} steps) / within the footage {:.4} ({} steps) = {ratio:.3}",
            r.seam_steps,
            r.within_p99,
            r.within_steps
        ),
        _ => outln!("seam smoothness: the plans have no seams"),
    }
    for s in &r.skipped {
        outln!("not scored: \"{}\": {}", short(&s.text), s.reason);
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
