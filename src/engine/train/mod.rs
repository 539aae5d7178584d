//! `retake train` and the editor's "Train renderer": the project's training set exported by
//! [`training_set`], the Python trainer (`model_training/`, in its own venv
//! made by `installer/train_venv.sh`) run as a child process whose JSON progress lines
//! (`model_training/CONTRACT.md` §3) drive the job's progress, and the exported model
//! checked against the contract before it is installed as `PROJECT/renderer/model.json`.
//! With `nproc > 1` the trainer runs as that many data-parallel processes (PyTorch DDP)
//! under `python -m torch.distributed.run`; only rank 0 prints progress.
//! Cancelling kills the trainer; its checkpoint stays, so `resume` continues.

pub mod training_set;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde::Serialize;

use crate::engine::job::JobContext;
use crate::engine::neural::{self, NeuralError, RENDERER_DIR, SIDECAR_FILE};
use crate::engine::project::{Project, ProjectError};
use training_set::{
    export_training_set, TrainingSetError, TrainingSetOptions, MANIFEST_FILE, MANIFEST_VERSION,
};

/// Most trainer processes `--nproc` accepts.
pub const MAX_NPROC: u32 = 64;

/// Presets of `model_training` (its `config.py`) and the crop size each trains at.
pub const PRESETS: [(&str, u32); 3] = [("cpu-small", 128), ("gpu-full", 256), ("tiny", 32)];

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Project(#[from] ProjectError),
    #[error(transparent)]
    TrainingSet(#[from] TrainingSetError),
    #[error(transparent)]
    Neural(#[from] NeuralError),
    #[error(
        "{}: the training environment is missing; make it with `retake train --setup` (PyTorch from PyPI, several GB), or set RETAKE_TRAIN_PYTHON to a Python with model_training installed",
        python.display()
    )]
    NoPython { python: PathBuf },
    #[error("unknown preset `{0}`: expected cpu-small, gpu-full or tiny")]
    UnknownPreset(String),
    #[error("--nproc {0}: expected 1 to {MAX_NPROC} trainer processes")]
    BadNproc(u32),
    #[error("training failed: {detail} (log: {})", log.display())]
    Failed { detail: String, log: PathBuf },
    #[error("{}: {detail}", path.display())]
    Io { path: PathBuf, detail: String },
    #[error("training cancelled (checkpoint kept; `--resume` continues)")]
    Cancelled,
}

/// What to train.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub preset: String,
    /// Wall-clock budget (the trainer stops and exports when it is spent).
    pub minutes: Option<f64>,
    /// Or a number of steps.
    pub steps: Option<u64>,
    /// Continue from the run's checkpoint.
    pub resume: bool,
    /// Source frames for the training set (default: all; the held-out tail stays out).
    pub frames: Option<std::ops::Range<u32>>,
    /// Device for the trainer: auto, cpu or cuda.
    pub device: String,
    /// Trainer processes (1..=[`MAX_NPROC`]); more than 1 runs DDP through torchrun, the
    /// preset's batch split over them (one GPU each with cuda, gloo on CPU).
    pub nproc: u32,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            preset: "cpu-small".into(),
            minutes: Some(15.0),
            steps: None,
            resume: false,
            frames: None,
            device: "auto".into(),
            nproc: 1,
        }
    }
}

/// What training produced.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    pub sidecar: PathBuf,
    pub preset: String,
    pub steps: u64,
    pub parameters: u64,
    pub train_frames: u32,
    pub seconds: f64,
    /// The last validation line of the trainer, if any.
    pub validation: Option<serde_json::Value>,
}

/// The Python that runs `model_training`: `RETAKE_TRAIN_PYTHON`, else the venv's at
/// `RETAKE_TRAIN_VENV`, else `$XDG_CACHE_HOME/retake/train-venv` (`~/.cache/…`).
pub fn trainer_python() -> PathBuf {
    if let Some(p) = std::env::var_os("RETAKE_TRAIN_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = std::env::var_os("RETAKE_TRAIN_VENV")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
                .map(|c| c.join("retake/train-venv"))
        })
        .unwrap_or_else(|| PathBuf::from(".cache/retake/train-venv"));
    venv.join("bin/python")
}

/// The trainer's sources (`model_training/src`, holding `retake_train`), put first on the
/// child's `PYTHONPATH` so the trainer is the one of this build even when the shared venv was
/// last set up from another checkout; where the data resolver says `model_training/` is.
pub fn trainer_source() -> Option<PathBuf> {
    let dir = &crate::engine::data_dir::Layout::get().model_training;
    dir.join("src/retake_train/__init__.py")
        .is_file()
        .then(|| dir.join("src"))
}

