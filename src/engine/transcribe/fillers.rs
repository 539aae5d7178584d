//! Fillers that are said, not guessed: Whisper leaves "um" and "uh" out of its text, so the
//! sound between aligned words is tested for them. A stretch of voice in a pause (louder than
//! the room by 12 dB and within 25 dB of the speech, at least 150 ms, no aligned word on it)
//! is force-aligned as each hesitation of the aligner's dictionary ("um" AH M, "uh" AH). The
//! candidate that explains the stretch best (goodness of pronunciation × the share of the
//! stretch it covers) is kept when its goodness of pronunciation passes [`MIN_CONFIDENCE`].
//!
//! Works on 16 kHz samples and aligned word times; touches no files. With
//! `RETAKE_TRACE_FILLERS` set, every candidate and its scores are printed to stderr.

use crate::engine::align::{self, AlignedPhone, AlignedWord, ModelPaths};
use crate::engine::asr::windows::frame_levels;
use crate::engine::job::JobContext;
use crate::timeline::Word;

/// Hesitations tried in a voiced pause, as the aligner's dictionary spells them.
pub const CANDIDATES: [&str; 2] = ["um", "uh"];
/// Goodness of pronunciation a filler must reach (the aligner's confidence, 0–1).
pub const MIN_CONFIDENCE: f32 = 0.45;
/// Shortest voiced stretch tested (10 ms frames).
const MIN_FRAMES: usize = 15;
/// Longest: longer voice in a pause is speech the recognizer dropped, not a hesitation.
const MAX_FRAMES: usize = 120;
/// Gaps of quiet frames a stretch may bridge.
const MAX_HOLE: usize = 4;
/// Margin kept from the neighbouring words (their tails and onsets), seconds.
const WORD_MARGIN_S: f64 = 0.06;

/// A hesitation heard between words, aligned on its own (times in the recording's).
#[derive(Debug, Clone, PartialEq)]
pub struct HeardFiller {
    pub word: AlignedWord,
    pub phones: Vec<AlignedPhone>,
    pub start: f64,
    pub end: f64,
    pub confidence: f32,
}

/// Hesitations in the pauses between `spans` (start, end of each aligned word, seconds, in
/// order) of `samples` (16 kHz mono).
pub fn find(samples: &[f32], spans: &[(f64, f64)], model: &ModelPaths) -> Vec<HeardFiller> {
    let levels = frame_levels(samples);
    let Some(threshold) = voice_threshold(&levels, spans) else {
        return Vec::new();
    };
    let total = samples.len() as f64 / 16_000.0;
    let mut gaps = Vec::new();
    let mut prev_end: f64 = 0.0;
    for &(s, e) in spans {
        gaps.push((prev_end, s));
        prev_end = prev_end.max(e);
    }
    gaps.push((prev_end, total));
    let mut out = Vec::new();
    for (g0, g1) in gaps {
        let (g0, g1) = (g0 + WORD_MARGIN_S, g1 - WORD_MARGIN_S);
        if g1 - g0 < MIN_FRAMES as f64 / 100.0 {
            continue;
        }
        let (f0, f1) = (
            (g0 * 100.0).ceil() as usize,
            ((g1 * 100.0) as usize).min(levels.len()),
        );
        for (r0, r1) in voiced_runs(&levels[f0.min(f1)..f1], threshold) {
            let (a, b) = (f0 + r0, f0 + r1);
            let seg_start = ((a as f64 / 100.0) - 0.05).max(g0);
            let seg_end = ((b as f64 / 100.0) + 0.05).min(g1);
            if let Some(f) = best_filler(samples, seg_start, seg_end, model) {
                out.push(f);
            }
        }
    }
    out
}

