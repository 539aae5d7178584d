//! The Whisper network (Radford et al. 2022) with the weights of a CTranslate2 checkpoint:
//! a convolutional front end and pre-norm transformer encoder over 30 s of log-mel frames,
//! and a pre-norm transformer decoder with self-attention (cached per step) and
//! cross-attention to the encoder. Names follow CTranslate2's `WhisperSpec`.
//!
//! Knows tensors only: no tokens, no audio, no files beyond the weights it is built from.

use ndarray::{s, Array1, Array2, ArrayView2, Axis};
use rayon::prelude::*;

use super::ops::{gelu_inplace, softmax, softmax_rows, LayerNorm, Linear};
use super::weights::Weights;
use super::AsrError;

struct EncoderLayer {
    attn_norm: LayerNorm,
    qkv: Linear,
    attn_out: Linear,
    ffn_norm: LayerNorm,
    fc1: Linear,
    fc2: Linear,
}

struct DecoderLayer {
    self_norm: LayerNorm,
    self_qkv: Linear,
    self_out: Linear,
    cross_norm: LayerNorm,
    cross_q: Linear,
    cross_kv: Linear,
    cross_out: Linear,
    ffn_norm: LayerNorm,
    fc1: Linear,
    fc2: Linear,
}

pub struct Whisper {
    conv1: Linear,
    conv2: Linear,
    enc_pos: Array2<f32>,
    encoder: Vec<EncoderLayer>,
    enc_norm: LayerNorm,
    embedding: Array2<f32>,
    dec_pos: Array2<f32>,
    decoder: Vec<DecoderLayer>,
    dec_norm: LayerNorm,
    heads: usize,
    pub n_mels: usize,
}

/// The encoder's output projected into each decoder layer's cross-attention keys/values.
pub struct CrossKv {
    kv: Vec<(Array2<f32>, Array2<f32>)>,
}

/// The decoder's self-attention cache: keys and values of every position fed so far.
pub struct DecoderState {
    keys: Vec<Array2<f32>>,
    values: Vec<Array2<f32>>,
    pub len: usize,
}

fn matrix(w: &mut Weights, name: &str) -> Result<Array2<f32>, AsrError> {
    let t = w.take(name, 2)?;
    let path = w.path().to_path_buf();
    Array2::from_shape_vec((t.shape[0], t.shape[1]), t.data).map_err(|e| AsrError::ModelDamaged {
        path,
        detail: format!("{name}: {e}"),
    })
}

fn vector(w: &mut Weights, name: &str) -> Result<Array1<f32>, AsrError> {
    Ok(Array1::from(w.take(name, 1)?.data))
}

fn linear(w: &mut Weights, name: &str) -> Result<Linear, AsrError> {
    let weight = matrix(w, &format!("{name}/weight"))?;
    let bias_name = format!("{name}/bias");
    let b = if w.has(&bias_name) {
        Some(vector(w, &bias_name)?)
    } else {
        None
    };
    Ok(Linear { w: weight, b })
}

fn norm(w: &mut Weights, name: &str) -> Result<LayerNorm, AsrError> {
    Ok(LayerNorm {
        gamma: vector(w, &format!("{name}/gamma"))?,
        beta: vector(w, &format!("{name}/beta"))?,
    })
}

/// A 1-D convolution of kernel 3 as a linear layer over im2col rows (`[out, in·3]`).
fn conv(w: &mut Weights, name: &str) -> Result<Linear, AsrError> {
    let t = w.take(&format!("{name}/weight"), 3)?;
    let (out, inp, k) = (t.shape[0], t.shape[1], t.shape[2]);
    if k != 3 {
        return Err(AsrError::ModelDamaged {
            path: w.path().to_path_buf(),
            detail: format!("{name} has kernel {k}, expected 3"),
        });
    }
    let weight =
        Array2::from_shape_vec((out, inp * k), t.data).map_err(|e| AsrError::ModelDamaged {
            path: w.path().to_path_buf(),
            detail: format!("{name}: {e}"),
        })?;
    Ok(Linear {
        w: weight,
        b: Some(vector(w, &format!("{name}/bias"))?),
    })
}

