//! The sidecar (`model.json`) that travels with a trained generator (`model.onnx`), as
//! specified in `model_training/CONTRACT.md`, and the checks that refuse a model that does
//! not fit this engine or this project — before a single frame is rendered with it.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::NeuralError;

pub const SIDECAR_FORMAT: &str = "retake-neural-renderer";
pub const SIDECAR_VERSION: u32 = 2;
/// Steps of history the engine feeds back (L of Eq. 6).
pub const HISTORY: usize = 2;
/// Input channels: `HISTORY + 1` composites, `HISTORY` previous outputs and the current
/// transfer image, RGB each.
pub const INPUT_CHANNELS: usize = 3 * (2 * HISTORY + 2);

/// What each group of three input channels holds, in order (the sidecar's `input_layout`).
pub const INPUT_LAYOUT: [&str; 6] = [
    "composite_t-2",
    "composite_t-1",
    "composite_t",
    "output_t-2",
    "output_t-1",
    "transfer_t",
];

/// What the training set the model learnt from was.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSetInfo {
    pub source_sha256: String,
    pub crop_size: u32,
    #[serde(default)]
    pub manifest_version: u32,
    #[serde(default)]
    pub frames_trained: u32,
    #[serde(default)]
    pub held_out_from: u32,
}

/// `model.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    pub format: String,
    pub version: u32,
    pub onnx: String,
    pub input_name: String,
    pub output_name: String,
    pub input_shape: Vec<i64>,
    pub output_shape: Vec<i64>,
    pub crop_size: u32,
    pub history: usize,
    #[serde(default)]
    pub input_layout: Vec<String>,
    pub color_range: [f32; 2],
    pub training_set: TrainingSetInfo,
    #[serde(default)]
    pub config_hash: String,
    #[serde(default)]
    pub preset: String,
    #[serde(default)]
    pub parameters: u64,
    #[serde(default)]
    pub steps: u64,
}

