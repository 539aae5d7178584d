//! The aligner's front end for reverberant rooms: single-channel WPE (weighted prediction
//! error dereverberation; Nakatani et al. 2010, Yoshioka & Nakatani 2012) with a detector
//! that leaves dry recordings untouched.
//!
//! In a hall every word's end is smeared into the next pause, and the recognizer places
//! boundaries 30–220 ms late. WPE predicts each STFT cell from the cells 2…31 frames
//! (32–496 ms) before it, per frequency bin, weighted by the inverse of the cell's power,
//! and subtracts the prediction: the late reverberation goes, the direct sound and early
//! reflections stay. Two changes from textbook WPE keep it from harming dry speech: the
//! power floor is large and per bin (0.3 × the bin's mean power), and the output is never
//! louder than the input in any time–frequency cell (without them the predictor put energy
//! into the pauses of clean speech, and the aligner stretched words into them).
//!
//! Detector: the band energy (250–4000 Hz) removed, in dB. Measured with this code: dry,
//! noisy and paused speech of the clips lose 0.14–0.40 dB; `aecho` echoes 1.6–1.8 dB,
//! synthetic rooms (t60 0.4–0.8 s, with and without noise) 1.15–1.56 dB, a mild room
//! (t60 0.3 s) 0.77–0.85 dB. The recording is cleaned when its first block loses at least
//! [`THRESHOLD_DB`], so a dry recording costs one block's analysis (about 0.7 s on 2 cores);
//! recordings under 2 s are never cleaned. Long recordings are cleaned block by block
//! (60 s, with a second of context each side), so memory does not grow with the length.
//!
//! Parameters measured on clip-d and clip-e (human word timings) with ffmpeg's `aecho` and
//! synthetic rooms: clip-e with echoes 70 → 30 ms median boundary error, clip-d 20 → 10 ms,
//! the clean, noisy and paused variants unchanged.

use rayon::prelude::*;

use super::samples::{Samples, Spilled};
use super::AlignError;

const WIN: usize = 512;
const HOP: usize = 256;
const BINS: usize = WIN / 2 + 1;
/// Prediction delay, frames (the direct sound and early reflections are kept).
const DELAY: usize = 2;
/// Prediction taps, frames.
const TAPS: usize = 30;
const ITERATIONS: usize = 2;
/// Power floor: this fraction of the bin's mean power.
const FLOOR: f64 = 0.3;
/// Band energy removed (dB) from which a recording counts as reverberant.
pub const THRESHOLD_DB: f64 = 0.65;
/// Band of the detector: bins of 250–4000 Hz at 16 kHz.
const BAND: std::ops::RangeInclusive<usize> = 8..=128;
/// Samples per block, and the context read on each side.
const BLOCK: usize = 60 * 16_000;
const CONTEXT: usize = 16_000;
/// Shorter recordings are left as they are: under 2 s (125 frames, about four times the
/// taps) the predictor fits the speech itself, and the detector sees 3–9 dB "removed" from
/// dry snippets (the filler search aligns such snippets).
const MIN_SAMPLES: usize = 2 * 16_000;

/// What the front end did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dereverb {
    /// Band energy removed in the first block, dB.
    pub band_gain_db: f64,
    pub applied: bool,
}