impl Whisper {
    pub fn from_weights(mut w: Weights) -> Result<Self, AsrError> {
        if w.spec != "WhisperSpec" {
            return Err(AsrError::ModelDamaged {
                path: w.path().to_path_buf(),
                detail: format!("it holds a {} model, not Whisper", w.spec),
            });
        }
        let heads = w.scalar("encoder/num_heads")? as usize;
        let count = |w: &Weights, side: &str| {
            (0..)
                .take_while(|i| w.has(&format!("{side}/layer_{i}/ffn/linear_0/weight")))
                .count()
        };
        let (n_enc, n_dec) = (count(&w, "encoder"), count(&w, "decoder"));
        let mut encoder = Vec::with_capacity(n_enc);
        for i in 0..n_enc {
            let p = format!("encoder/layer_{i}");
            encoder.push(EncoderLayer {
                attn_norm: norm(&mut w, &format!("{p}/self_attention/layer_norm"))?,
                qkv: linear(&mut w, &format!("{p}/self_attention/linear_0"))?,
                attn_out: linear(&mut w, &format!("{p}/self_attention/linear_1"))?,
                ffn_norm: norm(&mut w, &format!("{p}/ffn/layer_norm"))?,
                fc1: linear(&mut w, &format!("{p}/ffn/linear_0"))?,
                fc2: linear(&mut w, &format!("{p}/ffn/linear_1"))?,
            });
        }
        let mut decoder = Vec::with_capacity(n_dec);
        for i in 0..n_dec {
            let p = format!("decoder/layer_{i}");
            decoder.push(DecoderLayer {
                self_norm: norm(&mut w, &format!("{p}/self_attention/layer_norm"))?,
                self_qkv: linear(&mut w, &format!("{p}/self_attention/linear_0"))?,
                self_out: linear(&mut w, &format!("{p}/self_attention/linear_1"))?,
                cross_norm: norm(&mut w, &format!("{p}/attention/layer_norm"))?,
                cross_q: linear(&mut w, &format!("{p}/attention/linear_0"))?,
                cross_kv: linear(&mut w, &format!("{p}/attention/linear_1"))?,
                cross_out: linear(&mut w, &format!("{p}/attention/linear_2"))?,
                ffn_norm: norm(&mut w, &format!("{p}/ffn/layer_norm"))?,
                fc1: linear(&mut w, &format!("{p}/ffn/linear_0"))?,
                fc2: linear(&mut w, &format!("{p}/ffn/linear_1"))?,
            });
        }
        let conv1 = conv(&mut w, "encoder/conv1")?;
        let n_mels = conv1.w.ncols() / 3;
        let model = Self {
            conv1,
            conv2: conv(&mut w, "encoder/conv2")?,
            enc_pos: matrix(&mut w, "encoder/position_encodings/encodings")?,
            encoder,
            enc_norm: norm(&mut w, "encoder/layer_norm")?,
            embedding: matrix(&mut w, "decoder/embeddings/weight")?,
            dec_pos: matrix(&mut w, "decoder/position_encodings/encodings")?,
            decoder,
            dec_norm: norm(&mut w, "decoder/layer_norm")?,
            heads,
            n_mels,
        };
        let d = model.embedding.ncols();
        if n_enc == 0 || n_dec == 0 || heads == 0 || !d.is_multiple_of(heads) {
            return Err(AsrError::ModelDamaged {
                path: w.path().to_path_buf(),
                detail: format!(
                    "{n_enc} encoder / {n_dec} decoder layers, {heads} heads, width {d}"
                ),
            });
        }
        Ok(model)
    }

    pub fn vocab_size(&self) -> usize {
        self.embedding.nrows()
    }

    /// Longest token sequence the decoder can hold.
    pub fn max_positions(&self) -> usize {
        self.dec_pos.nrows()
    }

