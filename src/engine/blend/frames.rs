//! One plan entry per output frame: background by nearest-neighbour retiming of the region's
//! source stretch; expression δ from the source time that the audio plays at that instant
//! (kept phones at rate 1, new phones stretched over their matched corpus phones), linearly
//! interpolated between source frames and cross-faded over the seam length at every seam;
//! over new words blended with the speaker's mouth model's prediction (see `mouth_model`),
//! with the motion the averaging takes away given back (`restore_articulation`).
//! Outside edited regions frames are the source frames, untouched.
//!
//! Must not read media; refuses (names the time range) when an edited region needs a
//! source frame without a face.

use super::layout::{Env, Layout, SpanKind};
use super::mouth_model::PhoneTimeline;
use super::regions::Reg;
use super::{FrameParams, PlanError};
use std::sync::Arc;

use crate::timeline::plan::{Expression, PlanFrame, RegionKind};
use crate::timeline::{FrameIndex, Rational};

/// A linear piece of the expression time map: output `out0..out1` (seconds) plays source
/// time `src0 + (t - out0) · rate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct MapPiece {
    pub out0: f64,
    pub out1: f64,
    pub src0: f64,
    pub rate: f64,
}

impl MapPiece {
    fn at(&self, t: f64) -> f64 {
        self.src0 + (t - self.out0) * self.rate
    }

    fn src1(&self) -> f64 {
        self.at(self.out1)
    }
}

/// The expression time map of the whole output.
pub(super) fn time_map(lay: &Layout, rate: f64) -> Vec<MapPiece> {
    let mut out: Vec<MapPiece> = Vec::new();
    for s in &lay.spans {
        let o = s.out_start as f64 / rate;
        match &s.kind {
            SpanKind::Source { src_start } => out.push(MapPiece {
                out0: o,
                out1: s.out_end() as f64 / rate,
                src0: *src_start as f64 / rate,
                rate: 1.0,
            }),
            SpanKind::Voice { phones, .. } => {
                let mut t = o;
                for p in phones {
                    let d = p.out_len as f64 / rate;
                    let piece = match &p.corpus {
                        Some((_, r)) if d > 0.0 => MapPiece {
                            out0: t,
                            out1: t + d,
                            src0: r.start as f64 / rate,
                            rate: (r.end - r.start) as f64 / rate / d,
                        },
                        // No partner: hold the previous phone's last source time.
                        _ => MapPiece {
                            out0: t,
                            out1: t + d,
                            src0: out.last().map_or(0.0, MapPiece::src1),
                            rate: 0.0,
                        },
                    };
                    if d > 0.0 {
                        out.push(piece);
                    }
                    t += d;
                }
            }
        }
    }
    out
}

/// The expression time map for a mouth that leads the sound by `lead` seconds: the mouth at
/// output time t is the corpus mouth `lead` before the source instant that plays at t + lead
/// (every piece moved `lead` earlier in both output and source time; the last piece extended
/// to the end). Within a piece at rate 1 nothing changes; a seam (a jump to another corpus
/// range) comes `lead` earlier, with the lead-in the corpus showed before that range.
pub(super) fn led(map: &[MapPiece], lead: f64) -> Vec<MapPiece> {
    if lead <= 0.0 {
        return map.to_vec();
    }
    let mut out: Vec<MapPiece> = map
        .iter()
        .map(|m| MapPiece {
            out0: m.out0 - lead,
            out1: m.out1 - lead,
            src0: m.src0 - lead,
            rate: m.rate,
        })
        .collect();
    if let Some(last) = out.last_mut() {
        last.out1 += lead;
    }
    out
}

/// How far from new words (beyond the mouth model's fade) the output phones are listed:
/// as far as the model reads from a frame it predicts ([`super::mouth_model::REACH_S`]),
/// plus a frame's rounding to spare, so listing farther ones changes nothing.
pub(super) const PHONES_MARGIN_S: f64 = super::mouth_model::REACH_S + 0.05;