/// `retake train --setup`: make (or bring up to date) the training venv at
/// [`trainer_python`]'s place with the shipped `installer/train_venv.sh` (PyTorch from PyPI:
/// several GB, minutes). Its messages go to this process's stderr.
pub fn setup_training_env() -> Result<PathBuf, TrainError> {
    let script = &crate::engine::data_dir::Layout::get().train_venv_script;
    if !script.is_file() {
        return Err(TrainError::Io {
            path: script.clone(),
            detail: format!(
                "the training set-up script is missing; {}",
                crate::engine::data_dir::Layout::get().remedy()
            ),
        });
    }
    let status = Command::new("bash")
        .arg(script)
        .stdout(Stdio::null())
        .status()
        .map_err(|e| io(script, e))?;
    if !status.success() {
        return Err(TrainError::Io {
            path: script.clone(),
            detail: format!(
                "making the training environment failed ({status}; its messages are above)"
            ),
        });
    }
    Ok(trainer_python())
}

/// Installs a trained model into `renderer`: its ONNX under a name made from its content
/// (`model-<sha256 prefix>.onnx`), then the sidecar naming it, written atomically last. The
/// sidecar is the one commit point: until it is replaced, the installed model (sidecar and
/// the ONNX it names) is the previous one, whole, whenever the process is stopped. ONNX files
/// no sidecar names any more are removed afterwards.
fn install(renderer: &Path, onnx_src: &Path, sidecar_src: &Path) -> Result<PathBuf, TrainError> {
    use sha2::{Digest, Sha256};
    let onnx = std::fs::read(onnx_src).map_err(|e| io(onnx_src, e))?;
    let digest = Sha256::digest(&onnx);
    let hex: String = digest[..6].iter().map(|b| format!("{b:02x}")).collect();
    let onnx_name = format!("model-{hex}.onnx");
    let onnx_dst = renderer.join(&onnx_name);
    crate::engine::atomic::write_atomic(&onnx_dst, &onnx).map_err(|e| io(&onnx_dst, e))?;
    let text = std::fs::read_to_string(sidecar_src).map_err(|e| io(sidecar_src, e))?;
    let mut sidecar: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| io(sidecar_src, e))?;
    sidecar["onnx"] = serde_json::Value::String(onnx_name.clone());
    let bytes = serde_json::to_vec_pretty(&sidecar).map_err(|e| io(sidecar_src, e))?;
    let sidecar_dst = renderer.join(SIDECAR_FILE);
    crate::engine::atomic::write_atomic(&sidecar_dst, &bytes).map_err(|e| io(&sidecar_dst, e))?;
    if let Ok(entries) = std::fs::read_dir(renderer) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let stale = name != onnx_name && name.starts_with("model") && name.ends_with(".onnx");
            if stale {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    Ok(sidecar_dst)
}

/// Crop size of a preset.
pub fn preset_crop(preset: &str) -> Result<u32, TrainError> {
    PRESETS
        .iter()
        .find(|(p, _)| *p == preset)
        .map(|&(_, c)| c)
        .ok_or_else(|| TrainError::UnknownPreset(preset.to_string()))
}

fn io(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// Whether the training set at `dir` was made for this source and crop by this version of
/// the exporter (then it is reused).
fn set_is_current(dir: &Path, sha256: &str, crop: u32) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join(MANIFEST_FILE)) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    v["source_sha256"].as_str() == Some(sha256)
        && v["crop_size"].as_u64() == Some(u64::from(crop))
        && v["version"].as_u64() == Some(u64::from(MANIFEST_VERSION))
}

