//! The numeric building blocks of the Whisper network on the CPU: linear layers (a
//! row-parallel GEMM through ndarray/matrixmultiply, or a matrix-vector product for one
//! row), layer norm, exact GELU and softmax. Plain `f32`, no state.

use ndarray::{Array1, Array2, ArrayView2, Axis};
use rayon::prelude::*;

/// `y = x Wᵀ + b` with `W` stored `[out, in]` as the checkpoint has it.
pub struct Linear {
    pub w: Array2<f32>,
    pub b: Option<Array1<f32>>,
}

/// Rows per parallel GEMM block (enough to keep matrixmultiply's kernels busy).
const GEMM_ROWS: usize = 128;

impl Linear {
    pub fn out_dim(&self) -> usize {
        self.w.nrows()
    }

    pub fn forward(&self, x: ArrayView2<f32>) -> Array2<f32> {
        let mut y = if x.nrows() <= 4 {
            let mut y = Array2::zeros((x.nrows(), self.out_dim()));
            for (row, mut out) in x.outer_iter().zip(y.outer_iter_mut()) {
                let row = row.to_vec();
                let out = out.as_slice_mut().unwrap_or(&mut []);
                matvec(&self.w, &row, out);
            }
            y
        } else {
            let blocks: Vec<Array2<f32>> = x
                .axis_chunks_iter(Axis(0), GEMM_ROWS)
                .collect::<Vec<_>>()
                .into_par_iter()
                .map(|block| block.dot(&self.w.t()))
                .collect();
            let views: Vec<_> = blocks.iter().map(|b| b.view()).collect();
            ndarray::concatenate(Axis(0), &views).unwrap_or_else(|_| Array2::zeros((0, 0)))
        };
        if let Some(b) = &self.b {
            y += b;
        }
        y
    }
}

/// `out = W x` for one vector, output rows in parallel.
pub fn matvec(w: &Array2<f32>, x: &[f32], out: &mut [f32]) {
    let cols = w.ncols();
    let Some(data) = w.as_slice() else {
        for (o, row) in out.iter_mut().zip(w.outer_iter()) {
            *o = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
        return;
    };
    out.par_chunks_mut(512).enumerate().for_each(|(c, chunk)| {
        for (k, o) in chunk.iter_mut().enumerate() {
            let r = c * 512 + k;
            *o = dot(&data[r * cols..(r + 1) * cols], x);
        }
    });
}

/// Dot product with eight independent accumulators (so the compiler vectorizes it).
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

pub struct LayerNorm {
    pub gamma: Array1<f32>,
    pub beta: Array1<f32>,
}

impl LayerNorm {
    pub fn forward(&self, x: ArrayView2<f32>) -> Array2<f32> {
        let mut y = x.to_owned();
        for mut row in y.outer_iter_mut() {
            let n = row.len() as f32;
            let mean = row.sum() / n;
            let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
            let inv = 1.0 / (var + 1e-5).sqrt();
            for ((v, g), b) in row.iter_mut().zip(&self.gamma).zip(&self.beta) {
                *v = (*v - mean) * inv * g + b;
            }
        }
        y
    }
}

/// GELU with the exact error function (Whisper's activation).
pub fn gelu_inplace(x: &mut Array2<f32>) {
    let gelu = |v: f32| 0.5 * v * (1.0 + libm::erff(v * std::f32::consts::FRAC_1_SQRT_2));
    match x.as_slice_mut() {
        Some(data) => data
            .par_chunks_mut(4096)
            .for_each(|c| c.iter_mut().for_each(|v| *v = gelu(*v))),
        None => x.mapv_inplace(gelu),
    }
}

/// Softmax of each row, in place.
pub fn softmax_rows(x: &mut Array2<f32>) {
    for mut row in x.outer_iter_mut() {
        softmax(row.as_slice_mut().unwrap_or(&mut []));
    }
}

pub fn softmax(v: &mut [f32]) {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0;
    for x in v.iter_mut() {
        *x = (*x - max).exp();
        sum += *x;
    }
    if sum > 0.0 {
        v.iter_mut().for_each(|x| *x /= sum);
    }
}

/// `log softmax(v)[i]` for every `i`, as f64 (probabilities of tokens).
pub fn log_softmax(v: &[f32]) -> Vec<f64> {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let lse = v.iter().map(|&x| (x as f64 - max).exp()).sum::<f64>().ln() + max;
    v.iter().map(|&x| x as f64 - lse).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn linear_gemm_and_matvec_agree_with_a_plain_product() {
        let w = Array2::from_shape_fn((7, 13), |(i, j)| ((i * 13 + j) as f32 * 0.37).sin());
        let b = Array1::from_shape_fn(7, |i| i as f32 * 0.1);
        let lin = Linear {
            w: w.clone(),
            b: Some(b.clone()),
        };
        for rows in [1, 3, 300] {
            let x = Array2::from_shape_fn((rows, 13), |(i, j)| ((i + 2 * j) as f32 * 0.11).cos());
            let y = lin.forward(x.view());
            let expect = x.dot(&w.t()) + &b;
            let err = (&y - &expect).mapv(f32::abs).fold(0.0f32, |a, &v| a.max(v));
            assert!(err < 1e-4, "{rows} rows: error {err}");
        }
    }

    #[test]
    fn layer_norm_gelu_softmax() {
        let ln = LayerNorm {
            gamma: array![1.0, 1.0, 1.0],
            beta: array![0.0, 0.0, 1.0],
        };
        let y = ln.forward(array![[1.0, 2.0, 3.0]].view());
        assert!((y[[0, 0]] + 1.2247).abs() < 1e-3 && (y[[0, 2]] - 2.2247).abs() < 1e-3);
        let mut g = array![[0.0, 1.0, -1.0]];
        gelu_inplace(&mut g);
        assert!((g[[0, 1]] - 0.841_344_7).abs() < 1e-5 && (g[[0, 2]] + 0.158_655_3).abs() < 1e-5);
        let mut s = vec![1.0, 2.0, 3.0];
        softmax(&mut s);
        assert!((s.iter().sum::<f32>() - 1.0).abs() < 1e-6 && s[2] > s[1]);
        let l = log_softmax(&[1.0, 2.0, 3.0]);
        assert!((l[2].exp() - s[2] as f64).abs() < 1e-6);
    }
}