    /// Encode `mel` (`[n_mels × 3000]`) and project it for every decoder layer.
    pub fn encode(&self, mel: &Array2<f32>) -> CrossKv {
        let x = im2col(mel.t(), 1);
        let mut h = self.conv1.forward(x.view());
        gelu_inplace(&mut h);
        let x = im2col(h.view(), 2);
        let mut h = self.conv2.forward(x.view());
        gelu_inplace(&mut h);
        let n = h.nrows().min(self.enc_pos.nrows());
        let mut h = h.slice(s![..n, ..]).to_owned() + self.enc_pos.slice(s![..n, ..]);
        for layer in &self.encoder {
            let a = layer.attn_norm.forward(h.view());
            let qkv = layer.qkv.forward(a.view());
            let d = qkv.ncols() / 3;
            let att = attention(
                qkv.slice(s![.., ..d]),
                qkv.slice(s![.., d..2 * d]),
                qkv.slice(s![.., 2 * d..]),
                self.heads,
                None,
            );
            h += &layer.attn_out.forward(att.view());
            let f = layer.ffn_norm.forward(h.view());
            let mut f = layer.fc1.forward(f.view());
            gelu_inplace(&mut f);
            h += &layer.fc2.forward(f.view());
        }
        let enc = self.enc_norm.forward(h.view());
        let kv = self
            .decoder
            .par_iter()
            .map(|layer| {
                let kv = layer.cross_kv.forward(enc.view());
                let d = kv.ncols() / 2;
                (
                    kv.slice(s![.., ..d]).to_owned(),
                    kv.slice(s![.., d..]).to_owned(),
                )
            })
            .collect();
        CrossKv { kv }
    }

    pub fn new_state(&self) -> DecoderState {
        let d = self.embedding.ncols();
        DecoderState {
            keys: vec![Array2::zeros((0, d)); self.decoder.len()],
            values: vec![Array2::zeros((0, d)); self.decoder.len()],
            len: 0,
        }
    }

    /// Feed `tokens` after what `state` holds; the logits of the rows in `want` (indices
    /// into `tokens`).
    pub fn decode(
        &self,
        tokens: &[u32],
        cross: &CrossKv,
        state: &mut DecoderState,
        want: &[usize],
    ) -> Vec<Vec<f32>> {
        let d = self.embedding.ncols();
        let past = state.len;
        let mut h = Array2::<f32>::zeros((tokens.len(), d));
        for (i, &t) in tokens.iter().enumerate() {
            let pos = (past + i).min(self.dec_pos.nrows() - 1);
            let tok = (t as usize).min(self.embedding.nrows() - 1);
            let row = &self.embedding.row(tok) + &self.dec_pos.row(pos);
            h.row_mut(i).assign(&row);
        }
        for (l, layer) in self.decoder.iter().enumerate() {
            let a = layer.self_norm.forward(h.view());
            let qkv = layer.self_qkv.forward(a.view());
            let keys = ndarray::concatenate(
                Axis(0),
                &[state.keys[l].view(), qkv.slice(s![.., d..2 * d])],
            )
            .unwrap_or_else(|_| state.keys[l].clone());
            let values = ndarray::concatenate(
                Axis(0),
                &[state.values[l].view(), qkv.slice(s![.., 2 * d..])],
            )
            .unwrap_or_else(|_| state.values[l].clone());
            let att = attention(
                qkv.slice(s![.., ..d]),
                keys.view(),
                values.view(),
                self.heads,
                Some(past),
            );
            state.keys[l] = keys;
            state.values[l] = values;
            h += &layer.self_out.forward(att.view());

            let c = layer.cross_norm.forward(h.view());
            let q = layer.cross_q.forward(c.view());
            let (k, v) = &cross.kv[l];
            let att = attention(q.view(), k.view(), v.view(), self.heads, None);
            h += &layer.cross_out.forward(att.view());

            let f = layer.ffn_norm.forward(h.view());
            let mut f = layer.fc1.forward(f.view());
            gelu_inplace(&mut f);
            h += &layer.fc2.forward(f.view());
        }
        state.len = past + tokens.len();
        let out = self.dec_norm.forward(h.view());
        want.iter()
            .filter(|&&i| i < tokens.len())
            .map(|&i| {
                let row = out.row(i).to_vec();
                let mut logits = vec![0f32; self.embedding.nrows()];
                super::ops::matvec(&self.embedding, &row, &mut logits);
                logits
            })
            .collect()
    }
}