/// The phones of the output near new words, in output seconds (kept source phones moved
/// with their span, query phones of new words at their planned lengths), and the output
/// intervals of new words. Only phones within `margin` seconds of new words are listed
/// (an hour's 100 k phones are not copied per keystroke).
pub(super) fn output_phones(
    env: &Env<'_>,
    lay: &Layout,
    margin: f64,
) -> (PhoneTimeline, Vec<[f64; 2]>) {
    let rate = env.clip.sample_rate as f64;
    let mut timeline = PhoneTimeline::default();
    let voice: Vec<[f64; 2]> = lay
        .spans
        .iter()
        .filter(|s| matches!(s.kind, SpanKind::Voice { .. }))
        .map(|s| [s.out_start as f64 / rate, s.out_end() as f64 / rate])
        .collect();
    // The output times phones are listed for: new words widened by `margin`, merged.
    let mut near: Vec<[f64; 2]> = Vec::with_capacity(voice.len());
    for v in &voice {
        let w = [v[0] - margin, v[1] + margin];
        match near.last_mut() {
            Some(last) if w[0] <= last[1] => last[1] = last[1].max(w[1]),
            _ => near.push(w),
        }
    }
    let phones = &env.clip.phones;
    for s in &lay.spans {
        let (o0, o1) = (s.out_start as f64 / rate, s.out_end() as f64 / rate);
        match &s.kind {
            SpanKind::Source { src_start } => {
                let s0 = *src_start as f64 / rate;
                let s1 = s0 + (o1 - o0);
                // Source phones of this span inside a near window, each once.
                let mut from = 0usize;
                for w in near.iter().filter(|w| w[0] < o1 && w[1] > o0) {
                    let (w0, w1) = (s0 + (w[0].max(o0) - o0), s0 + (w[1].min(o1) - o0));
                    let mut i = phones.partition_point(|p| p.start < w0).max(from);
                    while i > from && phones[i - 1].end > w0 {
                        i -= 1;
                    }
                    while let Some(p) = phones.get(i).filter(|p| p.start < w1) {
                        if p.end > s0 && p.start < s1 {
                            timeline.push(
                                o0 + p.start.max(s0) - s0,
                                o0 + p.end.min(s1) - s0,
                                &p.label,
                            );
                        }
                        i += 1;
                    }
                    from = i;
                }
            }
            SpanKind::Voice { phones, .. } => {
                let mut t = o0;
                for p in phones {
                    let d = p.out_len as f64 / rate;
                    timeline.push(t, t + d, &p.label);
                    t += d;
                }
            }
        }
    }
    timeline.sort();
    (timeline, voice)
}

/// The mouth model's weight at output time `t`: `full` over new words, fading linearly to 0
/// over `fade` seconds on either side.
fn model_weight(voice: &[[f64; 2]], t: f64, full: f64, fade: f64) -> f32 {
    let ramp = voice
        .iter()
        .map(|v| {
            let d = (v[0] - t).max(t - v[1]).max(0.0);
            (1.0 - d / fade.max(1e-6)).max(0.0)
        })
        .fold(0.0, f64::max);
    (full.clamp(0.0, 1.0) * ramp) as f32
}

/// Expression at a continuous source time, linearly interpolated; `Err(frame)` names a
/// frame without a face.
fn expression_at(
    params: &dyn FrameParams,
    s: f64,
    fps: f64,
    frames: u32,
    out: &mut [f32],
) -> Result<(), u32> {
    let last = frames.saturating_sub(1);
    let x = (s * fps).clamp(0.0, last as f64);
    let f0 = x.floor() as u32;
    let f1 = (f0 + 1).min(last);
    let a = (x - f0 as f64) as f32;
    let e0 = params.expression(f0).ok_or(f0)?;
    let e1 = params.expression(f1).ok_or(f1)?;
    for ((o, &v0), &v1) in out.iter_mut().zip(e0).zip(e1) {
        *o = v0 + (v1 - v0) * a;
    }
    Ok(())
}