/// The recording cleaned of late reverberation, if the detector finds it reverberant
/// (spilled like a long decode); `None` leaves the recording as it is.
pub fn front_end(pcm: &Samples) -> Result<(Dereverb, Option<Samples<'static>>), AlignError> {
    let blocks: Vec<usize> = (0..pcm.len()).step_by(BLOCK).collect();
    let Some(&first) = blocks.first().filter(|_| pcm.len() >= MIN_SAMPLES) else {
        return Ok((
            Dereverb {
                band_gain_db: 0.0,
                applied: false,
            },
            None,
        ));
    };
    let (cleaned, band_gain_db) = clean_block(pcm, first)?;
    let applied = band_gain_db >= THRESHOLD_DB;
    let report = Dereverb {
        band_gain_db,
        applied,
    };
    if !applied {
        return Ok((report, None));
    }
    let spill_error = |e: std::io::Error| {
        AlignError::Internal(format!("spilling the dereverberated speech: {e}"))
    };
    let mut out = Spilled::writer().map_err(spill_error)?;
    out.push(cleaned.into_iter()).map_err(spill_error)?;
    for &start in &blocks[1..] {
        let (cleaned, _) = clean_block(pcm, start)?;
        out.push(cleaned.into_iter()).map_err(spill_error)?;
    }
    Ok((
        report,
        Some(Samples::Spilled(out.finish().map_err(spill_error)?)),
    ))
}

/// Block `start..start + BLOCK` cleaned (read with context), and its band gain.
fn clean_block(pcm: &Samples, start: usize) -> Result<(Vec<i16>, f64), AlignError> {
    let end = (start + BLOCK).min(pcm.len());
    let from = start.saturating_sub(CONTEXT);
    let to = (end + CONTEXT).min(pcm.len());
    let window = pcm.window(from..to)?;
    let x: Vec<f64> = window.iter().map(|&s| f64::from(s) / 32_768.0).collect();
    let (y, gain) = dereverberate(&x);
    let core = &y[start - from..end - from];
    let pcm16 = core
        .iter()
        .map(|v| (v * 32_768.0).round().clamp(-32_768.0, 32_767.0) as i16)
        .collect();
    Ok((pcm16, gain))
}

/// WPE of 16 kHz samples: the cleaned samples (same length) and the band energy removed, dB.
pub fn dereverberate(x: &[f64]) -> (Vec<f64>, f64) {
    let spectrum = stft(x);
    let frames = spectrum.len() / BINS;
    // Bin-major for the per-bin filters.
    let by_bin: Vec<Vec<C64>> = (0..BINS)
        .into_par_iter()
        .map(|f| {
            let y: Vec<C64> = (0..frames).map(|t| spectrum[t * BINS + f]).collect();
            wpe_bin(&y)
        })
        .collect();
    let (mut before, mut after) = (0.0, 0.0);
    for f in BAND {
        for t in 0..frames {
            before += spectrum[t * BINS + f].norm_sqr();
            after += by_bin[f][t].norm_sqr();
        }
    }
    let gain = if before > 0.0 {
        10.0 * (before / after.max(1e-300)).log10()
    } else {
        0.0
    };
    let mut cleaned = vec![C64::ZERO; frames * BINS];
    for (f, bin) in by_bin.iter().enumerate() {
        for (t, v) in bin.iter().enumerate() {
            cleaned[t * BINS + f] = *v;
        }
    }
    (istft(&cleaned, x.len()), gain)
}

/// One bin's frames dereverberated.
#[allow(clippy::needless_range_loop)] // matrix code reads clearest with indices
fn wpe_bin(y: &[C64]) -> Vec<C64> {
    let n = y.len();
    let mean = y.iter().map(|v| v.norm_sqr()).sum::<f64>() / n.max(1) as f64;
    if mean <= 0.0 {
        return y.to_vec();
    }
    let floor = FLOOR * mean;
    let tap = |t: usize, k: usize| -> C64 {
        match t.checked_sub(DELAY + k) {
            Some(i) => y[i],
            None => C64::ZERO,
        }
    };
    let mut d = y.to_vec();
    for _ in 0..ITERATIONS {
        let mut r_mat = [[C64::ZERO; TAPS]; TAPS];
        let mut r_vec = [C64::ZERO; TAPS];
        for t in DELAY..n {
            let w = 1.0 / d[t].norm_sqr().max(floor);
            let taps = (t - DELAY + 1).min(TAPS);
            let x: [C64; TAPS] =
                std::array::from_fn(|k| if k < taps { tap(t, k) } else { C64::ZERO });
            for k in 0..taps {
                let a = x[k].conj().scale(w);
                for l in k..taps {
                    r_mat[k][l] = r_mat[k][l] + a * x[l];
                }
                r_vec[k] = r_vec[k] + a * y[t];
            }
        }
        for k in 0..TAPS {
            for l in 0..k {
                r_mat[k][l] = r_mat[l][k].conj();
            }
        }
        let Some(c) = solve_hermitian(r_mat, r_vec) else {
            return d;
        };
        for t in 0..n {
            let mut predicted = C64::ZERO;
            for (k, ck) in c.iter().enumerate() {
                predicted = predicted + *ck * tap(t, k);
            }
            let v = y[t] - predicted;
            // Never louder than the observation.
            let (mag_v, mag_y) = (v.norm_sqr().sqrt(), y[t].norm_sqr().sqrt());
            d[t] = if mag_v > mag_y && mag_v > 0.0 {
                v.scale(mag_y / mag_v)
            } else {
                v
            };
        }
    }
    d
}