impl Sidecar {
    /// Read `path` (a `model.json`), checking everything that does not need the ONNX model.
    pub fn load(path: &Path) -> Result<Self, NeuralError> {
        let bad = |detail: String| NeuralError::Contract {
            path: path.to_path_buf(),
            // serde and the checks quote the offending value: megabytes in a damaged file.
            detail: crate::engine::project::bounded(&detail),
        };
        let text = std::fs::read_to_string(path).map_err(|e| NeuralError::Io {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let s: Sidecar = serde_json::from_str(&text)
            .map_err(|e| bad(format!("not a renderer sidecar ({e})")))?;
        if s.format != SIDECAR_FORMAT || s.version != SIDECAR_VERSION {
            return Err(bad(format!(
                "format `{}` version {}, expected `{SIDECAR_FORMAT}` version {SIDECAR_VERSION}",
                s.format, s.version
            )));
        }
        s.check_shapes().map_err(bad)?;
        Ok(s)
    }

    fn check_shapes(&self) -> Result<(), String> {
        let c = i64::from(self.crop_size);
        if self.history != HISTORY {
            return Err(format!(
                "history {} — this engine feeds back exactly {HISTORY} previous outputs",
                self.history
            ));
        }
        if self.crop_size < 16 || self.crop_size > 1024 {
            return Err(format!("crop size {} outside 16..=1024", self.crop_size));
        }
        if self.training_set.crop_size != self.crop_size {
            return Err(format!(
                "crop size {} but the training set it learnt from was cropped at {} — the model would see crops of another scale than it was trained on",
                self.crop_size, self.training_set.crop_size
            ));
        }
        let want_in = [1, INPUT_CHANNELS as i64, c, c];
        let want_out = [1, 3, c, c];
        if self.input_shape != want_in || self.output_shape != want_out {
            return Err(format!(
                "shapes {:?} → {:?}, expected {want_in:?} → {want_out:?} for crop size {}",
                self.input_shape, self.output_shape, self.crop_size
            ));
        }
        if self.input_layout != INPUT_LAYOUT {
            return Err(format!(
                "input layout {:?}, expected {INPUT_LAYOUT:?}",
                self.input_layout
            ));
        }
        if self.color_range != [-1.0, 1.0] {
            return Err(format!(
                "colour range {:?}, expected [-1, 1]",
                self.color_range
            ));
        }
        Ok(())
    }

    /// Refuse a model trained on another video than `source_sha256`.
    pub fn check_source(&self, path: &Path, source_sha256: &str) -> Result<(), NeuralError> {
        if !self
            .training_set
            .source_sha256
            .eq_ignore_ascii_case(source_sha256)
        {
            return Err(NeuralError::Contract {
                path: path.to_path_buf(),
                detail: format!(
                    "trained on another video (source SHA-256 {}…, this project's is {}…); train a renderer for this project with `retake train`",
                    short(&self.training_set.source_sha256),
                    short(source_sha256)
                ),
            });
        }
        Ok(())
    }

    /// Check the ONNX model's actual inputs and outputs (`(name, dims)` each) against this.
    pub fn check_model(
        &self,
        path: &Path,
        inputs: &[(String, Vec<i64>)],
        outputs: &[(String, Vec<i64>)],
    ) -> Result<(), NeuralError> {
        let bad = |detail: String| NeuralError::Contract {
            path: path.to_path_buf(),
            detail,
        };
        let one = |what: &str, got: &[(String, Vec<i64>)], name: &str, shape: &[i64]| {
            match got {
                [(n, dims)] if n == name && dims.as_slice() == shape => Ok(()),
                [(n, dims)] => Err(bad(format!(
                    "the ONNX model's {what} is `{n}` {dims:?}, the sidecar says `{name}` {shape:?} (crop size {}) — was it exported with another crop size?",
                    self.crop_size
                ))),
                _ => Err(bad(format!(
                    "the ONNX model has {} {what}s, expected one (`{name}`)",
                    got.len()
                ))),
            }
        };
        one("input", inputs, &self.input_name, &self.input_shape)?;
        one("output", outputs, &self.output_name, &self.output_shape)
    }

    /// The ONNX file beside the sidecar at `path`.
    pub fn onnx_path(&self, sidecar_path: &Path) -> PathBuf {
        sidecar_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.onnx)
    }
}

fn short(s: &str) -> &str {
    s.get(..12).unwrap_or(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sidecar(c: u32) -> Sidecar {
        let c64 = i64::from(c);
        Sidecar {
            format: SIDECAR_FORMAT.into(),
            version: SIDECAR_VERSION,
            onnx: "model.onnx".into(),
            input_name: "input".into(),
            output_name: "output".into(),
            input_shape: vec![1, 18, c64, c64],
            output_shape: vec![1, 3, c64, c64],
            crop_size: c,
            history: 2,
            input_layout: INPUT_LAYOUT.map(String::from).to_vec(),
            color_range: [-1.0, 1.0],
            training_set: TrainingSetInfo {
                source_sha256: "ab".repeat(32),
                crop_size: c,
                manifest_version: SIDECAR_VERSION,
                frames_trained: 10,
                held_out_from: 10,
            },
            config_hash: String::new(),
            preset: "tiny".into(),
            parameters: 1,
            steps: 1,
        }
    }

    #[test]
    fn a_consistent_sidecar_passes() {
        let s = sidecar(128);
        assert!(s.check_shapes().is_ok());
        let p = Path::new("model.json");
        let io = |c: i64, n: i64| vec![("x".to_string(), vec![1, n, c, c])];
        let inputs = vec![("input".to_string(), vec![1, 18, 128, 128])];
        let outputs = vec![("output".to_string(), vec![1, 3, 128, 128])];
        assert!(s.check_model(p, &inputs, &outputs).is_ok());
        assert!(
            s.check_model(p, &io(128, 18), &outputs).is_err(),
            "wrong name"
        );
        assert!(s.check_source(p, &"AB".repeat(32)).is_ok());
        assert!(s.check_source(p, &"cd".repeat(32)).is_err());
    }

    #[test]
    fn another_crop_size_is_refused() {
        let s = sidecar(128);
        let p = Path::new("model.json");
        let inputs = vec![("input".to_string(), vec![1, 18, 64, 64])];
        let outputs = vec![("output".to_string(), vec![1, 3, 64, 64])];
        let e = s.check_model(p, &inputs, &outputs).unwrap_err().to_string();
        assert!(e.contains("model.json") && e.contains("crop size"), "{e}");
        let mut t = sidecar(128);
        t.training_set.crop_size = 96;
        assert!(t.check_shapes().unwrap_err().contains("96"));
        let mut u = sidecar(128);
        u.input_shape = vec![1, 18, 64, 64];
        assert!(u.check_shapes().is_err());
        let mut v = sidecar(128);
        v.history = 3;
        assert!(v.check_shapes().is_err());
        let mut old = sidecar(128);
        old.input_layout.pop();
        assert!(old.check_shapes().unwrap_err().contains("input layout"));
    }
}
