//! WSOLA time stretching (Verhelst & Roelands 1993): output frames of 20 ms with a Hann
//! window at 50 % overlap, each taken from the input near where a piecewise-linear time map
//! says it should come from, shifted within ±6 ms to the position most similar to the
//! natural continuation of the previous frame. Pitch is kept because every frame is input
//! played at its own rate; only frame positions are remapped.
//!
//! Reads only the given input slice (so own voice is made only of the corpus range it is
//! given). Pure computation.

/// Stretches interleaved `input` (`channels` channels) so that each phone `[source
/// length, output length]` of `phones` (in order, covering the input) lasts its output
/// length. Returns interleaved samples, `Σ output lengths` frames.
pub fn stretch(input: &[f32], channels: usize, phones: &[[u64; 2]], rate: u32) -> Vec<f32> {
    let ch = channels.max(1);
    let len = input.len() / ch;
    let total = phones.iter().map(|p| p[1] as usize).sum::<usize>();
    if total == 0 {
        return Vec::new();
    }
    let map = TimeMap::new(phones, len);
    let n = ((0.020 * rate as f64).round() as usize) & !1;
    if n < 16 || len < 2 {
        return resample(input, ch, &map, total);
    }
    let hop = n / 2;
    // Half a window of silence each side, so the frames centred on the first and last output
    // samples are centred on the first and last input samples too (clamped into the input,
    // they would read the unit's onset 10 ms late and lose its ending).
    let pad = hop;
    let plen = len + 2 * pad;
    let mut padded = vec![0f32; plen * ch];
    padded[pad * ch..(pad + len) * ch].copy_from_slice(&input[..len * ch]);
    let input = padded.as_slice();
    let len = plen;
    let delta = ((0.006 * rate as f64).round() as usize).min(hop);
    let guide: Vec<f32> = input
        .chunks_exact(ch)
        .map(|f| f.iter().sum::<f32>() / ch as f32)
        .collect();
    let mut energy = vec![0f64; len + 1];
    for (i, &g) in guide.iter().enumerate() {
        energy[i + 1] = energy[i] + (g as f64) * (g as f64);
    }
    let window: Vec<f32> = (0..n)
        .map(|i| 0.5 - 0.5 * (std::f32::consts::TAU * i as f32 / n as f32).cos())
        .collect();
    let max_start = len - n;
    let mut out = vec![0f32; (total + n) * ch];
    let mut wsum = vec![0f32; total + n];
    let mut prev: Option<usize> = None;
    // Frame k covers output [k·hop − hop, k·hop + hop); k = 0 starts half a window early.
    let mut k = 0usize;
    while k * hop < total + hop {
        let center = (k * hop) as f64;
        let ideal = (map.at(center) + pad as f64 - hop as f64)
            .round()
            .clamp(0.0, max_start as f64) as usize;
        let start = match prev {
            None => ideal,
            Some(p) => best_shift(
                &guide,
                &energy,
                (p + hop).min(max_start),
                ideal,
                delta,
                n,
                max_start,
            ),
        };
        prev = Some(start);
        let o0 = k * hop; // output index of window sample 0, shifted by hop
        for (i, &w) in window.iter().enumerate() {
            let Some(o) = (o0 + i).checked_sub(hop) else {
                continue;
            };
            if o >= total {
                break;
            }
            wsum[o] += w;
            let src = (start + i) * ch;
            for c in 0..ch {
                out[o * ch + c] += w * input[src + c];
            }
        }
        k += 1;
    }
    out.truncate(total * ch);
    for (o, w) in out.chunks_exact_mut(ch).zip(&wsum) {
        if *w > 1e-3 {
            o.iter_mut().for_each(|s| *s /= *w);
        }
    }
    out
}

/// The start in `ideal ± delta` whose window best matches the one at `natural`
/// (normalized cross-correlation on the mono guide; ties go to the one nearest `ideal`).
fn best_shift(
    guide: &[f32],
    energy: &[f64],
    natural: usize,
    ideal: usize,
    delta: usize,
    n: usize,
    max_start: usize,
) -> usize {
    let template = &guide[natural..natural + n];
    let lo = ideal.saturating_sub(delta);
    let hi = (ideal + delta).min(max_start);
    let mut best = (f64::NEG_INFINITY, ideal);
    for c in lo..=hi {
        let cand = &guide[c..c + n];
        let dot: f64 = template
            .iter()
            .zip(cand)
            .map(|(a, b)| (*a as f64) * (*b as f64))
            .sum();
        let e = (energy[c + n] - energy[c]).max(1e-12);
        let score = dot / e.sqrt();
        // Ties (silence) go to the position nearest the ideal one.
        if score > best.0 || (score == best.0 && c.abs_diff(ideal) < best.1.abs_diff(ideal)) {
            best = (score, c);
        }
    }
    best.1
}

/// Output position → input position, piecewise linear over the phones.
struct TimeMap {
    /// (output start, input start, input per output) per phone.
    pieces: Vec<(f64, f64, f64)>,
    len: usize,
}

impl TimeMap {
    fn new(phones: &[[u64; 2]], len: usize) -> Self {
        let (mut o, mut i) = (0.0, 0.0);
        let mut pieces = Vec::with_capacity(phones.len());
        for p in phones {
            let r = if p[1] > 0 {
                p[0] as f64 / p[1] as f64
            } else {
                0.0
            };
            if p[1] > 0 {
                pieces.push((o, i, r));
            }
            o += p[1] as f64;
            i += p[0] as f64;
        }
        Self { pieces, len }
    }

