//! The neural face renderer of sec. 3.5 at run time. The training set it learns from is
//! `engine::train::training_set` (it renders with `compose`, which uses this module, so it
//! lives above both); the crop both share is [`CropBox`].
//! * [`NeuralModel`] — the trained generator (`PROJECT/renderer/model.onnx` + `model.json`)
//!   through ONNX Runtime, checked against the contract and the project's source video.
//! * [`Recurrent`] — runs it over a region, feeding back its own last two outputs.
//! * [`NeuralStage`] — one frame: composite and transfer crops → generator → pasted back
//!   through the feathered mask (pixels outside the mask are never written).
//!
//! Training itself is Python (`model_training/`), started by `engine::train`.

mod contract;
mod crop;
mod mouth;
mod runner;

use std::path::{Path, PathBuf};

pub use contract::{
    Sidecar, TrainingSetInfo, HISTORY, INPUT_CHANNELS, INPUT_LAYOUT, SIDECAR_FORMAT,
};
pub use crop::{paste, sample, CropBox};
pub use mouth::mouth_mask;
pub use runner::{to_planar, to_rgb8, NeuralModel, Recurrent};

/// Folder of a project that holds its trained renderer.
pub const RENDERER_DIR: &str = "renderer";
/// The sidecar inside it.
pub const SIDECAR_FILE: &str = "model.json";

#[derive(Debug, thiserror::Error)]
pub enum NeuralError {
    #[error("{}: {detail}", path.display())]
    Io { path: PathBuf, detail: String },
    #[error("{}: this renderer does not fit: {detail}", path.display())]
    Contract { path: PathBuf, detail: String },
    #[error(
        "{}: no trained neural renderer (renderer/{SIDECAR_FILE}); train one with `retake train {}` or use --renderer transfer",
        dir.display(), dir.display()
    )]
    NotTrained { dir: PathBuf },
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    #[error("{}: inference failed: {detail}", path.display())]
    Inference { path: PathBuf, detail: String },
}

/// `PROJECT/renderer/model.json`.
pub fn sidecar_path(project_dir: &Path) -> PathBuf {
    project_dir.join(RENDERER_DIR).join(SIDECAR_FILE)
}

/// Whether the project has a trained renderer (not yet checked against the contract).
pub fn has_trained_model(project_dir: &Path) -> bool {
    sidecar_path(project_dir).is_file()
}

/// Load the project's trained renderer, checked against its source video.
pub fn load_for_project(
    project_dir: &Path,
    source_sha256: &str,
) -> Result<NeuralModel, NeuralError> {
    let path = sidecar_path(project_dir);
    if !path.is_file() {
        return Err(NeuralError::NotTrained {
            dir: project_dir.to_path_buf(),
        });
    }
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    NeuralModel::load(&path, source_sha256, threads)
}

/// One frame's full-size images for the neural step (RGBA8 except `mask`, one byte per pixel).
pub struct NeuralInputs<'a> {
    /// r_t: the shaded face model inside the mask (the `composite` renderer's frame).
    pub composite: &'a [u8],
    /// x_t: the donor's real lower face on the same geometry (the `transfer` renderer's frame).
    pub transfer: &'a [u8],
    pub background: &'a [u8],
    pub mask: &'a [u8],
}

/// The neural step of one frame, with its recurrent state.
pub struct NeuralStage {
    pub model: NeuralModel,
    state: Recurrent,
    output: Vec<u8>,
    /// Masked pixels that fell outside the crop (kept as the composite), over all frames.
    pub outside_crop: usize,
    /// Seconds spent in the generator (ONNX Runtime) and how many steps ran.
    pub infer_s: f64,
    pub steps: u64,
}

impl NeuralStage {
    pub fn new(model: NeuralModel) -> Self {
        Self {
            model,
            state: Recurrent::default(),
            output: Vec::new(),
            outside_crop: 0,
            infer_s: 0.0,
            steps: 0,
        }
    }

    /// Start a new region: no history.
    pub fn reset(&mut self) {
        self.state.reset();
    }

    /// The neural frame for one set of inputs (RGBA, `w × h`, the background outside the
    /// mask): composite and transfer image are cropped by `crop`, run through the generator,
    /// and the output is pasted over the background through the mask.
    pub fn render(
        &mut self,
        inputs: &NeuralInputs<'_>,
        w: u32,
        h: u32,
        crop: &CropBox,
    ) -> Result<&[u8], NeuralError> {
        let c = self.model.crop_size();
        let composite = sample(inputs.composite, w, h, 4, 3, crop, c);
        let transfer = sample(inputs.transfer, w, h, 4, 3, crop, c);
        let t0 = std::time::Instant::now();
        let out = self.state.step(&mut self.model, &composite, &transfer)?;
        self.infer_s += t0.elapsed().as_secs_f64();
        self.steps += 1;
        self.output.clear();
        self.output.extend_from_slice(inputs.composite);
        self.outside_crop += paste(
            &mut self.output,
            inputs.background,
            inputs.mask,
            w,
            h,
            &out,
            crop,
            c,
        );
        Ok(&self.output)
    }
}
