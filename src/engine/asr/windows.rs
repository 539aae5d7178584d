//! Cutting a recording into the ≤ 30 s windows Whisper reads: each cut falls in the quietest
//! stretch (300 ms, by RMS energy) of the last third of a window, so words are not split,
//! and stretches without sound are found so that they are never sent to the model (it
//! invents words for silence). Pure arithmetic on 16 kHz samples.

use super::mel::SAMPLE_RATE;

/// The longest window (Whisper's input length).
pub const MAX_WINDOW_S: f64 = 30.0;
/// Cuts are searched from this far into a window.
const MIN_CUT_S: f64 = 20.0;
/// Energy frame: 10 ms.
const FRAME: usize = SAMPLE_RATE / 100;
/// Frames averaged when looking for a quiet place to cut (300 ms).
const QUIET_SPAN: usize = 30;
/// Below this level (dBFS) a frame is silent whatever the recording's noise floor.
const SILENCE_DBFS: f64 = -60.0;

/// A span of samples `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub start: usize,
    pub end: usize,
}

impl Window {
    pub fn start_s(&self) -> f64 {
        self.start as f64 / SAMPLE_RATE as f64
    }
    pub fn end_s(&self) -> f64 {
        self.end as f64 / SAMPLE_RATE as f64
    }
}

/// RMS level of each 10 ms frame in dBFS.
pub fn frame_levels(samples: &[f32]) -> Vec<f64> {
    samples
        .chunks(FRAME)
        .map(|c| {
            let ms = c.iter().map(|&s| (s as f64) * (s as f64)).sum::<f64>() / c.len() as f64;
            10.0 * ms.max(1e-12).log10()
        })
        .collect()
}

/// Windows covering `samples`, each at most 30 s, cut in quiet places; windows that hold
/// nothing above [`SILENCE_DBFS`] are left out.
pub fn plan(samples: &[f32]) -> Vec<Window> {
    let levels = frame_levels(samples);
    let max_frames = (MAX_WINDOW_S * 100.0) as usize;
    let min_cut = (MIN_CUT_S * 100.0) as usize;
    let mut out = Vec::new();
    let mut start = 0usize;
    while start < levels.len() {
        let end = if levels.len() - start <= max_frames {
            levels.len()
        } else {
            quietest(
                &levels,
                start + min_cut,
                start + max_frames - QUIET_SPAN / 2,
            )
        };
        if levels[start..end].iter().any(|&l| l > SILENCE_DBFS) {
            out.push(Window {
                start: start * FRAME,
                end: (end * FRAME).min(samples.len()),
            });
        }
        start = end;
    }
    out
}

/// The frame in `[from, to)` at the centre of the quietest [`QUIET_SPAN`]; later ones win ties
/// (longer windows, fewer cuts).
fn quietest(levels: &[f64], from: usize, to: usize) -> usize {
    let half = QUIET_SPAN / 2;
    let mut best = (f64::INFINITY, to);
    for c in from..to {
        let lo = c.saturating_sub(half);
        let hi = (c + half).min(levels.len());
        let mean = levels[lo..hi].iter().sum::<f64>() / (hi - lo).max(1) as f64;
        if mean <= best.0 {
            best = (mean, c);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone(seconds: f64) -> Vec<f32> {
        (0..(seconds * SAMPLE_RATE as f64) as usize)
            .map(|i| (i as f32 * 0.05).sin() * 0.3)
            .collect()
    }

    #[test]
    fn short_audio_is_one_window_and_silence_none() {
        assert_eq!(
            plan(&tone(12.0)),
            vec![Window {
                start: 0,
                end: 12 * SAMPLE_RATE
            }]
        );
        assert!(plan(&vec![0.0; 40 * SAMPLE_RATE]).is_empty());
    }

    #[test]
    fn long_audio_is_cut_in_its_pauses() {
        // 25 s of sound, a 1 s pause, 25 s of sound, a pause, 10 s.
        let mut s = tone(25.0);
        s.extend(vec![0.0; SAMPLE_RATE]);
        s.extend(tone(25.0));
        s.extend(vec![0.0; SAMPLE_RATE]);
        s.extend(tone(10.0));
        let w = plan(&s);
        assert_eq!(w.len(), 3, "{w:?}");
        assert_eq!(w[0].start, 0);
        assert!((25.0..26.0).contains(&w[0].end_s()), "{w:?}");
        assert!((51.0..52.0).contains(&w[1].end_s()), "{w:?}");
        assert_eq!(w[2].end, s.len());
        for pair in w.windows(2) {
            assert_eq!(pair[0].end, pair[1].start);
        }
        assert!(w.iter().all(|w| w.end_s() - w.start_s() <= MAX_WINDOW_S));
    }
}
