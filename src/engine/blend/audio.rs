//! The plan's audio pieces and the assembled [`Plan`]: one piece per span (kept source
//! audio, or own-voice units made of the matched corpus phones, joined in a phone's middle
//! where the recording allows), equal-power cross-fades
//! at every join (the source side reads on past its cut; own voice is never extended beyond
//! its corpus ranges), own voice matched in loudness to the kept audio around it, and the
//! tail padded or trimmed to a whole number of frames.
//!
//! Must not render samples (that is `voice`).

use std::ops::Range;

use super::layout::{Env, Layout, SpanKind, VoicePhone};
use super::regions::Reg;
use super::FrameParams;
use crate::engine::voice;
use crate::timeline::plan::{
    audio_samples_for_frames, AudioPiece, AudioSource, MatchedRange, Plan, PlanFrame, Region,
    VoiceUnit,
};
use crate::timeline::Rational;

/// A run of consecutive corpus phones on its way to a [`VoiceUnit`], with the corpus
/// phones around it that are the new words' neighbour phones ([`VoicePhone::around`]).
struct Run {
    unit: VoiceUnit,
    before: Option<Range<u64>>,
    after: Option<Range<u64>>,
}

/// Own-voice units: runs of phones whose sounds ([`VoicePhone::sound`], else the mouth's
/// match) are consecutive corpus phones. A phone without a partner lengthens the phone
/// before it (or after it, at the start). Joins move into a phone's middle where the
/// recording allows ([`mid_phone_join`]).
fn units(phones: &[VoicePhone]) -> Vec<VoiceUnit> {
    let mut runs: Vec<Run> = Vec::new();
    let mut last_corpus: Option<usize> = None;
    let mut pending = 0u64;
    let mut gap = false;
    for p in phones {
        match p.sound.as_ref().or(p.corpus.as_ref()) {
            Some((c, r)) => {
                let src_len = r.end.saturating_sub(r.start);
                let out = p.out_len + std::mem::take(&mut pending);
                let around = if p.sound.is_some() {
                    p.around.clone()
                } else {
                    [None, None]
                };
                match runs.last_mut() {
                    Some(run) if last_corpus.is_some_and(|l| l + 1 == *c) && !gap => {
                        run.unit.phones.push([src_len, out]);
                        run.after = around[1].clone();
                    }
                    _ => {
                        let [before, after] = around;
                        runs.push(Run {
                            unit: VoiceUnit {
                                source_start: r.start,
                                phones: vec![[src_len, out]],
                            },
                            before: if gap { None } else { before },
                            after,
                        });
                    }
                }
                last_corpus = Some(*c);
                gap = false;
            }
            None => {
                gap = true;
                match runs.last_mut() {
                    Some(run) => {
                        run.after = None;
                        if let Some(last) = run.unit.phones.last_mut() {
                            last[1] += p.out_len;
                        }
                    }
                    None => pending += p.out_len,
                }
            }
        }
    }
    for i in 1..runs.len() {
        let (l, r) = runs.split_at_mut(i);
        let (a, b) = (&mut l[i - 1], &mut r[0]);
        mid_phone_join(a, b);
    }
    let mut units: Vec<VoiceUnit> = runs.into_iter().map(|r| r.unit).collect();
    // Zero-length source phones cannot be stretched; give their time to a neighbour.
    for u in &mut units {
        let mut carry = 0;
        for ph in u.phones.iter_mut() {
            if ph[0] == 0 {
                carry += std::mem::take(&mut ph[1]);
            } else {
                ph[1] += std::mem::take(&mut carry);
            }
        }
        if carry > 0 {
            if let Some(ph) = u.phones.iter_mut().rev().find(|p| p[0] > 0) {
                ph[1] += carry;
            }
        }
        u.phones.retain(|p| p[0] > 0 || p[1] > 0);
    }
    units.retain(|u| u.source_len() > 0);
    units
}