/// Solve R c = r for a Hermitian positive (semi)definite R by Cholesky, with a little
/// diagonal loading when it is singular; `None` if it stays singular.
#[allow(clippy::needless_range_loop)] // matrix code reads clearest with indices
fn solve_hermitian(r: [[C64; TAPS]; TAPS], b: [C64; TAPS]) -> Option<[C64; TAPS]> {
    let trace: f64 = (0..TAPS).map(|i| r[i][i].re).sum();
    for loading in [0.0, 1e-9, 1e-6] {
        let mut l = [[C64::ZERO; TAPS]; TAPS];
        let mut ok = true;
        'outer: for i in 0..TAPS {
            for j in 0..=i {
                let mut s = r[i][j];
                if i == j {
                    s.re += loading * trace / TAPS as f64;
                }
                for k in 0..j {
                    s = s - l[i][k] * l[j][k].conj();
                }
                if i == j {
                    if s.re.is_nan() || s.re <= 1e-300 || s.re.is_infinite() {
                        ok = false;
                        break 'outer;
                    }
                    l[i][i] = C64::new(s.re.sqrt(), 0.0);
                } else {
                    l[i][j] = s.scale(1.0 / l[j][j].re);
                }
            }
        }
        if !ok {
            continue;
        }
        // L z = b, then L^H c = z.
        let mut z = [C64::ZERO; TAPS];
        for i in 0..TAPS {
            let mut s = b[i];
            for k in 0..i {
                s = s - l[i][k] * z[k];
            }
            z[i] = s.scale(1.0 / l[i][i].re);
        }
        let mut c = [C64::ZERO; TAPS];
        for i in (0..TAPS).rev() {
            let mut s = z[i];
            for k in i + 1..TAPS {
                s = s - l[k][i].conj() * c[k];
            }
            c[i] = s.scale(1.0 / l[i][i].re);
        }
        if c.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
            return Some(c);
        }
    }
    None
}

/// Periodic Hann window.
fn window() -> Vec<f64> {
    (0..WIN)
        .map(|n| 0.5 - 0.5 * (std::f64::consts::TAU * n as f64 / WIN as f64).cos())
        .collect()
}

/// Frames of `x` (WIN − HOP zeros before it), frame-major: `frames × BINS`.
fn stft(x: &[f64]) -> Vec<C64> {
    let w = window();
    let pad = WIN - HOP;
    let frames = (x.len() + pad).div_ceil(HOP);
    let fft = Fft::new(WIN);
    let mut out = Vec::with_capacity(frames * BINS);
    let mut buf = vec![C64::ZERO; WIN];
    for t in 0..frames {
        for (n, b) in buf.iter_mut().enumerate() {
            let i = (t * HOP + n).checked_sub(pad);
            let s = i.and_then(|i| x.get(i)).copied().unwrap_or(0.0);
            *b = C64::new(s * w[n], 0.0);
        }
        fft.forward(&mut buf);
        out.extend_from_slice(&buf[..BINS]);
    }
    out
}