/// All output frames at `fps`.
pub(super) fn frames(
    env: &Env<'_>,
    lay: &Layout,
    regs: &[Reg],
    fps: Rational,
    params: Option<&dyn FrameParams>,
) -> Result<Vec<PlanFrame>, PlanError> {
    let clip = env.clip;
    let rate = clip.sample_rate as f64;
    let src_fps = clip.fps.as_f64();
    let last = clip.frames.saturating_sub(1);
    let n = frame_count(lay.total, clip.sample_rate, fps);
    let audio_map = time_map(lay, rate);
    let map = led(&audio_map, env.options.visual_lead_s.unwrap_or(0.0));
    let dims = params.map_or(0, |p| p.dims());
    let out_dt = fps.den as f64 / fps.num.max(1) as f64;
    let natural = params.and_then(|p| natural_steps(p, clip.frames));
    // Seams: output times where the map jumps by more than half a source frame, each with
    // the half-length of its cross-fade: at least `seam_s / 2`, longer when the expressions on
    // the two sides differ by more than natural motion could cover in that time, so no step
    // of the fade is larger than the clip's own large steps (sec. 3.4's blending, sized).
    let mut scratch = (vec![0f32; dims], vec![0f32; dims]);
    let seams: Vec<(f64, usize, f64)> = map
        .windows(2)
        .enumerate()
        .filter(|(_, w)| (w[0].src1() - w[1].src0).abs() > 0.5 / src_fps)
        .map(|(i, w)| {
            let b = w[0].out1;
            let mut h = env.options.seam_s / 2.0;
            if let (Some(pr), Some((median, p99)), true) = (params, natural, h > 0.0) {
                let (l, r) = (&mut scratch.0, &mut scratch.1);
                let both = expression_at(pr, map[i].at(b).max(0.0), src_fps, clip.frames, l)
                    .and_then(|_| {
                        expression_at(pr, map[i + 1].at(b).max(0.0), src_fps, clip.frames, r)
                    });
                if both.is_ok() {
                    let jump = distance(l, r);
                    // Half the gap between a typical and a large natural step: the fade plus the
                    // motion on both sides stays below the large steps.
                    let room = ((p99 - median) / 2.0).max(1e-6);
                    let steps = (jump / room).ceil().min(MAX_SEAM_S / out_dt);
                    h = h.max(steps * out_dt / 2.0);
                }
            }
            (b, i, h)
        })
        .collect();
    let mouth = env
        .mouth
        .filter(|m| m.dims() == dims && env.options.mouth_model > 0.0);
    let (phones_out, voice_out) = match mouth {
        Some(_) => output_phones(env, lay, env.options.seam_s + PHONES_MARGIN_S),
        None => Default::default(),
    };
    let nearest = |s: f64| FrameIndex(((s * src_fps).round().max(0.0) as u32).min(last));
    let mut out = Vec::with_capacity(n);
    let mut piece = 0usize;
    let mut audio_piece = 0usize;
    let mut reg = 0usize;
    let mut faceless: Option<u32> = None;
    let mut tmp = vec![0f32; dims];
    let mut matched: Vec<Matched> = Vec::new();
    for k in 0..n {
        let t = k as f64 * fps.den as f64 / fps.num as f64;
        let p = t * rate;
        while reg + 1 < regs.len() && p >= regs[reg].out.end as f64 {
            reg += 1;
        }
        while piece + 1 < map.len() && t >= map[piece].out1 {
            piece += 1;
        }
        while audio_piece + 1 < audio_map.len() && t >= audio_map[audio_piece].out1 {
            audio_piece += 1;
        }
        let r = &regs[reg];
        let src_t = map.get(piece).map_or(t, |m| m.at(t));
        if r.kind == RegionKind::Copy {
            let bg = nearest(audio_map.get(audio_piece).map_or(t, |m| m.at(t)));
            let expression = params
                .and_then(|pr| pr.shared_expression(bg.0))
                .unwrap_or_else(|| Expression::from([]));
            out.push(PlanFrame {
                background: bg,
                region: None,
                seam_weight: 0.0,
                expression,
            });
            continue;
        }
        let region_id = reg as u32;
        let len = (r.out.end - r.out.start).max(1) as f64;
        let u = ((p - r.out.start as f64) / len).clamp(0.0, 1.0);
        let bsrc = r.src.start as f64 + u * (r.src.end - r.src.start) as f64;
        let bg = nearest(bsrc / rate);
        let seam = seams
            .iter()
            .filter(|(b, _, h)| (t - b).abs() < *h)
            .min_by(|a, b| (t - a.0).abs().total_cmp(&(t - b.0).abs()));
        let seam_weight = seam.map_or(0.0, |(b, _, h)| (1.0 - (t - b).abs() / h) as f32);
        let mut expression = Vec::new();
        if let Some(pr) = params {
            if pr.expression(bg.0).is_none() {
                faceless.get_or_insert(bg.0);
            }
            expression = vec![0f32; dims];
            let res = match seam {
                None => expression_at(pr, src_t, src_fps, clip.frames, &mut expression),
                Some(&(b, i, h)) => {
                    let w = ((t - (b - h)) / (2.0 * h)).clamp(0.0, 1.0) as f32;
                    let left = map[i].at(t).max(0.0);
                    let right = map[i + 1].at(t).max(0.0);
                    expression_at(pr, left, src_fps, clip.frames, &mut expression).and_then(|_| {
                        expression_at(pr, right, src_fps, clip.frames, &mut tmp)?;
                        for (e, r) in expression.iter_mut().zip(&tmp) {
                            *e = *e * (1.0 - w) + r * w;
                        }
                        Ok(())
                    })
                }
            };
            if let Err(f) = res {
                faceless.get_or_insert(f);
            }
            let w = model_weight(&voice_out, t, env.options.mouth_model, env.options.seam_s);
            if let (Some(m), true) = (mouth, w > 0.0) {
                matched.push((out.len(), w, expression.clone()));
                m.predict(&phones_out, t, &mut tmp);
                for (e, p) in expression.iter_mut().zip(&tmp) {
                    *e += (p - *e) * w;
                }
            }
        }
        out.push(PlanFrame {
            background: bg,
            region: Some(region_id),
            seam_weight: seam_weight.clamp(0.0, 1.0),
            expression: expression.into(),
        });
    }
    if let (Some(f), Some(pr)) = (faceless, params) {
        return Err(no_face(pr, f, clip.frames, src_fps));
    }
    restore_articulation(&mut out, &matched, env.options.mouth_model as f32);
    Ok(out)
}