    fn at(&self, out: f64) -> f64 {
        let k = self
            .pieces
            .partition_point(|p| p.0 <= out)
            .saturating_sub(1);
        let x = self
            .pieces
            .get(k)
            .map_or(out, |&(o, i, r)| i + (out - o) * r);
        x.clamp(0.0, self.len as f64)
    }
}

/// For inputs shorter than a window: linear interpolation along the map (changes pitch,
/// but only for a few milliseconds of sound).
fn resample(input: &[f32], ch: usize, map: &TimeMap, total: usize) -> Vec<f32> {
    let len = input.len() / ch;
    let mut out = vec![0f32; total * ch];
    if len == 0 {
        return out;
    }
    for o in 0..total {
        let x = map.at(o as f64).min((len - 1) as f64);
        let i0 = x.floor() as usize;
        let i1 = (i0 + 1).min(len - 1);
        let a = (x - i0 as f64) as f32;
        for c in 0..ch {
            out[o * ch + c] = input[i0 * ch + c] * (1.0 - a) + input[i1 * ch + c] * a;
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn tone(freq: f64, rate: u32, secs: f64) -> Vec<f32> {
        (0..(secs * rate as f64) as usize)
            .map(|i| (0.5 * (std::f64::consts::TAU * freq * i as f64 / rate as f64).sin()) as f32)
            .collect()
    }

    /// Frequency by counting rising zero crossings with sub-sample interpolation.
    pub(crate) fn frequency(x: &[f32], rate: u32) -> f64 {
        let mut first = None;
        let mut last = 0.0;
        let mut count = 0usize;
        for i in 1..x.len() {
            if x[i - 1] < 0.0 && x[i] >= 0.0 {
                let t = (i - 1) as f64 + (-x[i - 1] / (x[i] - x[i - 1])) as f64;
                if first.is_none() {
                    first = Some(t);
                } else {
                    count += 1;
                }
                last = t;
            }
        }
        count as f64 * rate as f64 / (last - first.unwrap())
    }

    #[test]
    fn stretched_tone_keeps_its_pitch() {
        for rate in [16_000u32, 44_100] {
            for (freq, factor) in [(200.0, 1.5), (200.0, 0.6), (123.0, 2.0), (310.0, 0.8)] {
                let x = tone(freq, rate, 0.4);
                let n = x.len() as u64;
                let out_len = (n as f64 * factor) as u64;
                let y = stretch(&x, 1, &[[n, out_len]], rate);
                assert_eq!(y.len() as u64, out_len);
                let skip = (0.03 * rate as f64) as usize;
                let f = frequency(&y[skip..y.len() - skip], rate);
                let err = (f - freq).abs() / freq;
                eprintln!(
                    "WSOLA {rate} Hz, {freq} Hz ×{factor}: measured {f:.2} Hz, error {:.3} %",
                    err * 100.0
                );
                assert!(
                    err < 0.01,
                    "{freq} Hz stretched ×{factor} at {rate} Hz came out {f} Hz"
                );
                // A plain resample would have moved the pitch by the factor.
                assert!((f - freq / factor).abs() > 0.05 * freq || (factor - 1.0).abs() < 0.05);
            }
        }
    }

    /// A unit's first and last milliseconds (a stop's burst, say) stay where they are: the
    /// frames at the edges read the input's edges, not half a window inside it.
    #[test]
    fn onset_and_ending_stay_in_place() {
        let rate = 16_000;
        let n = 1600; // 100 ms: a 4 ms burst at each end, silence between
        let burst = 64;
        let mut x = vec![0f32; n];
        for i in 0..burst {
            let s = if i % 2 == 0 { 0.5 } else { -0.5 };
            x[i] = s;
            x[n - 1 - i] = s;
        }
        let energy = |v: &[f32]| v.iter().map(|s| s * s).sum::<f32>();
        let e = energy(&x[..burst]);
        for out in [1600u64, 2000, 1200] {
            let y = stretch(&x, 1, &[[n as u64, out]], rate);
            let m = y.len();
            assert_eq!(m as u64, out);
            let head = energy(&y[..2 * burst]);
            let tail = energy(&y[m - 2 * burst..]);
            assert!(head > 0.6 * e, "onset kept (×{out}): {head} of {e}");
            // (Squeezed, the last frame lands up to a hop off: WSOLA's granularity.)
            if out >= n as u64 {
                assert!(tail > 0.6 * e, "ending kept (×{out}): {tail} of {e}");
            }
        }
    }

    #[test]
    fn phones_get_their_lengths_and_channels_stay_apart() {
        let rate = 16_000;
        // Phone 1: 400 Hz tone on the left only; phone 2: silence. 0.1 s each → 0.2 s, 0.05 s.
        let mut x = Vec::new();
        for s in tone(400.0, rate, 0.1) {
            x.extend([s, 0.0]);
        }
        x.extend(std::iter::repeat_n(0.0, 1600 * 2));
        let y = stretch(&x, 2, &[[1600, 3200], [1600, 800]], rate);
        assert_eq!(y.len(), 4000 * 2);
        let rms = |a: usize, b: usize, c: usize| {
            let v: Vec<f32> = y[a * 2..b * 2].chunks(2).map(|f| f[c]).collect();
            (v.iter().map(|s| s * s).sum::<f32>() / v.len() as f32).sqrt()
        };
        assert!(rms(200, 3000, 0) > 0.3, "tone lasts its 0.2 s");
        assert!(rms(3400, 4000, 0) < 0.01, "then silence");
        assert!(rms(0, 4000, 1) < 1e-6, "right channel stays silent");
    }
}