/// Overlap-add of the inverse frames, normalised by the summed squared window.
fn istft(spectrum: &[C64], len: usize) -> Vec<f64> {
    let w = window();
    let pad = WIN - HOP;
    let frames = spectrum.len() / BINS;
    let total = frames * HOP + WIN;
    let (mut out, mut norm) = (vec![0.0; total], vec![0.0; total]);
    let fft = Fft::new(WIN);
    let mut buf = vec![C64::ZERO; WIN];
    for t in 0..frames {
        let half = &spectrum[t * BINS..(t + 1) * BINS];
        for (n, b) in buf.iter_mut().enumerate() {
            // Hermitian spectrum, conjugated for the inverse by a forward transform.
            let v = if n < BINS {
                half[n]
            } else {
                half[WIN - n].conj()
            };
            *b = v.conj();
        }
        fft.forward(&mut buf);
        for n in 0..WIN {
            let s = buf[n].re / WIN as f64;
            out[t * HOP + n] += s * w[n];
            norm[t * HOP + n] += w[n] * w[n];
        }
    }
    (0..len)
        .map(|i| {
            let j = i + pad;
            if j < total {
                out[j] / norm[j].max(1e-8)
            } else {
                0.0
            }
        })
        .collect()
}

/// An in-place radix-2 FFT of one power-of-two size.
struct Fft {
    twiddles: Vec<C64>,
    n: usize,
}

impl Fft {
    fn new(n: usize) -> Self {
        debug_assert!(n.is_power_of_two());
        let twiddles = (0..n / 2)
            .map(|k| {
                let a = -std::f64::consts::TAU * k as f64 / n as f64;
                C64::new(a.cos(), a.sin())
            })
            .collect();
        Self { twiddles, n }
    }

    fn forward(&self, buf: &mut [C64]) {
        let n = self.n;
        let bits = n.trailing_zeros();
        for i in 0..n {
            let j = i.reverse_bits() >> (usize::BITS - bits);
            if j > i {
                buf.swap(i, j);
            }
        }
        let mut size = 2;
        while size <= n {
            let step = n / size;
            for start in (0..n).step_by(size) {
                for k in 0..size / 2 {
                    let tw = self.twiddles[k * step];
                    let a = buf[start + k];
                    let b = buf[start + k + size / 2] * tw;
                    buf[start + k] = a + b;
                    buf[start + k + size / 2] = a - b;
                }
            }
            size *= 2;
        }
    }
}

/// A complex number (f64).
#[derive(Debug, Clone, Copy, PartialEq)]
struct C64 {
    re: f64,
    im: f64,
}

impl C64 {
    const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

    fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }

    fn conj(self) -> Self {
        Self::new(self.re, -self.im)
    }

    fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }

    fn scale(self, s: f64) -> Self {
        Self::new(self.re * s, self.im * s)
    }
}

impl std::ops::Add for C64 {
    type Output = C64;
    fn add(self, o: C64) -> C64 {
        C64::new(self.re + o.re, self.im + o.im)
    }
}

impl std::ops::Sub for C64 {
    type Output = C64;
    fn sub(self, o: C64) -> C64 {
        C64::new(self.re - o.re, self.im - o.im)
    }
}