/// The level above which a frame is voice: 12 dB over the room (10th percentile of all
/// frames) and no more than 25 dB under the speech (90th percentile inside words).
fn voice_threshold(levels: &[f64], spans: &[(f64, f64)]) -> Option<f64> {
    let mut inside: Vec<f64> = spans
        .iter()
        .flat_map(|&(s, e)| {
            let (a, b) = (
                (s * 100.0) as usize,
                ((e * 100.0) as usize).min(levels.len()),
            );
            levels[a.min(b)..b].iter().copied()
        })
        .collect();
    if inside.is_empty() {
        return None;
    }
    let mut all = levels.to_vec();
    let pct = |v: &mut Vec<f64>, p: f64| {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * p) as usize]
    };
    let speech = pct(&mut inside, 0.9);
    let room = pct(&mut all, 0.1);
    Some((room + 12.0).max(speech - 25.0))
}

/// Runs of frames above `threshold` (bridging short holes), `MIN_FRAMES..=MAX_FRAMES` long.
fn voiced_runs(levels: &[f64], threshold: f64) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut start: Option<usize> = None;
    let mut last_loud = 0;
    for (i, &l) in levels.iter().enumerate() {
        if l > threshold {
            if start.is_none() {
                start = Some(i);
            }
            last_loud = i;
        } else if let Some(s) = start {
            if i - last_loud > MAX_HOLE {
                runs.push((s, last_loud + 1));
                start = None;
            }
        }
    }
    if let Some(s) = start {
        runs.push((s, last_loud + 1));
    }
    runs.retain(|&(a, b)| (MIN_FRAMES..=MAX_FRAMES).contains(&(b - a)));
    runs
}

/// The hesitation that fits `[start, end)` best, if it fits well enough.
fn best_filler(samples: &[f32], start: f64, end: f64, model: &ModelPaths) -> Option<HeardFiller> {
    let (a, b) = (
        (start * 16_000.0) as usize,
        ((end * 16_000.0) as usize).min(samples.len()),
    );
    let segment = samples.get(a..b)?;
    let span = (end - start).max(1e-3);
    let trace = std::env::var_os("RETAKE_TRACE_FILLERS").is_some();
    CANDIDATES
        .iter()
        .filter_map(|&text| {
            let mut a =
                align::align(&[Word::untimed(text)], segment, model, &JobContext::silent()).ok()?;
            let mut w = a.words.first().filter(|w| w.aligned)?.clone();
            let (s, e, confidence) = (w.start? + start, w.end? + start, w.confidence?);
            (w.start, w.end) = (Some(s), Some(e));
            let phones = a
                .phones
                .drain(..)
                .filter(|p| p.word == Some(0))
                .map(|p| AlignedPhone {
                    start: p.start + start,
                    end: p.end + start,
                    ..p
                })
                .collect();
            let score = f64::from(confidence) * ((e - s) / span).min(1.0);
            if trace {
                eprintln!("filler? [{start:.2}, {end:.2}] {text} {s:.2}-{e:.2} gop {confidence:.2} score {score:.2}");
            }
            Some((score, HeardFiller { word: w, phones, start: s, end: e, confidence }))
        })
        .filter(|(_, f)| f.end - f.start >= 0.1)
        .max_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, f)| f)
        .filter(|f| f.confidence >= MIN_CONFIDENCE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voiced_runs_bridge_holes_and_drop_clicks_and_speech() {
        let mut l = vec![-70.0; 400];
        l[10..14].fill(-20.0); // a click: too short
        l[50..70].fill(-20.0); // 200 ms of voice with a 30 ms hole
        l[60..63].fill(-70.0);
        l[100..300].fill(-20.0); // 2 s: speech, not a hesitation
        assert_eq!(voiced_runs(&l, -40.0), vec![(50, 70)]);
    }

    #[test]
    fn threshold_sits_between_room_and_speech() {
        let mut l = vec![-70.0; 1000];
        l[100..200].fill(-20.0);
        let t = voice_threshold(&l, &[(1.0, 2.0)]).unwrap();
        assert!((t - -45.0).abs() < 1e-9, "{t}");
        assert!(voice_threshold(&l, &[]).is_none());
    }
}
