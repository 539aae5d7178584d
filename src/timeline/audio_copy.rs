//! Which audio packets of an export are copied from the source and which are encoded
//! (smart rendering of the sound, issue 23): the pure decision, before any codec is touched.
//!
//! Compressed audio comes in packets of `n` samples (AAC 1024, MP3 1152) on a fixed grid.
//! A source packet can be copied into the output only where the output plays that source
//! audio unchanged *and* on the same grid: an output packet starts where a source packet
//! starts. A cut moves the source by an arbitrary number of samples, so each source piece
//! of the plan is nudged by under half a packet ([`align_to_packets`]: its *content* moves,
//! its fades stay where the plan put them). The audio then leads or trails its video by at
//! most `n / 2` samples (11.6 ms for AAC at 44.1 kHz), less than one audio frame, and every
//! packet inside a plain stretch of source audio is the source's own.
//!
//! A packet is copied when its samples and a margin of `margin` packets each side (a
//! decoder overlaps each packet with its neighbours) lie inside one piece that plays the
//! source at gain 1 without fades or overlap ([`split`]). Everything else is encoded.

use super::plan::{AudioPiece, AudioSource};

/// A run of output audio packets, in output order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AudioRun {
    /// Output packets starting at sample `out` (and `count - 1` more, `n` apart) are the
    /// source's packets starting at sample `source`.
    Copy { out: i64, source: i64, count: usize },
    /// Output packets from sample `out` on are encoded from the planned audio.
    Encode { out: i64, count: usize },
}

impl AudioRun {
    pub fn out(&self) -> i64 {
        match *self {
            AudioRun::Copy { out, .. } | AudioRun::Encode { out, .. } => out,
        }
    }

    pub fn count(&self) -> usize {
        match *self {
            AudioRun::Copy { count, .. } | AudioRun::Encode { count, .. } => count,
        }
    }
}

/// The change in `(-n/2, n/2]` to `start` (read at output `out`) that puts the source
/// packet grid there (`phase`: where a source packet starts, relative to where an output
/// packet starts) onto the output's.
fn nudge(start: u64, out: u64, n: u64, phase: i64) -> i64 {
    let n = n.max(1) as i64;
    let r = (start as i64 - out as i64 - phase).rem_euclid(n);
    if r > n / 2 {
        n - r
    } else {
        -r
    }
}

/// The plan's pieces with every source piece nudged onto the packet grid: `start` moves by
/// less than half a packet; where and how loud each piece plays does not change. Output
/// packets start at `first` (mod `n`); `packet_start(s)` is where the source packet that
/// holds source sample `s` starts.
pub fn align_to_packets(
    pieces: &[AudioPiece],
    n: u64,
    first: i64,
    packet_start: impl Fn(u64) -> i64,
) -> Vec<AudioPiece> {
    pieces
        .iter()
        .map(|p| {
            let mut p = p.clone();
            if let AudioSource::Source { start } = p.source {
                let d = nudge(start, p.out_start, n, packet_start(start) - first);
                p.source = AudioSource::Source {
                    start: (start as i64 + d).max(0) as u64,
                };
            }
            p
        })
        .collect()
}

/// Output samples `[a, b)` where piece `i` alone plays source audio unchanged (gain 1, no
/// fade, no other piece sounding); `None` when there is no such stretch.
fn plain_span(pieces: &[AudioPiece], i: usize) -> Option<(i64, i64, i64)> {
    let p = &pieces[i];
    let AudioSource::Source { start } = p.source else {
        return None;
    };
    if (p.gain - 1.0).abs() > f32::EPSILON {
        return None;
    }
    let begin = p.out_start as i64 - p.lead as i64;
    let end = p.out_start as i64 + p.len as i64 + p.tail as i64;
    let mut a = begin + p.fade_in as i64;
    let mut b = end - p.fade_out as i64;
    for (j, q) in pieces.iter().enumerate() {
        if j == i {
            continue;
        }
        let qa = q.out_start as i64 - q.lead as i64;
        let qb = q.out_start as i64 + q.len as i64 + q.tail as i64;
        if qb <= a || qa >= b {
            continue;
        }
        // Keep the longer side of the overlap.
        if qa - a >= b - qb {
            b = qa;
        } else {
            a = qb;
        }
        if b <= a {
            return None;
        }
    }
    // Output sample o reads source sample o + shift.
    let shift = start as i64 - p.out_start as i64;
    (b > a).then_some((a, b, shift))
}