/// A frame the mouth model weighs in on: output frame, model weight, the matched frames' δ.
type Matched = (usize, f32, Vec<f32>);

/// Averaging two estimates of the mouth shrinks its motion: over each run of frames the
/// model weighs in on, every δ dimension's deviation from the run's mean is scaled back up
/// to the spread the matched frames alone have there (never down, at most [`MAX_GAIN`]),
/// in proportion to the model's weight, so it fades out with it into kept footage.
fn restore_articulation(out: &mut [PlanFrame], matched: &[Matched], full: f32) {
    let mut start = 0;
    while start < matched.len() {
        let mut end = start + 1;
        while end < matched.len() && matched[end].0 == matched[end - 1].0 + 1 {
            end += 1;
        }
        let run = &matched[start..end];
        start = end;
        let dims = run[0].2.len();
        if run.len() < 3 || full <= 0.0 || run.iter().any(|m| out[m.0].expression.len() != dims) {
            continue;
        }
        let n = run.len() as f64;
        for d in 0..dims {
            let stats = |v: &dyn Fn(&Matched) -> f64| {
                let mean = run.iter().map(v).sum::<f64>() / n;
                let var = run.iter().map(|m| (v(m) - mean).powi(2)).sum::<f64>() / n;
                (mean, var.sqrt())
            };
            let (_, sm) = stats(&|m| f64::from(m.2[d]));
            let (mb, sb) = stats(&|m| f64::from(out[m.0].expression[d]));
            if sb <= 1e-9 {
                continue;
            }
            let gain = (sm / sb).clamp(1.0, MAX_GAIN);
            for m in run {
                let g = 1.0 + (gain - 1.0) * f64::from(m.1 / full).min(1.0);
                // Edited frames' vectors were made for this plan alone (unique).
                if let Some(e) = Arc::get_mut(&mut out[m.0].expression) {
                    e[d] = (mb + (f64::from(e[d]) - mb) * g) as f32;
                }
            }
        }
    }
}

/// Largest gain [`restore_articulation`] applies.
const MAX_GAIN: f64 = 1.5;

/// Longest expression cross-fade at a seam, seconds.
const MAX_SEAM_S: f64 = 0.4;

