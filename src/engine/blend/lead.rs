//! How far the speaker's mouth leads the sound, estimated from the recording itself.
//!
//! Lips move before the sound they shape (anticipatory coarticulation; in a file, also any
//! audio/video offset), so the expression that belongs to a phone shows up a few frames
//! before the aligner's phone interval. Within kept footage that does not matter; at a seam
//! of new words it does: the new mouth shape must start as early as a real one would. The
//! lead is the shift at which the phone labels explain the most of δ's variance (between-
//! phone over total), searched over 0..`MAX_LEAD_S` and refined between frames.

use super::FrameParams;
use crate::engine::search::CorpusPhone;
use rayon::prelude::*;
use std::collections::HashMap;

/// Longest lead considered, seconds.
pub const MAX_LEAD_S: f64 = 0.2;
/// Fewest labelled frames for an estimate.
const MIN_FRAMES: usize = 60;

/// The lead in seconds, or `None` when too few frames have both a phone and a face.
/// `phones` labelled `sp`/`sil` (pauses, excluded or faceless ranges) are not used.
pub fn estimate_visual_lead(
    phones: &[CorpusPhone],
    params: &dyn FrameParams,
    fps: f64,
    frames: u32,
) -> Option<f64> {
    let mut sorted: Vec<&CorpusPhone> = phones.iter().filter(|p| is_speech(&p.label)).collect();
    sorted.sort_by(|a, b| a.start.total_cmp(&b.start));
    let label_at = |t: f64| -> Option<&str> {
        let k = sorted.partition_point(|p| p.start <= t);
        let p = sorted.get(k.checked_sub(1)?)?;
        (t < p.end).then(|| p.label.trim_end_matches(|c: char| c.is_ascii_digit()))
    };
    let max_lag = (MAX_LEAD_S * fps).ceil() as u32;
    // Each lag reads every frame once; the lags are independent, so they run in parallel.
    let scores: Vec<f64> = (0..=max_lag)
        .into_par_iter()
        .map(|lag| explained(params, frames, |j| label_at((j + lag) as f64 / fps)))
        .collect::<Option<Vec<f64>>>()?;
    let (best, _) = scores
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    // Parabola through the best and its neighbours.
    let refine = match (best.checked_sub(1), scores.get(best + 1)) {
        (Some(l), Some(&r)) => {
            let (a, b, c) = (scores[l], scores[best], r);
            let den = a - 2.0 * b + c;
            if den < 0.0 {
                (0.5 * (a - c) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    Some(((best as f64 + refine) / fps).max(0.0))
}

fn is_speech(label: &str) -> bool {
    !matches!(label, "sp" | "sil" | "spn" | "")
}

/// Between-label over total variance of δ across the frames `label(j)` names a phone for;
/// `None` with fewer than `MIN_FRAMES` such frames.
fn explained<'a>(
    params: &dyn FrameParams,
    frames: u32,
    label: impl Fn(u32) -> Option<&'a str>,
) -> Option<f64> {
    let dims = params.dims();
    let mut classes: HashMap<&str, (Vec<f64>, usize)> = HashMap::new();
    let (mut total, mut sq, mut n) = (vec![0.0; dims], 0.0, 0usize);
    for j in 0..frames {
        let (Some(l), Some(e)) = (label(j), params.expression(j)) else {
            continue;
        };
        let c = classes.entry(l).or_insert_with(|| (vec![0.0; dims], 0));
        for (k, &v) in e.iter().enumerate().take(dims) {
            let v = f64::from(v);
            c.0[k] += v;
            total[k] += v;
            sq += v * v;
        }
        c.1 += 1;
        n += 1;
    }
    if n < MIN_FRAMES {
        return None;
    }
    let nf = n as f64;
    let mean_sq: f64 = total.iter().map(|s| (s / nf).powi(2)).sum();
    let var_total = sq / nf - mean_sq;
    let between: f64 = classes
        .values()
        .map(|(s, c)| {
            let cf = *c as f64;
            s.iter().map(|x| (x / cf).powi(2)).sum::<f64>() * cf / nf
        })
        .sum::<f64>()
        - mean_sq;
    Some(between / var_total.max(1e-12))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::blend::ExpressionTrack;

    /// Phones of 3–6 frames with labels in a fixed pseudo-random order (a cycle would make
    /// a one-phone shift a mere relabelling); the face shows each phone's shape `lead`
    /// frames early.
    fn recording(lead: u32) -> (Vec<CorpusPhone>, ExpressionTrack) {
        let fps = 30.0;
        let labels = ["AA1", "M", "IY0", "F", "UW1"];
        let n = 300u32;
        let mut seed = 12345u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (seed >> 16) as usize
        };
        let (mut phones, mut of_frame) = (Vec::new(), Vec::new());
        let mut f = 0u32;
        while f < n + 10 {
            let (label, len) = (next() % labels.len(), 3 + (next() % 4) as u32);
            phones.push(CorpusPhone {
                label: labels[label].into(),
                start: f as f64 / fps,
                end: (f + len) as f64 / fps,
            });
            of_frame.extend(std::iter::repeat_n(label, len as usize));
            f += len;
        }
        let shape = |label: usize| vec![label as f32, (label * label) as f32 * 0.1];
        let frames = (0..n)
            .map(|j| Some(shape(of_frame[(j + lead) as usize])))
            .collect();
        (phones, ExpressionTrack { dims: 2, frames })
    }

    #[test]
    fn the_lead_of_a_face_that_moves_early_is_found() {
        for lead in [0, 2, 3] {
            let (phones, track) = recording(lead);
            let est = estimate_visual_lead(&phones, &track, 30.0, 300).unwrap();
            assert!(
                (est - lead as f64 / 30.0).abs() < 0.5 / 30.0,
                "lead {lead} frames: estimated {est} s"
            );
        }
    }

    #[test]
    fn pauses_and_missing_faces_are_not_evidence() {
        let (mut phones, mut track) = recording(2);
        for p in &mut phones {
            p.label = "sp".into();
        }
        assert_eq!(estimate_visual_lead(&phones, &track, 30.0, 300), None);
        let (phones, _) = recording(2);
        track.frames.iter_mut().for_each(|f| *f = None);
        assert_eq!(estimate_visual_lead(&phones, &track, 30.0, 300), None);
    }
}