/// Moves the join between runs `a` and `b` from the aligner's phone boundary into the
/// middle of a phone, where the sound is steady: when the recording continues `a`'s last
/// phone with the phoneme `b` starts with, `a` reads on into that phone and `b` starts
/// in its own first phone's middle; else, when the recording has `a`'s last phoneme just
/// before `b`, `b` starts inside that one and `a` ends in its last phone's middle. The
/// extension is stretched at the rate of the phone it extends, and the other side gives up
/// the same output time, so every phone keeps its output length in total.
fn mid_phone_join(a: &mut Run, b: &mut Run) {
    let (Some(&[src_a, out_a]), Some(&[src_b, out_b])) =
        (a.unit.phones.last(), b.unit.phones.first())
    else {
        return;
    };
    if src_a == 0 || out_a == 0 || src_b == 0 || out_b == 0 {
        return;
    }
    if let Some(next) = a.after.as_ref() {
        // `a` reads on into `next` (the phoneme of `b`'s first phone) for up to half of
        // `b`'s first phone's output.
        let room = next.end.saturating_sub(next.start) * 6 / 10;
        let s1 = ((out_b / 2) as f64 * src_a as f64 / out_a as f64).min(room as f64);
        let h = (s1 * out_a as f64 / src_a as f64).round() as u64;
        let s1 = s1.round() as u64;
        let skip = ((h as f64 * src_b as f64 / out_b as f64).round() as u64).min(src_b - 1);
        if h > 0 && s1 > 0 && h < out_b {
            if let (Some(la), Some(fb)) = (a.unit.phones.last_mut(), b.unit.phones.first_mut()) {
                *la = [src_a + s1, out_a + h];
                *fb = [src_b - skip, out_b - h];
                b.unit.source_start += skip;
            }
            return;
        }
    }
    if let Some(prev) = b.before.as_ref() {
        // `b` starts inside `prev` (the phoneme of `a`'s last phone), taking up to half of
        // `a`'s last phone's output.
        let room = prev.end.saturating_sub(prev.start) * 6 / 10;
        let s1 = ((out_a / 2) as f64 * src_b as f64 / out_b as f64).min(room as f64);
        let h = (s1 * out_b as f64 / src_b as f64).round() as u64;
        let s1 = (s1.round() as u64).min(b.unit.source_start);
        let cut = ((h as f64 * src_a as f64 / out_a as f64).round() as u64).min(src_a - 1);
        if h > 0 && s1 > 0 && h < out_a {
            if let (Some(la), Some(fb)) = (a.unit.phones.last_mut(), b.unit.phones.first_mut()) {
                *la = [src_a - cut, out_a - h];
                *fb = [src_b + s1, out_b + h];
                b.unit.source_start -= s1;
            }
        }
    }
}

/// Builds the plan from its parts.
pub(super) fn assemble(
    env: &Env<'_>,
    lay: Layout,
    regs: Vec<Reg>,
    frames: Vec<PlanFrame>,
    fps: Rational,
    params: Option<&dyn FrameParams>,
) -> Plan {
    let clip = env.clip;
    let rate = clip.sample_rate;
    let fade = (env.options.audio_fade_s * rate as f64).round() as u64;
    let mut pieces: Vec<AudioPiece> = Vec::new();
    let mut matches_by_out: Vec<(u64, Vec<MatchedRange>)> = Vec::new();
    for s in &lay.spans {
        let source = match &s.kind {
            SpanKind::Source { src_start } => AudioSource::Source { start: *src_start },
            SpanKind::Voice {
                phones,
                matches,
                take: Some((take, start)),
            } => {
                matches_by_out.push((s.out_start, matched(phones, matches, s.out_start, rate)));
                AudioSource::Take {
                    take: *take,
                    start: *start,
                }
            }
            SpanKind::Voice {
                phones,
                matches,
                take: None,
            } => {
                matches_by_out.push((s.out_start, matched(phones, matches, s.out_start, rate)));
                let units = units(phones);
                if units.is_empty() {
                    AudioSource::Silence
                } else {
                    AudioSource::OwnVoice {
                        units,
                        join: fade.min(u32::MAX as u64) as u32,
                    }
                }
            }
        };
        let gain = match &source {
            AudioSource::OwnVoice { units, .. } => {
                let around = surroundings(&lay, s.out_start, s.out_end(), rate as u64);
                let own: Vec<Range<u64>> = units
                    .iter()
                    .map(|u| u.source_start..u.source_start + u.source_len())
                    .collect();
                voice::loudness_gain(env.mono, &around, &own)
            }
            AudioSource::Take { take, start } => {
                let around = surroundings(&lay, s.out_start, s.out_end(), rate as u64);
                match env.voice.iter().find(|v| v.take == *take) {
                    Some(v) => {
                        let mono = voice::mono(&v.data.audio, v.data.channels);
                        voice::loudness_gain_from(env.mono, &around, &mono, *start..*start + s.len)
                    }
                    None => 1.0,
                }
            }
            _ => 1.0,
        };
        pieces.push(AudioPiece {
            out_start: s.out_start,
            len: s.len,
            lead: 0,
            fade_in: 0,
            tail: 0,
            fade_out: 0,
            gain,
            source,
        });
    }
    let n_frames = frames.len();
    let audio_samples = audio_samples_for_frames(n_frames as u64, rate, fps);
    fit_length(&mut pieces, audio_samples);
    join(&mut pieces, fade);
    let src_fps = clip.fps;
    let regions = regs
        .iter()
        .enumerate()
        .map(|(id, r)| Region {
            id: id as u32,
            start_s: r.out.start as f64 / rate as f64,
            end_s: r.out.end.min(audio_samples) as f64 / rate as f64,
            kind: r.kind,
            source_start_s: r.src.start as f64 / rate as f64,
            source_end_s: r.src.end as f64 / rate as f64,
            words: [r.words.start, r.words.end],
            background_continuous: r.continuous,
            matches: matches_by_out
                .iter()
                .filter(|(o, _)| r.out.contains(o) || (r.out.is_empty() && *o == r.out.start))
                .flat_map(|(_, m)| m.clone())
                .collect(),
        })
        .collect::<Vec<_>>();
    let word_times = lay
        .word_out
        .iter()
        .map(|r| [r.start as f64 / rate as f64, r.end as f64 / rate as f64])
        .collect();
    let mut regions = regions;
    if let Some(last) = regions.last_mut() {
        last.end_s = audio_samples as f64 / rate as f64;
    }
    Plan {
        fps: fps.as_f64(),
        fps_rational: fps,
        source_fps: src_fps,
        duration_s: n_frames as f64 * fps.den as f64 / fps.num as f64,
        sample_rate: rate,
        channels: clip.channels,
        audio_samples,
        expressions_available: params.is_some(),
        expression_dims: params.map_or(0, |p| p.dims()),
        regions,
        frames,
        audio: pieces,
        word_times,
        visual_lead_s: env.options.visual_lead_s.unwrap_or(0.0),
        voice: env.options.voice.describe(),
        takes: plan_takes(env),
    }
}