fn distance(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Median and 99th percentile of the frame-to-frame change of δ over the source's
/// consecutive tracked frames (`None` with fewer than 10 such steps).
fn natural_steps(params: &dyn FrameParams, frames: u32) -> Option<(f64, f64)> {
    let mut steps: Vec<f64> = (1..frames)
        .filter_map(|i| Some(distance(params.expression(i - 1)?, params.expression(i)?)))
        .collect();
    if steps.len() < 10 {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    let at = |q: f64| steps[((steps.len() - 1) as f64 * q) as usize];
    Some((at(0.5), at(0.99)))
}

/// The error naming the run of faceless frames around `f`.
fn no_face(params: &dyn FrameParams, f: u32, frames: u32, fps: f64) -> PlanError {
    let mut first = f;
    while first > 0 && params.expression(first - 1).is_none() {
        first -= 1;
    }
    let mut last = f;
    while last + 1 < frames && params.expression(last + 1).is_none() {
        last += 1;
    }
    PlanError::NoFace {
        first,
        last,
        start_s: first as f64 / fps,
        end_s: (last + 1) as f64 / fps,
    }
}

/// Output frames for `samples` of audio: the nearest whole number.
pub(super) fn frame_count(samples: u64, rate: u32, fps: Rational) -> usize {
    let num = samples as u128 * fps.num as u128;
    let den = rate.max(1) as u128 * fps.den as u128;
    ((2 * num + den) / (2 * den)) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mouth_model_weighs_in_over_new_words_only_and_fades_out() {
        let voice = [[1.0, 2.0]];
        assert_eq!(model_weight(&voice, 1.5, 0.5, 0.1), 0.5);
        assert_eq!(model_weight(&voice, 1.0, 0.5, 0.1), 0.5);
        assert!((model_weight(&voice, 2.05, 0.5, 0.1) - 0.25).abs() < 1e-6);
        assert!((model_weight(&voice, 0.95, 0.5, 0.1) - 0.25).abs() < 1e-6);
        assert_eq!(model_weight(&voice, 2.2, 0.5, 0.1), 0.0);
        assert_eq!(model_weight(&voice, 0.5, 0.5, 0.1), 0.0);
        assert_eq!(model_weight(&[], 1.5, 0.5, 0.1), 0.0);
        assert_eq!(model_weight(&voice, 1.5, 0.0, 0.1), 0.0);
    }

    fn frame(e: Vec<f32>) -> PlanFrame {
        PlanFrame {
            background: FrameIndex(0),
            region: Some(0),
            seam_weight: 0.0,
            expression: e.into(),
        }
    }

    #[test]
    fn the_blend_gets_back_the_spread_of_the_matched_frames() {
        // Matched frames swing ±1 (dim 0) and ±0.1 (dim 1); the blend swings half as much
        // in dim 0 and more than the matched frames in dim 1.
        let swing = [1.0f32, -1.0, 1.0, -1.0, 1.0, -1.0];
        let matched: Vec<Matched> = swing
            .iter()
            .enumerate()
            .map(|(k, &v)| (k + 1, 0.5, vec![v, 0.1 * v]))
            .collect();
        let mut out: Vec<PlanFrame> = std::iter::once(frame(vec![9.0, 9.0]))
            .chain(swing.iter().map(|&v| frame(vec![2.0 + 0.5 * v, 0.3 * v])))
            .collect();
        restore_articulation(&mut out, &matched, 0.5);
        for (k, &v) in swing.iter().enumerate() {
            let e = &out[k + 1].expression;
            // Dim 0: gain 1.5 at most (2× would be needed), around the run's mean 2.
            assert!((e[0] - (2.0 + 0.75 * v)).abs() < 1e-5, "{e:?}");
            // Dim 1 is never scaled down.
            assert!((e[1] - 0.3 * v).abs() < 1e-6, "{e:?}");
        }
        // Frames outside the run are untouched.
        assert_eq!(*out[0].expression, [9.0, 9.0]);
        // Where the model's weight fades, so does the gain.
        let mut faded: Vec<Matched> = matched.clone();
        faded[0].1 = 0.0;
        let mut out2: Vec<PlanFrame> = std::iter::once(frame(vec![9.0, 9.0]))
            .chain(swing.iter().map(|&v| frame(vec![2.0 + 0.5 * v, 0.3 * v])))
            .collect();
        restore_articulation(&mut out2, &faded, 0.5);
        assert!((out2[1].expression[0] - 2.5).abs() < 1e-5);
        assert!((out2[2].expression[0] - (2.0 - 0.75)).abs() < 1e-5);
    }

    #[test]
    fn a_lead_moves_a_seam_earlier_and_keeps_each_side_in_step() {
        // 0..1 s plays source 5..6 s, then 1..2 s plays source 20..21 s (a seam at 1 s).
        let map = [
            MapPiece {
                out0: 0.0,
                out1: 1.0,
                src0: 5.0,
                rate: 1.0,
            },
            MapPiece {
                out0: 1.0,
                out1: 2.0,
                src0: 20.0,
                rate: 1.0,
            },
        ];
        let led = led(&map, 0.1);
        let at = |t: f64| {
            led.iter()
                .find(|m| t < m.out1)
                .map(|m| m.at(t))
                .unwrap_or(f64::NAN)
        };
        // Away from the seam, the same source instants as without the lead.
        assert!((at(0.5) - 5.5).abs() < 1e-9);
        assert!((at(1.5) - 20.5).abs() < 1e-9);
        // The seam comes 0.1 s sooner, with what the corpus showed before its range.
        assert!((at(0.85) - 5.85).abs() < 1e-9);
        assert!((at(0.95) - 19.95).abs() < 1e-9);
        // The map still covers the whole output.
        assert!((at(1.99) - 20.99).abs() < 1e-9);
        assert_eq!(super::led(&map, 0.0), map.to_vec());
    }
}
