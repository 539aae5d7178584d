//! Running the trained generator with ONNX Runtime (loaded dynamically, the process's one
//! environment), recurrently: each step sees the last `HISTORY + 1` composites, its own
//! last `HISTORY` outputs (zeros for steps before the start of a region — Eq. 6) and the
//! current transfer image — the same inputs as in training.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::TensorRef;

use super::contract::{Sidecar, HISTORY, INPUT_CHANNELS};
use super::NeuralError;
use crate::engine::onnx_runtime;

/// A loaded, checked generator.
pub struct NeuralModel {
    sidecar_path: PathBuf,
    sidecar: Sidecar,
    session: Session,
}

fn dims(outlets: &[ort::value::Outlet]) -> Vec<(String, Vec<i64>)> {
    outlets
        .iter()
        .map(|o| {
            let shape = o
                .dtype()
                .tensor_shape()
                .map(|s| s.to_vec())
                .unwrap_or_default();
            (o.name().to_string(), shape)
        })
        .collect()
}

impl NeuralModel {
    /// Load `sidecar_path` (`model.json`) and the ONNX model it names, refusing one that
    /// breaks the contract or was trained on a video other than `source_sha256`.
    pub fn load(
        sidecar_path: &Path,
        source_sha256: &str,
        threads: usize,
    ) -> Result<Self, NeuralError> {
        let sidecar = Sidecar::load(sidecar_path)?;
        sidecar.check_source(sidecar_path, source_sha256)?;
        let onnx = sidecar.onnx_path(sidecar_path);
        if !onnx.is_file() {
            return Err(NeuralError::Io {
                path: onnx,
                detail: "the ONNX model named by model.json is missing".into(),
            });
        }
        let env = onnx_runtime::environment(&onnx_runtime::library())
            .map_err(|e| NeuralError::Runtime(e.to_string()))?;
        let load_err = |e: String| NeuralError::Io {
            path: onnx.clone(),
            detail: format!("ONNX Runtime cannot load it: {e}"),
        };
        let session = Session::builder(&env)
            .map_err(|e| load_err(e.to_string()))?
            .with_intra_threads(threads.max(1))
            .map_err(|e| load_err(e.to_string()))?
            .with_inter_threads(1)
            .map_err(|e| load_err(e.to_string()))?
            // Spinning worker threads halve the speed when the cores are shared (decoding,
            // the GPU emulation, the UI): measured 21 → 11 ms per 128² frame under load.
            .with_intra_op_spinning(false)
            .map_err(|e| load_err(e.to_string()))?
            .commit_from_file(&onnx)
            .map_err(|e| load_err(e.to_string()))?;
        sidecar.check_model(
            sidecar_path,
            &dims(session.inputs()),
            &dims(session.outputs()),
        )?;
        Ok(Self {
            sidecar_path: sidecar_path.to_path_buf(),
            sidecar,
            session,
        })
    }

    pub fn sidecar(&self) -> &Sidecar {
        &self.sidecar
    }

    pub fn crop_size(&self) -> u32 {
        self.sidecar.crop_size
    }

