//! The last resort for words the acoustic aligner could not place: espeak-ng says the run of
//! unplaced words, one word at a time (so each word's span in the synthetic speech is known
//! exactly); the synthetic speech and the recording between the run's aligned neighbours are
//! turned into log-mel frames (10 ms, each band normalized to zero mean and unit variance per
//! sequence, so voice and room matter less), and dynamic time warping maps every synthetic
//! word boundary into the recording. Such words get times marked `"timing": "fallback"`, a
//! low confidence and no phones — never shown as confidently aligned.

use ndarray::Array2;
use std::process::{Command, Stdio};

use crate::engine::asr::mel::log_mel;
use crate::engine::media::AudioReader;

/// Confidence given to a word placed by this fallback.
pub const FALLBACK_CONFIDENCE: f32 = 0.05;
/// Longest stretch of recording warped at once (DTW is quadratic in it); the caller splits
/// longer runs. Features beyond it are not read.
pub const MAX_STRETCH_S: f64 = 60.0;
const MAX_FRAMES: usize = (MAX_STRETCH_S * 100.0) as usize;
/// Silence around the synthetic speech (samples, 300 ms).
const PAD: usize = 4800;

/// Spans (seconds, relative to `audio`'s start) for `words` spoken somewhere in `audio`
/// (16 kHz mono); `None` when espeak-ng cannot speak them.
pub fn place(words: &[String], audio: &[f32]) -> Option<Vec<(f64, f64)>> {
    if words.is_empty() {
        return Some(Vec::new());
    }
    let (tts, bounds) = synthesize(words)?;
    let a = normalized(&log_mel(&tts, usize::MAX, 1));
    let b = normalized(&log_mel(audio, MAX_FRAMES, 1));
    let path = dtw(&a, &b);
    let map = |frame: usize| -> f64 {
        let j = path
            .iter()
            .find(|&&(i, _)| i >= frame)
            .or(path.last())
            .map_or(0, |&(_, j)| j);
        j as f64 / 100.0
    };
    let total = audio.len() as f64 / 16_000.0;
    Some(
        bounds
            .iter()
            .map(|&(s, e)| {
                let (s, e) = (map(s).min(total), map(e).min(total));
                (s, e.max(s + 0.01).min(total.max(s + 0.01)))
            })
            .collect(),
    )
}

/// Synthetic speech (16 kHz mono) and each word's span in it (10 ms frames).
type Synthetic = (Vec<f32>, Vec<(usize, usize)>);

/// espeak-ng speech of each word in turn, and each word's frame span in it.
fn synthesize(words: &[String]) -> Option<Synthetic> {
    // Silence before and after, as the recording's stretch between aligned words has.
    let mut speech = vec![0.0; PAD];
    let mut bounds = Vec::new();
    let dir = std::env::temp_dir();
    for (i, w) in words.iter().enumerate() {
        // Unique per call: alignments may run on several threads of one process.
        static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let wav = dir.join(format!(
            "retake-fallback-{}-{call}-{i}.wav",
            std::process::id()
        ));
        let ok = Command::new("espeak-ng")
            .args(["-v", "en-us", "-w"])
            .arg(&wav)
            .arg("--")
            .arg(w)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        let samples = ok
            .then(|| {
                AudioReader::open(&wav, Some(16_000), Some(1))
                    .ok()
                    .flatten()
            })
            .flatten()
            .and_then(|r| r.read_all().ok())
            .map(|a| a.data);
        let _ = std::fs::remove_file(&wav);
        let samples = samples?;
        let start = speech.len() / 160;
        speech.extend_from_slice(trim_silence(&samples));
        bounds.push((start, speech.len() / 160));
        speech.extend(std::iter::repeat_n(0.0, 800));
    }
    speech.extend(std::iter::repeat_n(0.0, PAD));
    Some((speech, bounds))
}