/// The distinct takes of the plan, in index order.
fn plan_takes(env: &Env<'_>) -> Vec<crate::timeline::plan::ExternalAudio> {
    let n = env
        .voice
        .iter()
        .map(|v| v.take as usize + 1)
        .max()
        .unwrap_or(0);
    (0..n)
        .filter_map(|i| env.voice.iter().find(|v| v.take as usize == i))
        .map(|v| crate::timeline::plan::ExternalAudio {
            label: v.data.label.clone(),
            frames: v.data.frames(),
            samples: std::sync::Arc::clone(&v.data.audio),
        })
        .collect()
}

/// The search segments of a voice span as plan data.
fn matched(
    phones: &[VoicePhone],
    matches: &[super::layout::SpanMatch],
    out_start: u64,
    rate: u32,
) -> Vec<MatchedRange> {
    let mut bounds = vec![out_start];
    for p in phones {
        bounds.push(bounds[bounds.len() - 1] + p.out_len);
    }
    let at = |i: usize| bounds.get(i).copied().unwrap_or(out_start) as f64 / rate as f64;
    matches
        .iter()
        .map(|m| MatchedRange {
            corpus_start: m.corpus.start,
            corpus_end: m.corpus.end,
            source_start_s: m.source_s.0,
            source_end_s: m.source_s.1,
            out_start_s: at(m.query.start),
            out_end_s: at(m.query.end),
            query: m.query_labels.clone(),
            query_out_s: m.query.clone().map(|q| [at(q), at(q + 1)]).collect(),
            corpus: m.corpus_labels.clone(),
        })
        .collect()
}

/// Kept source audio within a second of the output stretch `from..to`.
fn surroundings(lay: &Layout, from: u64, to: u64, second: u64) -> Vec<Range<u64>> {
    let (lo, hi) = (from.saturating_sub(second), to + second);
    lay.spans
        .iter()
        .filter_map(|s| match s.kind {
            SpanKind::Source { src_start } => {
                let a = s.out_start.max(lo);
                let b = s.out_end().min(hi);
                (b > a).then(|| src_start + (a - s.out_start)..src_start + (b - s.out_start))
            }
            SpanKind::Voice { .. } => None,
        })
        .collect()
}

