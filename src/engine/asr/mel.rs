//! Whisper's input: the 80-band log-mel spectrogram of 16 kHz audio (25 ms periodic Hann
//! window, 10 ms hop, centred frames with reflect padding, Slaney mel filters up to 8 kHz,
//! log10 clamped to 8 decades below the maximum, scaled to about [-1, 1]) — the same
//! computation as faster-whisper's feature extractor, so the model sees what it was
//! trained on. Pure arithmetic.

use ndarray::Array2;
use rayon::prelude::*;
use std::sync::OnceLock;

pub const SAMPLE_RATE: usize = 16_000;
pub const N_FFT: usize = 400;
pub const HOP: usize = 160;
pub const N_MELS: usize = 80;
/// Frames in one 30 s window (the encoder's fixed input length).
pub const WINDOW_FRAMES: usize = 3000;
const BINS: usize = N_FFT / 2 + 1;

struct Tables {
    window: Vec<f32>,
    cos: Vec<f32>,
    sin: Vec<f32>,
    filters: Vec<f32>,
}

fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(|| {
        let window = (0..N_FFT)
            .map(|n| {
                let x = std::f64::consts::TAU * n as f64 / N_FFT as f64;
                (0.5 - 0.5 * x.cos()) as f32
            })
            .collect();
        let mut cos = vec![0f32; BINS * N_FFT];
        let mut sin = vec![0f32; BINS * N_FFT];
        for k in 0..BINS {
            for n in 0..N_FFT {
                let a = std::f64::consts::TAU * (k * n % N_FFT) as f64 / N_FFT as f64;
                cos[k * N_FFT + n] = a.cos() as f32;
                sin[k * N_FFT + n] = a.sin() as f32;
            }
        }
        Tables {
            window,
            cos,
            sin,
            filters: mel_filters(),
        }
    })
}

/// Slaney-style mel filter bank `[N_MELS × BINS]` (librosa's default, norm="slaney").
fn mel_filters() -> Vec<f32> {
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = (6.4f64).ln() / 27.0;
    let max_mel = 45.245_640_471_924_965;
    let hz: Vec<f64> = (0..N_MELS + 2)
        .map(|i| {
            let m = max_mel * i as f64 / (N_MELS + 1) as f64;
            if m >= min_log_mel {
                min_log_hz * (logstep * (m - min_log_mel)).exp()
            } else {
                f_sp * m
            }
        })
        .collect();
    let fft: Vec<f64> = (0..BINS)
        .map(|k| k as f64 * SAMPLE_RATE as f64 / N_FFT as f64)
        .collect();
    let mut w = vec![0f32; N_MELS * BINS];
    for m in 0..N_MELS {
        let enorm = 2.0 / (hz[m + 2] - hz[m]);
        for (k, &f) in fft.iter().enumerate() {
            let lower = (f - hz[m]) / (hz[m + 1] - hz[m]);
            let upper = (hz[m + 2] - f) / (hz[m + 2] - hz[m + 1]);
            w[m * BINS + k] = (lower.min(upper).max(0.0) * enorm) as f32;
        }
    }
    w
}

/// Log-mel features `[N_MELS × WINDOW_FRAMES]` of `samples` (at most 30 s of 16 kHz mono),
/// zero-padded in the feature domain after the audio, as faster-whisper pads a window.
pub fn log_mel_window(samples: &[f32]) -> Array2<f32> {
    log_mel(samples, WINDOW_FRAMES, WINDOW_FRAMES)
}

/// Log-mel features `[N_MELS × frames]` (10 ms frames) of `samples` of any length (16 kHz
/// mono), at most `max_frames`, in a matrix at least `min_width` frames wide.
pub fn log_mel(samples: &[f32], max_frames: usize, min_width: usize) -> Array2<f32> {
    let t = tables();
    let padded = {
        let mut s = samples.to_vec();
        s.extend(std::iter::repeat_n(0.0, HOP));
        reflect_pad(&s, N_FFT / 2)
    };
    let frames = ((padded.len() - N_FFT) / HOP + 1)
        .saturating_sub(1)
        .min(max_frames);
    let mut power = vec![0f32; frames * BINS];
    power.par_chunks_mut(BINS).enumerate().for_each(|(f, out)| {
        let seg: Vec<f32> = padded[f * HOP..f * HOP + N_FFT]
            .iter()
            .zip(&t.window)
            .map(|(a, w)| a * w)
            .collect();
        for (k, o) in out.iter_mut().enumerate() {
            let re = super::ops::dot(&t.cos[k * N_FFT..(k + 1) * N_FFT], &seg);
            let im = super::ops::dot(&t.sin[k * N_FFT..(k + 1) * N_FFT], &seg);
            *o = re * re + im * im;
        }
    });
    let mut mel = Array2::<f32>::zeros((N_MELS, frames.max(min_width)));
    let mut max = f32::NEG_INFINITY;
    for f in 0..frames {
        let p = &power[f * BINS..(f + 1) * BINS];
        for m in 0..N_MELS {
            let e = super::ops::dot(&t.filters[m * BINS..(m + 1) * BINS], p);
            let v = e.max(1e-10).log10();
            mel[[m, f]] = v;
            max = max.max(v);
        }
    }
    for f in 0..frames {
        for m in 0..N_MELS {
            let v = mel[[m, f]].max(max - 8.0);
            mel[[m, f]] = (v + 4.0) / 4.0;
        }
    }
    mel
}

/// `s` with `n` samples mirrored at each end (numpy's "reflect": the edge is not repeated).
fn reflect_pad(s: &[f32], n: usize) -> Vec<f32> {
    if s.len() <= n {
        let mut out = vec![0.0; n];
        out.extend_from_slice(s);
        out.extend(std::iter::repeat_n(0.0, n));
        return out;
    }
    let mut out = Vec::with_capacity(s.len() + 2 * n);
    out.extend((1..=n).rev().map(|i| s[i]));
    out.extend_from_slice(s);
    out.extend((0..n).map(|i| s[s.len() - 2 - i]));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_are_slaney_normalized_triangles() {
        let w = mel_filters();
        for m in 0..N_MELS {
            let row = &w[m * BINS..(m + 1) * BINS];
            assert!(row.iter().all(|&v| v >= 0.0));
            assert!(row.iter().any(|&v| v > 0.0), "band {m} is empty");
        }
        // librosa.filters.mel(sr=16000, n_fft=400, n_mels=80)[0, 1] (the first band's peak).
        assert!((w[1] - 0.024_862_4).abs() < 2e-4, "{}", w[1]);
    }

    #[test]
    fn a_tone_lights_its_band_and_silence_pads() {
        let tone: Vec<f32> = (0..SAMPLE_RATE)
            .map(|i| (std::f32::consts::TAU * 1000.0 * i as f32 / SAMPLE_RATE as f32).sin() * 0.5)
            .collect();
        let mel = log_mel_window(&tone);
        assert_eq!(mel.dim(), (N_MELS, WINDOW_FRAMES));
        let col: Vec<f32> = (0..N_MELS).map(|m| mel[[m, 50]]).collect();
        let peak = col
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .unwrap_or(0);
        // 1 kHz is mel 15, band index ≈ 15 / (45.25 / 81) - 1 ≈ 26.
        assert!((25..=27).contains(&peak), "peak band {peak}");
        assert_eq!(mel[[peak, 2000]], 0.0, "frames after the audio are zero");
    }
}