/// Train the project's neural renderer and install it.
pub fn train(
    project_dir: &Path,
    opts: &TrainOptions,
    ctx: &JobContext,
) -> Result<TrainSummary, TrainError> {
    let t0 = std::time::Instant::now();
    let crop = preset_crop(&opts.preset)?;
    if !(1..=MAX_NPROC).contains(&opts.nproc) {
        return Err(TrainError::BadNproc(opts.nproc));
    }
    let python = trainer_python();
    if !python.is_file() {
        return Err(TrainError::NoPython { python });
    }
    let project = Project::open(project_dir)?;
    let sha = project.meta.source.sha256.clone();
    let renderer = project_dir.join(RENDERER_DIR);
    // One folder per crop and frame range, so a set is only reused for the same request.
    let set_dir = renderer.join(match &opts.frames {
        Some(r) => format!("training-set-{crop}-{}-{}", r.start, r.end),
        None => format!("training-set-{crop}"),
    });
    let set_ctx = ctx.sub(0.0, 0.1);
    let train_frames = if set_is_current(&set_dir, &sha, crop) {
        ctx.report(0.1, "training set up to date");
        None
    } else {
        let set_opts = TrainingSetOptions {
            frames: opts.frames.clone(),
            crop_size: crop,
            ..Default::default()
        };
        Some(export_training_set(project_dir, &set_dir, &set_opts, &set_ctx)?.train_frames)
    };
    ctx.check_cancelled().map_err(|_| TrainError::Cancelled)?;
    let run_dir = renderer.join(format!("run-{}", opts.preset));
    std::fs::create_dir_all(&run_dir).map_err(|e| io(&run_dir, e))?;
    let log = run_dir.join("train.log");
    let log_file = std::fs::File::create(&log).map_err(|e| io(&log, e))?;
    let mut cmd = Command::new(&python);
    if let Some(src) = trainer_source() {
        let mut paths = vec![src];
        if let Some(old) = std::env::var_os("PYTHONPATH") {
            paths.extend(std::env::split_paths(&old));
        }
        if let Ok(joined) = std::env::join_paths(paths) {
            cmd.env("PYTHONPATH", joined);
        }
    }
    if opts.nproc > 1 {
        let n = opts.nproc.to_string();
        cmd.args([
            "-m",
            "torch.distributed.run",
            "--standalone",
            "--nproc_per_node",
            &n,
        ]);
    }
    cmd.args(["-m", "retake_train", "train", "--data"])
        .arg(&set_dir)
        .arg("--out")
        .arg(&run_dir)
        .args(["--preset", &opts.preset, "--device", &opts.device]);
    if let Some(m) = opts.minutes {
        cmd.args(["--minutes", &format!("{m}")]);
    }
    if let Some(s) = opts.steps {
        cmd.args(["--steps", &s.to_string()]);
    }
    if opts.resume {
        cmd.arg("--resume");
    }
    // The trainer stops by itself if this process dies (model_training's engine_watch).
    cmd.env("RETAKE_ENGINE_PID", std::process::id().to_string());
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::from(log_file))
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| io(&python, e))?;
    let stdout = child
        .stdout
        .take()
        .ok_or_else(|| io(&python, "no stdout"))?;
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut done: Option<serde_json::Value> = None;
    let mut error: Option<String> = None;
    let mut validation = None;
    let mut start = None;
    let train_ctx = ctx.sub(0.1, 0.97);
    loop {
        if ctx.cancel_token().is_cancelled() {
            let _ = child.kill();
            let _ = child.wait();
            return Err(TrainError::Cancelled);
        }
        match rx.recv_timeout(std::time::Duration::from_millis(200)) {
            Ok(line) => {
                let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
                    continue;
                };
                match v["event"].as_str() {
                    Some("step") => {
                        let p = v["progress"].as_f64().unwrap_or(0.0) as f32;
                        let msg = format!(
                            "training: step {}, L1 {:.3}",
                            v["step"].as_u64().unwrap_or(0),
                            v["loss_l1"].as_f64().unwrap_or(f64::NAN)
                        );
                        train_ctx.report(p.clamp(0.0, 1.0), &msg);
                    }
                    Some("validation") => validation = Some(v),
                    Some("start") => start = Some(v),
                    Some("done") => done = Some(v),
                    Some("error") => error = v["message"].as_str().map(str::to_string),
                    _ => {}
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    let _ = reader.join();
    let status = child.wait().map_err(|e| io(&python, e))?;
    let Some(done) = done.filter(|_| status.success()) else {
        let detail = error.unwrap_or_else(|| {
            let tail = std::fs::read_to_string(&log).unwrap_or_default();
            let last = tail
                .lines()
                .rev()
                .find(|l| l.chars().any(char::is_alphanumeric)) // not torchrun's ====
                .unwrap_or("");
            format!("the trainer exited with {status}: {last}")
        });
        return Err(TrainError::Failed { detail, log });
    };
    ctx.report(0.97, "checking the model");
    let sidecar_src = done["sidecar"]
        .as_str()
        .map(PathBuf::from)
        .unwrap_or_else(|| run_dir.join(SIDECAR_FILE));
    let model = neural::NeuralModel::load(&sidecar_src, &sha, 1)?;
    let steps = model.sidecar().steps;
    let parameters = model.sidecar().parameters;
    let onnx_src = model.sidecar().onnx_path(&sidecar_src);
    drop(model);
    let sidecar_dst = install(&renderer, &onnx_src, &sidecar_src)?;
    ctx.report(1.0, "done");
    let train_frames = train_frames
        .or_else(|| {
            start
                .as_ref()
                .and_then(|s| s["frames"].as_u64())
                .map(|n| n as u32)
        })
        .unwrap_or(0);
    Ok(TrainSummary {
        sidecar: sidecar_dst,
        preset: opts.preset.clone(),
        steps,
        parameters,
        train_frames,
        seconds: t0.elapsed().as_secs_f64(),
        validation,
    })
}
