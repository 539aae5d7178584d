//! The two ONNX models (MediaPipe 0.10.21's short-range face detector and 468-point face
//! mesh, converted by `installer/face_models.sh`) and the ONNX Runtime they run on.
//!
//! ONNX Runtime is the process's one environment (`engine::onnx_runtime`); every
//! [`FaceModels::load`] shares it. Knows nothing about video or ROIs.

use std::path::PathBuf;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;

use super::FaceError;

pub const DETECTOR_FILE: &str = "face_detection_short_range.onnx";
pub const LANDMARK_FILE: &str = "face_landmark.onnx";
pub use crate::engine::data_dir::ORT_LIBRARY;

/// Where the models and the runtime library are.
#[derive(Debug, Clone, PartialEq)]
pub struct FacePaths {
    /// Folder holding [`DETECTOR_FILE`] and [`LANDMARK_FILE`].
    pub models: PathBuf,
    /// `libonnxruntime.so.1.32.0`.
    pub ort_dylib: PathBuf,
}

impl FacePaths {
    /// Where the data resolver ([`crate::engine::data_dir::Layout`]) says they are.
    pub fn locate() -> Self {
        let layout = crate::engine::data_dir::Layout::get();
        Self {
            models: layout.face_models.clone(),
            ort_dylib: layout.ort_dylib.clone(),
        }
    }
}

/// One ONNX model with a single float input of a fixed NHWC shape.
pub struct Model {
    path: PathBuf,
    session: Session,
    input_shape: [usize; 4],
    outputs: Vec<String>,
}

impl Model {
    fn load(
        env: &Environment,
        path: PathBuf,
        what: &'static str,
        input_shape: [usize; 4],
        outputs: &[&str],
        threads: usize,
    ) -> Result<Self, FaceError> {
        if !path.is_file() {
            return Err(FaceError::ModelMissing { path, what });
        }
        let load_err = |e: String| FaceError::ModelLoad {
            path: path.clone(),
            detail: e,
        };
        let session = Session::builder(env)
            .map_err(|e| load_err(e.to_string()))?
            .with_intra_threads(threads.max(1))
            .map_err(|e| load_err(e.to_string()))?
            .with_inter_threads(1)
            .map_err(|e| load_err(e.to_string()))?
            .commit_from_file(&path)
            .map_err(|e| load_err(e.to_string()))?;
        let got: Vec<String> = session
            .outputs()
            .iter()
            .map(|o| o.name().to_string())
            .collect();
        if session.inputs().len() != 1 || outputs.iter().any(|o| !got.iter().any(|g| g == o)) {
            return Err(FaceError::ModelShape {
                path,
                expected: format!("one input and outputs {outputs:?} ({what})"),
                got: format!("{} inputs and outputs {got:?}", session.inputs().len()),
            });
        }
        Ok(Self {
            path,
            session,
            input_shape,
            outputs: outputs.iter().map(|s| s.to_string()).collect(),
        })
    }

    /// Run on one NHWC input; returns each named output's values, in the order asked for at
    /// load time, each checked to hold `lens[i]` floats.
    pub fn run(&mut self, input: &[f32], lens: &[usize]) -> Result<Vec<Vec<f32>>, FaceError> {
        let infer = |detail: String| FaceError::Inference {
            path: self.path.clone(),
            detail,
        };
        let tensor = TensorRef::from_array_view((self.input_shape, input))
            .map_err(|e| infer(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![tensor])
            .map_err(|e| infer(e.to_string()))?;
        let mut result = Vec::with_capacity(self.outputs.len());
        for (name, &len) in self.outputs.iter().zip(lens) {
            let value = outputs
                .get(name)
                .ok_or_else(|| infer(format!("no output `{name}`")))?;
            let (_, data) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| infer(format!("output `{name}`: {e}")))?;
            if data.len() != len {
                return Err(infer(format!(
                    "output `{name}` has {} values, expected {len}",
                    data.len()
                )));
            }
            result.push(data.to_vec());
        }
        Ok(result)
    }
}

/// Both models, ready to run.
pub struct FaceModels {
    pub detector: Model,
    pub landmarks: Model,
}

impl FaceModels {
    /// Load the models from `paths`, initialising ONNX Runtime on first use. `threads` is
    /// ONNX Runtime's intra-op thread count per model (1 keeps a core free for decoding).
    pub fn load(paths: &FacePaths, threads: usize) -> Result<Self, FaceError> {
        let env = crate::engine::onnx_runtime::environment(&paths.ort_dylib)?;
        let detector = Model::load(
            &env,
            paths.models.join(DETECTOR_FILE),
            "face_detection_short_range.tflite",
            [1, 128, 128, 3],
            &["regressors", "classificators"],
            threads,
        )?;
        let landmarks = Model::load(
            &env,
            paths.models.join(LANDMARK_FILE),
            "face_landmark.tflite",
            [1, 192, 192, 3],
            &["conv2d_21", "conv2d_31"],
            threads,
        )?;
        Ok(Self {
            detector,
            landmarks,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_runtime_is_an_error_that_says_how_to_get_it() {
        let paths = FacePaths {
            models: PathBuf::from("/nonexistent/models/face"),
            ort_dylib: PathBuf::from("/nonexistent/libonnxruntime.so.1.32.0"),
        };
        let Err(err) = FaceModels::load(&paths, 1) else {
            panic!("loading from /nonexistent succeeded");
        };
        let msg = err.to_string();
        assert!(
            msg.contains("/nonexistent/libonnxruntime.so.1.32.0"),
            "{msg}"
        );
        assert!(msg.contains("make setup"), "{msg}");
    }
}