/// Rows of a kernel-3, padding-1 convolution input: row `t` holds `x[stride·t + k − 1, c]`
/// at column `c·3 + k` (the checkpoint's `[out, in, k]` order).
fn im2col(x: ArrayView2<f32>, stride: usize) -> Array2<f32> {
    let (len, ch) = x.dim();
    let out_len = (len + 2 - 3) / stride + 1;
    let width = ch * 3;
    let mut col = vec![0f32; out_len * width];
    col.par_chunks_mut(width).enumerate().for_each(|(t, row)| {
        for k in 0..3 {
            let src = (stride * t + k) as isize - 1;
            if src < 0 || src as usize >= len {
                continue;
            }
            let xr = x.row(src as usize);
            for c in 0..ch {
                row[c * 3 + k] = xr[c];
            }
        }
    });
    Array2::from_shape_vec((out_len, width), col).unwrap_or_else(|_| Array2::zeros((0, width)))
}

/// Multi-head scaled dot-product attention. `causal_past = Some(p)`: query row `i` is
/// position `p + i` and sees keys `0..=p + i`.
fn attention(
    q: ArrayView2<f32>,
    k: ArrayView2<f32>,
    v: ArrayView2<f32>,
    heads: usize,
    causal_past: Option<usize>,
) -> Array2<f32> {
    let d = q.ncols();
    let dh = d / heads;
    let scale = 1.0 / (dh as f32).sqrt();
    let outs: Vec<Array2<f32>> = (0..heads)
        .into_par_iter()
        .map(|h| {
            let cols = s![.., h * dh..(h + 1) * dh];
            let (qh, kh, vh) = (q.slice(cols), k.slice(cols), v.slice(cols));
            let mut scores = qh.dot(&kh.t()) * scale;
            if let Some(past) = causal_past {
                for (i, mut row) in scores.outer_iter_mut().enumerate() {
                    for j in (past + i + 1)..row.len() {
                        row[j] = f32::NEG_INFINITY;
                    }
                }
            }
            if scores.nrows() == 1 {
                if let Some(row) = scores.as_slice_mut() {
                    softmax(row);
                }
            } else {
                softmax_rows(&mut scores);
            }
            scores.dot(&vh)
        })
        .collect();
    let mut out = Array2::<f32>::zeros((q.nrows(), d));
    for (h, o) in outs.iter().enumerate() {
        out.slice_mut(s![.., h * dh..(h + 1) * dh]).assign(o);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn im2col_matches_a_direct_convolution() {
        let x = Array2::from_shape_fn((9, 2), |(t, c)| (t * 2 + c) as f32);
        for stride in [1, 2] {
            let col = im2col(x.view(), stride);
            assert_eq!(col.nrows(), (9 - 1) / stride + 1);
            for t in 0..col.nrows() {
                for c in 0..2 {
                    for k in 0..3 {
                        let src = (stride * t + k) as isize - 1;
                        let expect = if (0..9).contains(&src) {
                            x[[src as usize, c]]
                        } else {
                            0.0
                        };
                        assert_eq!(col[[t, c * 3 + k]], expect);
                    }
                }
            }
        }
    }

    #[test]
    fn causal_attention_ignores_later_keys() {
        let q = Array2::from_shape_fn((3, 4), |(i, j)| (i + j) as f32 * 0.3);
        let k = Array2::from_shape_fn((3, 4), |(i, j)| (i * j) as f32 * 0.2);
        let mut v = Array2::from_shape_fn((3, 4), |(i, j)| (i as f32) - j as f32);
        let a = attention(q.view(), k.view(), v.view(), 2, Some(0));
        v.row_mut(2).fill(100.0);
        let b = attention(q.view(), k.view(), v.view(), 2, Some(0));
        assert_eq!(a.row(0), b.row(0));
        assert_eq!(a.row(1), b.row(1));
        assert_ne!(a.row(2), b.row(2));
        // The first query sees only the first key: its output is that value row.
        assert!((a[[0, 0]] - v[[0, 0]]).abs() < 1e-6);
    }
}