/// `s` without its leading and trailing near-silence (−45 dBFS, 10 ms frames).
fn trim_silence(s: &[f32]) -> &[f32] {
    let loud = |c: &[f32]| c.iter().map(|x| x * x).sum::<f32>() / c.len().max(1) as f32 > 3.2e-5;
    let frames: Vec<bool> = s.chunks(160).map(loud).collect();
    let first = frames.iter().position(|&l| l).unwrap_or(0);
    let last = frames
        .iter()
        .rposition(|&l| l)
        .map_or(frames.len(), |i| i + 1);
    &s[(first * 160).min(s.len())..(last * 160).min(s.len())]
}

/// Frames `[n × bands]`, each band to zero mean and unit variance.
fn normalized(mel: &Array2<f32>) -> Array2<f32> {
    let mut x = mel.t().to_owned();
    for mut band in x.columns_mut() {
        let n = band.len().max(1) as f32;
        let mean = band.sum() / n;
        let sd = (band.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n)
            .sqrt()
            .max(1e-3);
        band.mapv_inplace(|v| (v - mean) / sd);
    }
    x
}

/// Dynamic time warping of `a` onto `b` (rows are frames): the cheapest monotonic path from
/// (0, 0) to the last frames, steps (1,1), (1,0), (0,1), Euclidean frame distance.
fn dtw(a: &Array2<f32>, b: &Array2<f32>) -> Vec<(usize, usize)> {
    let (n, m) = (a.nrows(), b.nrows());
    if n == 0 || m == 0 {
        return vec![(0, 0)];
    }
    let dist = |i: usize, j: usize| -> f32 {
        a.row(i)
            .iter()
            .zip(b.row(j))
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f32>()
            .sqrt()
    };
    let mut cost = vec![f32::INFINITY; n * m];
    for i in 0..n {
        for j in 0..m {
            let d = dist(i, j);
            let best = match (i, j) {
                (0, 0) => 0.0,
                (0, _) => cost[j - 1],
                (_, 0) => cost[(i - 1) * m],
                _ => cost[(i - 1) * m + j - 1]
                    .min(cost[(i - 1) * m + j])
                    .min(cost[i * m + j - 1]),
            };
            cost[i * m + j] = best + d;
        }
    }
    let (mut i, mut j) = (n - 1, m - 1);
    let mut path = vec![(i, j)];
    while i > 0 || j > 0 {
        (i, j) = match (i, j) {
            (0, _) => (0, j - 1),
            (_, 0) => (i - 1, 0),
            _ => {
                let diag = cost[(i - 1) * m + j - 1];
                let up = cost[(i - 1) * m + j];
                let left = cost[i * m + j - 1];
                if diag <= up && diag <= left {
                    (i - 1, j - 1)
                } else if up <= left {
                    (i - 1, j)
                } else {
                    (i, j - 1)
                }
            }
        };
        path.push((i, j));
    }
    path.reverse();
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtw_follows_a_stretched_copy() {
        // b is a with every frame of its second half doubled: the path maps a's frame 15
        // (the middle of the second half) to b's frame 20.
        let a = Array2::from_shape_fn((20, 3), |(i, k)| ((i * (k + 1)) as f32 * 0.4).sin());
        let rows: Vec<usize> = (0..10).chain((10..20).flat_map(|i| [i, i])).collect();
        let b = Array2::from_shape_fn((30, 3), |(j, k)| a[[rows[j], k]]);
        let path = dtw(&a, &b);
        assert_eq!(path.first(), Some(&(0, 0)));
        assert_eq!(path.last(), Some(&(19, 29)));
        let j = path.iter().find(|p| p.0 == 15).map(|p| p.1).unwrap();
        assert!((20..=21).contains(&j), "{j}");
        assert!(path
            .windows(2)
            .all(|w| w[1].0 >= w[0].0 && w[1].1 >= w[0].1));
    }

    #[test]
    fn silence_is_trimmed_from_both_ends() {
        let mut s = vec![0.0f32; 1600];
        s.extend((0..3200).map(|i| (i as f32 * 0.1).sin() * 0.3));
        s.extend(vec![0.0; 800]);
        assert_eq!(trim_silence(&s).len(), 3200);
    }
}