/// Pads (reading on / silence) or trims the end so the pieces total `samples`.
fn fit_length(pieces: &mut Vec<AudioPiece>, samples: u64) {
    let total: u64 = pieces.iter().map(|p| p.len).sum();
    if total < samples {
        let extra = samples - total;
        match pieces.last_mut() {
            Some(p) if matches!(p.source, AudioSource::Source { .. }) => p.len += extra,
            _ => pieces.push(AudioPiece {
                out_start: total,
                len: extra,
                lead: 0,
                fade_in: 0,
                tail: 0,
                fade_out: 0,
                gain: 1.0,
                source: AudioSource::Silence,
            }),
        }
    }
    let mut excess = total.saturating_sub(samples);
    while excess > 0 {
        let Some(p) = pieces.last_mut() else { break };
        let cut = excess.min(p.len);
        p.len -= cut;
        excess -= cut;
        if p.len == 0 {
            pieces.pop();
        }
    }
    if let Some(AudioPiece {
        source: AudioSource::OwnVoice { units, .. },
        len,
        ..
    }) = pieces.last_mut()
    {
        // A trimmed own-voice tail: shorten its last phones to match.
        let mut over = units
            .iter()
            .map(VoiceUnit::out_len)
            .sum::<u64>()
            .saturating_sub(*len);
        for u in units.iter_mut().rev() {
            for ph in u.phones.iter_mut().rev() {
                let c = over.min(ph[1]);
                ph[1] -= c;
                over -= c;
            }
        }
    }
}

/// Sets the cross-fades between neighbouring pieces: source sides read on past their cut,
/// own voice fades within its own samples.
fn join(pieces: &mut [AudioPiece], fade: u64) {
    for i in 1..pieces.len() {
        let (l, r) = pieces.split_at_mut(i);
        let (a, b) = (&mut l[i - 1], &mut r[0]);
        let a_src = matches!(a.source, AudioSource::Source { .. });
        let b_src = match b.source {
            AudioSource::Source { start } => Some(start),
            _ => None,
        };
        let mut f = fade.min(a.len / 2).min(b.len / 2);
        match (a_src, b_src) {
            (true, Some(start)) => {
                f = f.min(2 * start);
                let lead = f / 2;
                b.lead = lead as u32;
                a.tail = (f - lead) as u32;
            }
            (false, Some(start)) => {
                f = f.min(start);
                b.lead = f as u32;
            }
            (true, None) => a.tail = f as u32,
            (false, None) => {}
        }
        a.fade_out = f as u32;
        b.fade_in = f as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(source_start: u64, phones: Vec<[u64; 2]>) -> Run {
        Run {
            unit: VoiceUnit {
                source_start,
                phones,
            },
            before: None,
            after: None,
        }
    }

    fn out_total(runs: &[&Run]) -> u64 {
        runs.iter().flat_map(|r| &r.unit.phones).map(|p| p[1]).sum()
    }

    fn source_end(r: &Run) -> u64 {
        r.unit.source_start + r.unit.phones.iter().map(|p| p[0]).sum::<u64>()
    }

    #[test]
    fn a_join_moves_into_the_phone_the_recording_continues_with() {
        // `a` (source 1000..1400, said in 800 output frames) is followed in the recording by
        // the phoneme `b` starts with (1400..1900): `a` reads on into it and `b` starts
        // later in its own first phone; the output length of the pair is unchanged.
        let (mut a, mut b) = (run(1000, vec![[400, 800]]), run(5000, vec![[600, 600]]));
        a.after = Some(1400..1900);
        let total = out_total(&[&a, &b]);
        mid_phone_join(&mut a, &mut b);
        assert_eq!(out_total(&[&a, &b]), total);
        assert!(a.unit.phones[0][1] > 800, "{:?}", a.unit.phones);
        assert!(source_end(&a) > 1400 && source_end(&a) <= 1400 + 300);
        assert!(b.unit.source_start > 5000);
        assert_eq!(source_end(&b), 5600, "b still ends where its phone ends");
    }

    #[test]
    fn else_the_join_moves_into_the_phone_before_b() {
        // The recording has `a`'s last phoneme just before `b` (4500..5000): `b` starts
        // inside it and `a` ends earlier.
        let (mut a, mut b) = (run(1000, vec![[400, 800]]), run(5000, vec![[600, 600]]));
        b.before = Some(4500..5000);
        let total = out_total(&[&a, &b]);
        mid_phone_join(&mut a, &mut b);
        assert_eq!(out_total(&[&a, &b]), total);
        assert!(b.unit.source_start < 5000 && b.unit.source_start >= 5000 - 300);
        assert!(source_end(&a) < 1400);
        assert_eq!(a.unit.source_start, 1000);
        assert_eq!(source_end(&b), 5600);
        // Without neighbours in the recording the join stays where it is.
        let (mut c, mut d) = (run(1000, vec![[400, 800]]), run(5000, vec![[600, 600]]));
        mid_phone_join(&mut c, &mut d);
        assert_eq!(
            (c.unit.phones.clone(), d.unit.source_start),
            (vec![[400, 800]], 5000)
        );
    }
}