    /// One forward pass: `[1, 18, C, C]` in, `[1, 3, C, C]` out, values in [-1, 1].
    pub fn run(&mut self, input: &[f32]) -> Result<Vec<f32>, NeuralError> {
        let c = self.crop_size() as usize;
        let infer = |detail: String| NeuralError::Inference {
            path: self.sidecar_path.clone(),
            detail,
        };
        let tensor = TensorRef::from_array_view(([1usize, INPUT_CHANNELS, c, c], input))
            .map_err(|e| infer(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![tensor])
            .map_err(|e| infer(e.to_string()))?;
        let name = self.sidecar.output_name.clone();
        let value = outputs
            .get(&name)
            .ok_or_else(|| infer(format!("no output `{name}`")))?;
        let (_, data) = value
            .try_extract_tensor::<f32>()
            .map_err(|e| infer(e.to_string()))?;
        if data.len() != 3 * c * c {
            return Err(infer(format!(
                "output has {} values, expected {}",
                data.len(),
                3 * c * c
            )));
        }
        Ok(data.to_vec())
    }
}

/// RGB8 interleaved → planar CHW in [-1, 1].
pub fn to_planar(rgb: &[u8], c: usize) -> Vec<f32> {
    let n = c * c;
    let mut out = vec![0.0; 3 * n];
    for (i, px) in rgb.chunks_exact(3).take(n).enumerate() {
        for k in 0..3 {
            out[k * n + i] = f32::from(px[k]) / 127.5 - 1.0;
        }
    }
    out
}

/// Planar CHW in [-1, 1] → RGB8 interleaved.
pub fn to_rgb8(planar: &[f32], c: usize) -> Vec<u8> {
    let n = c * c;
    let mut out = Vec::with_capacity(3 * n);
    for i in 0..n {
        for k in 0..3 {
            let v = (planar[k * n + i] + 1.0) * 127.5;
            out.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    out
}

/// The recurrent state over one contiguous run of frames.
#[derive(Debug, Default)]
pub struct Recurrent {
    composites: VecDeque<Vec<f32>>,
    outputs: VecDeque<Vec<f32>>,
}

impl Recurrent {
    /// Forget the history (a new region, or a frame that could not be rendered).
    pub fn reset(&mut self) {
        self.composites.clear();
        self.outputs.clear();
    }

    /// The generator input for composite `current` and transfer image `transfer` (planar):
    /// slots aligned to the current step, zeros where there is no history yet.
    pub fn input(&self, current: &[f32], transfer: &[f32]) -> Vec<f32> {
        let plane = current.len();
        let mut input = vec![0.0; plane * (2 * HISTORY + 2)];
        let past = self.composites.len().min(HISTORY);
        for (k, r) in self.composites.iter().rev().take(past).enumerate() {
            let slot = HISTORY - 1 - k;
            input[slot * plane..(slot + 1) * plane].copy_from_slice(r);
        }
        input[HISTORY * plane..(HISTORY + 1) * plane].copy_from_slice(current);
        for (k, o) in self.outputs.iter().rev().take(HISTORY).enumerate() {
            let slot = HISTORY + 1 + (HISTORY - 1 - k);
            input[slot * plane..(slot + 1) * plane].copy_from_slice(o);
        }
        let x = 2 * HISTORY + 1;
        input[x * plane..(x + 1) * plane].copy_from_slice(transfer);
        input
    }

    /// Run one step on the composite and transfer crops (RGB8, `c × c`); the output crop,
    /// RGB8.
    pub fn step(
        &mut self,
        model: &mut NeuralModel,
        composite_rgb: &[u8],
        transfer_rgb: &[u8],
    ) -> Result<Vec<u8>, NeuralError> {
        let c = model.crop_size() as usize;
        let current = to_planar(composite_rgb, c);
        let input = self.input(&current, &to_planar(transfer_rgb, c));
        let out = model.run(&input)?;
        let rgb = to_rgb8(&out, c);
        self.composites.push_back(current);
        self.outputs.push_back(out);
        while self.composites.len() > HISTORY {
            self.composites.pop_front();
        }
        while self.outputs.len() > HISTORY {
            self.outputs.pop_front();
        }
        Ok(rgb)
    }

    /// Record a step whose output was computed elsewhere (tests).
    #[cfg(test)]
    fn push(&mut self, composite: Vec<f32>, output: Vec<f32>) {
        self.composites.push_back(composite);
        self.outputs.push_back(output);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_slots_follow_eq6_with_zeros_before_the_start() {
        let plane = 3 * 2 * 2;
        let mut r = Recurrent::default();
        let cur = |v: f32| vec![v; plane];
        let x = cur(0.9);
        let first = r.input(&cur(0.5), &x);
        // Only r_t (slot 2) and the transfer image x_t (slot 5) are set at the first step.
        for slot in 0..6 {
            let want = match slot {
                2 => 0.5,
                5 => 0.9,
                _ => 0.0,
            };
            assert!(first[slot * plane..(slot + 1) * plane]
                .iter()
                .all(|&v| v == want));
        }
        r.push(cur(0.5), cur(-0.1));
        let second = r.input(&cur(0.6), &x);
        let at = |v: &[f32], s: usize| v[s * plane];
        assert_eq!(
            [at(&second, 0), at(&second, 1), at(&second, 2)],
            [0.0, 0.5, 0.6]
        );
        assert_eq!([at(&second, 3), at(&second, 4)], [0.0, -0.1]);
        r.push(cur(0.6), cur(-0.2));
        r.push(cur(0.7), cur(-0.3));
        let later = r.input(&cur(0.8), &cur(0.25));
        // History is capped at two; the oldest step fell out.
        assert_eq!(
            [at(&later, 0), at(&later, 1), at(&later, 2)],
            [0.6, 0.7, 0.8]
        );
        assert_eq!([at(&later, 3), at(&later, 4)], [-0.2, -0.3]);
        assert_eq!(at(&later, 5), 0.25);
        assert_eq!(later.len(), 6 * plane);
        r.reset();
        assert!(r.input(&cur(0.1), &x)[..2 * plane]
            .iter()
            .all(|&v| v == 0.0));
    }

    #[test]
    fn colour_conversion_round_trips() {
        let rgb: Vec<u8> = (0..12).map(|i| (i * 20) as u8).collect();
        let planar = to_planar(&rgb, 2);
        assert_eq!(planar[0], -1.0);
        assert_eq!(to_rgb8(&planar, 2), rgb);
    }
}