/// Split the output audio (`total` samples, packets of `n` from sample `first`, which is
/// ≤ 0: an AAC track's first packet is its encoder's priming) into copied and encoded runs.
/// `pieces` must be [`align_to_packets`]'s. `has_packet(s)` says whether the source has a
/// packet starting at sample `s`; `min_copy` is the shortest copy worth a splice.
pub fn split(
    pieces: &[AudioPiece],
    total: u64,
    n: u64,
    first: i64,
    margin: usize,
    min_copy: usize,
    has_packet: impl Fn(i64) -> bool,
) -> Vec<AudioRun> {
    let n_i = n.max(1) as i64;
    let count = ((total as i64 - first).max(0) + n_i - 1) / n_i;
    let spans: Vec<(i64, i64, i64)> = (0..pieces.len())
        .filter_map(|i| plain_span(pieces, i))
        .collect();
    // What each output packet can be: Some(source start) when copyable.
    let m = margin as i64 * n_i;
    let copy_of = |k: i64| -> Option<i64> {
        let o = first + k * n_i;
        // Samples before 0 (priming) and after the end are never heard: only what is.
        let (lo, hi) = ((o - m).max(0), (o + n_i + m).min(total as i64));
        let &(_, _, shift) = spans
            .iter()
            .find(|&&(a, b, _)| a <= lo && hi <= b && a <= o.max(0) && o.max(0) < b)?;
        let s = o + shift;
        has_packet(s).then_some(s)
    };
    let mut runs: Vec<AudioRun> = Vec::new();
    for k in 0..count {
        let o = first + k * n_i;
        match (copy_of(k), runs.last_mut()) {
            (Some(s), Some(AudioRun::Copy { out, source, count }))
                if *source + *count as i64 * n_i == s && *out + *count as i64 * n_i == o =>
            {
                *count += 1
            }
            (Some(s), _) => runs.push(AudioRun::Copy {
                out: o,
                source: s,
                count: 1,
            }),
            (None, Some(AudioRun::Encode { count, .. })) => *count += 1,
            (None, _) => runs.push(AudioRun::Encode { out: o, count: 1 }),
        }
    }
    // Copies too short to be worth two splices are encoded.
    let mut merged: Vec<AudioRun> = Vec::new();
    for r in runs {
        let r = match r {
            AudioRun::Copy { out, count, .. } if count < min_copy => {
                AudioRun::Encode { out, count }
            }
            r => r,
        };
        match (r, merged.last_mut()) {
            (AudioRun::Encode { count, .. }, Some(AudioRun::Encode { count: c, .. })) => {
                *c += count
            }
            (r, _) => merged.push(r),
        }
    }
    merged
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn source_piece(out_start: u64, len: u64, start: u64, fade: u32) -> AudioPiece {
        AudioPiece {
            out_start,
            len,
            lead: fade,
            fade_in: fade,
            tail: fade,
            fade_out: fade,
            gain: 1.0,
            source: AudioSource::Source { start },
        }
    }

    #[test]
    fn unedited_audio_is_one_copy() {
        let pieces = vec![source_piece(0, 100_000, 0, 0)];
        let runs = split(&pieces, 100_000, 1024, -1024, 1, 4, |_| true);
        assert_eq!(
            runs,
            vec![AudioRun::Copy {
                out: -1024,
                source: -1024,
                count: 99
            }]
        );
    }

    #[test]
    fn a_nudge_is_under_half_a_packet() {
        assert_eq!(nudge(1000, 0, 1024, 0), 24);
        assert_eq!(nudge(1030, 0, 1024, 0), -6);
        assert_eq!(nudge(2048, 1024, 1024, 0), 0);
        // A source grid 10 samples off the output's.
        assert_eq!(nudge(1034, 0, 1024, 10), 0);
    }

    #[test]
    fn an_insertion_is_encoded_between_two_copies() {
        // 0..50 000 plays the source, 50 000..60 000 a new word, then the source from 50 000.
        let fade = 200;
        let mut word = source_piece(50_000, 10_000, 0, fade);
        word.source = AudioSource::Silence;
        let pieces = vec![
            source_piece(0, 50_000, 0, fade),
            word,
            source_piece(60_000, 40_000, 50_000, fade),
        ];
        let aligned = align_to_packets(&pieces, 1024, -1024, |s| (s / 1024 * 1024) as i64);
        let runs = split(&aligned, 100_000, 1024, -1024, 1, 4, |_| true);
        assert_eq!(runs.len(), 3, "{runs:?}");
        let AudioRun::Copy { source, out, .. } = runs[2] else {
            panic!("{runs:?}")
        };
        // The copy after the word reads source 50 000 ± half a packet where the plan says.
        let AudioSource::Source { start } = aligned[2].source else {
            panic!()
        };
        assert!((start as i64 - 50_000).abs() <= 512);
        assert_eq!((source - out) % 1024, 0);
        assert!(matches!(runs[1], AudioRun::Encode { .. }));
    }

    proptest! {
        /// Runs tile the output packets in order; a copy is only where one piece plays
        /// plain source audio (with the margin), and reads exactly that source audio.
        #[test]
        fn runs_tile_and_copies_are_plain(
            cuts in proptest::collection::vec((1u64..40_000, 0u64..200_000, 0u32..600), 1..6),
            first in prop_oneof![Just(0i64), Just(-1024i64)],
            n in prop_oneof![Just(1024u64), Just(1152u64)],
        ) {
            let mut pieces = Vec::new();
            let mut at = 0u64;
            for (len, start, fade) in &cuts {
                pieces.push(source_piece(at, *len, *start, (*fade).min(*len as u32 / 2)));
                at += len;
            }
            let total = at;
            let aligned = align_to_packets(&pieces, n, first, |s| (s / n * n) as i64);
            for (p, q) in pieces.iter().zip(&aligned) {
                let (AudioSource::Source { start: a }, AudioSource::Source { start: b }) =
                    (&p.source, &q.source) else { unreachable!() };
                prop_assert!((*a as i64 - *b as i64).abs() <= n as i64 / 2 || *b == 0);
                prop_assert_eq!(p.out_start, q.out_start);
            }
            let runs = split(&aligned, total, n, first, 1, 3, |s| s >= first);
            let mut next = first;
            for r in &runs {
                prop_assert_eq!(r.out(), next);
                next += r.count() as i64 * n as i64;
                if let AudioRun::Copy { out, source, count } = *r {
                    prop_assert!(count >= 3);
                    for k in 0..count as i64 {
                        let o = out + k * n as i64;
                        let piece = aligned.iter().find(|p| {
                            let a = p.out_start as i64 + p.fade_in as i64 - p.lead as i64;
                            let b = (p.out_start + p.len) as i64 + p.tail as i64 - p.fade_out as i64;
                            a <= o.max(0) && (o + n as i64).min(total as i64) <= b
                        });
                        let Some(p) = piece else { return Err(TestCaseError::fail("copy outside a piece")) };
                        let AudioSource::Source { start } = p.source else { unreachable!() };
                        prop_assert_eq!(source + k * n as i64, o + start as i64 - p.out_start as i64);
                    }
                }
            }
            prop_assert!(next >= total as i64 && next - (n as i64) < total as i64);
        }
    }
}