impl std::ops::Mul for C64 {
    type Output = C64;
    fn mul(self, o: C64) -> C64 {
        C64::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Speech-like test signal: bursts of noise shaped by a slow envelope, with pauses.
    fn bursts(seconds: f64) -> Vec<f64> {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let n = (seconds * 16_000.0) as usize;
        (0..n)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
                let t = i as f64 / 16_000.0;
                // 0.25 s bursts every 0.6 s.
                let on = (t % 0.6) < 0.25;
                if on {
                    0.3 * noise * (std::f64::consts::PI * (t % 0.6) / 0.25).sin()
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// `x` with echoes at `delays` seconds of `gains` (what ffmpeg's aecho adds).
    fn echoed(x: &[f64], delays: &[f64], gains: &[f64]) -> Vec<f64> {
        let mut y = x.to_vec();
        for (&d, &g) in delays.iter().zip(gains) {
            let lag = (d * 16_000.0) as usize;
            for i in lag..x.len() {
                y[i] += g * x[i - lag];
            }
        }
        y
    }

    /// Energy in the pauses relative to the bursts, dB (echo tails fill the pauses).
    fn pause_to_burst_db(x: &[f64]) -> f64 {
        let (mut pause, mut burst) = (0.0, 0.0);
        for (i, v) in x.iter().enumerate() {
            let t = i as f64 / 16_000.0 % 0.6;
            if t < 0.25 {
                burst += v * v;
            } else if t > 0.30 {
                pause += v * v;
            }
        }
        10.0 * (pause / burst).log10()
    }

    #[test]
    fn stft_and_istft_are_inverse() {
        let x = bursts(1.3);
        let y = istft(&stft(&x), x.len());
        assert_eq!(y.len(), x.len());
        let err = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-9, "max error {err}");
    }

    #[test]
    fn echoes_are_detected_and_removed_from_the_pauses() {
        let dry = bursts(8.0);
        let wet = echoed(&dry, &[0.06, 0.12, 0.25], &[0.4, 0.3, 0.2]);
        let (cleaned, gain) = dereverberate(&wet);
        assert!(gain >= THRESHOLD_DB, "gain {gain:.2} dB on echoes");
        let (before, after) = (pause_to_burst_db(&wet), pause_to_burst_db(&cleaned));
        assert!(
            after < before - 6.0,
            "pause energy {before:.1} dB -> {after:.1} dB"
        );
    }

    #[test]
    fn a_dry_recording_is_left_alone() {
        let dry = bursts(8.0);
        let (_, gain) = dereverberate(&dry);
        assert!(gain < THRESHOLD_DB, "gain {gain:.2} dB on dry bursts");
        let pcm: Vec<i16> = dry.iter().map(|v| (v * 32_768.0) as i16).collect();
        let (report, cleaned) = front_end(&Samples::Memory(&pcm)).unwrap();
        assert!(!report.applied && cleaned.is_none(), "{report:?}");
    }

    #[test]
    fn a_short_snippet_is_left_alone_even_when_echoed() {
        let wet = echoed(&bursts(1.5), &[0.06, 0.12, 0.25], &[0.4, 0.3, 0.2]);
        let pcm: Vec<i16> = wet.iter().map(|v| (v * 32_768.0) as i16).collect();
        let (report, cleaned) = front_end(&Samples::Memory(&pcm)).unwrap();
        assert!(!report.applied && cleaned.is_none(), "{report:?}");
    }

    #[test]
    fn a_cleaned_recording_keeps_its_length_across_blocks() {
        let wet = echoed(&bursts(61.5), &[0.06, 0.12], &[0.5, 0.4]);
        let pcm: Vec<i16> = wet.iter().map(|v| (v * 32_768.0) as i16).collect();
        let (report, cleaned) = front_end(&Samples::Memory(&pcm)).unwrap();
        assert!(report.applied, "{report:?}");
        let cleaned = cleaned.unwrap();
        assert_eq!(cleaned.len(), pcm.len());
        // The second block is cleaned too: its pauses lose their echoes.
        let tail = cleaned.window(BLOCK..pcm.len()).unwrap();
        let tail: Vec<f64> = tail.iter().map(|&s| f64::from(s) / 32_768.0).collect();
        let wet_tail = &wet[BLOCK..];
        // Block starts at 60 s = 100 bursts: the burst phase is the same.
        assert!(pause_to_burst_db(&tail) < pause_to_burst_db(wet_tail) - 6.0);
    }
}
