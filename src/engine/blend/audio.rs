//! The plan's audio pieces and the assembled [`Plan`]: one piece per span (kept source
//! audio, or own-voice units made of the matched corpus phones), equal-power cross-fades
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

/// Own-voice units: runs of phones whose sounds ([`VoicePhone::sound`], else the mouth's
/// match) are consecutive corpus phones. A phone without a partner lengthens the phone
/// before it (or after it, at the start).
fn units(phones: &[VoicePhone]) -> Vec<VoiceUnit> {
    let mut units: Vec<VoiceUnit> = Vec::new();
    let mut last_corpus: Option<usize> = None;
    let mut pending = 0u64;
    for p in phones {
        match p.sound.as_ref().or(p.corpus.as_ref()) {
            Some((c, r)) => {
                let src_len = r.end.saturating_sub(r.start);
                let out = p.out_len + std::mem::take(&mut pending);
                match units.last_mut() {
                    Some(u) if last_corpus.is_some_and(|l| l + 1 == *c) => {
                        u.phones.push([src_len, out]);
                    }
                    _ => units.push(VoiceUnit {
                        source_start: r.start,
                        phones: vec![[src_len, out]],
                    }),
                }
                last_corpus = Some(*c);
            }
            None => match units.last_mut().and_then(|u| u.phones.last_mut()) {
                Some(last) => last[1] += p.out_len,
                None => pending += p.out_len,
            },
        }
    }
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
