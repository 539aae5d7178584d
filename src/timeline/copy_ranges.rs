//! Which parts of an export can be stream-copied from the source and which must be
//! re-encoded (smart rendering, issue 23): the pure decision, before any codec is touched.
//!
//! An output frame is *copyable* when it is the source frame it shows, unchanged: not in an
//! edited region and in source order with its neighbours. Packets can only be copied as
//! whole closed GOPs, so a copy runs from a source keyframe up to (not including) a later
//! keyframe, or to the end of the source; every output frame outside such a run is
//! re-encoded. The split is the largest copy possible: a re-encoded range never holds a
//! whole keyframe-to-keyframe interval of copyable frames.

/// One piece of the output, in output order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Piece {
    /// Output frames `out..out + len` are source frames `source..source + len`, copied as
    /// packets (`source` is a keyframe; `source + len` is a keyframe or the source's end).
    Copy { out: usize, source: u32, len: usize },
    /// Output frames `out..out + len` are decoded, rendered where edited, and encoded.
    Encode { out: usize, len: usize },
}

impl Piece {
    pub fn out_range(&self) -> std::ops::Range<usize> {
        match *self {
            Piece::Copy { out, len, .. } | Piece::Encode { out, len } => out..out + len,
        }
    }
}

/// Split the output into copies and re-encodes.
///
/// `shown[k]` is the source frame output frame `k` shows unchanged, or `None` where it is
/// rendered (an edited region) or otherwise not a plain source frame. `keyframes` are the
/// source's keyframe indices (display order, any order, duplicates allowed) and
/// `source_frames` its frame count.
pub fn split(shown: &[Option<u32>], keyframes: &[u32], source_frames: u32) -> Vec<Piece> {
    let mut keys: Vec<u32> = keyframes
        .iter()
        .copied()
        .filter(|&k| k < source_frames)
        .collect();
    keys.sort_unstable();
    keys.dedup();
    let is_key = |s: u32| keys.binary_search(&s).is_ok();
    // The next keyframe after `s`, or the source's end.
    let next_key = |s: u32| {
        let i = keys.partition_point(|&k| k <= s);
        keys.get(i).copied().unwrap_or(source_frames)
    };

    let mut pieces: Vec<Piece> = Vec::new();
    let push_encode = |pieces: &mut Vec<Piece>, out: usize, len: usize| {
        if len == 0 {
            return;
        }
        match pieces.last_mut() {
            Some(Piece::Encode { out: o, len: l }) if *o + *l == out => *l += len,
            _ => pieces.push(Piece::Encode { out, len }),
        }
    };
    let mut k = 0;
    while k < shown.len() {
        // A run of copyable frames in source order: k..end, source s0..s0 + (end - k).
        let Some(s0) = shown[k].filter(|&s| s < source_frames) else {
            push_encode(&mut pieces, k, 1);
            k += 1;
            continue;
        };
        let mut end = k + 1;
        while end < shown.len()
            && s0 + ((end - k) as u32) < source_frames
            && shown[end] == Some(s0 + (end - k) as u32)
        {
            end += 1;
        }
        let run_end_source = s0 + (end - k) as u32;
        // Within the run, copy from its first keyframe to its last whole GOP.
        let mut first = s0;
        if !is_key(first) {
            first = next_key(first);
        }
        let mut copy_from = k;
        let mut at = first;
        while at < run_end_source {
            let gop_end = next_key(at);
            if gop_end > run_end_source {
                break;
            }
            let out_at = k + (at - s0) as usize;
            push_encode(&mut pieces, copy_from, out_at - copy_from);
            let len = (gop_end - at) as usize;
            match pieces.last_mut() {
                Some(Piece::Copy {
                    out,
                    source,
                    len: l,
                }) if *out + *l == out_at && *source + *l as u32 == at => *l += len,
                _ => pieces.push(Piece::Copy {
                    out: out_at,
                    source: at,
                    len,
                }),
            }
            copy_from = out_at + len;
            at = gop_end;
        }
        push_encode(&mut pieces, copy_from, end - copy_from);
        k = end;
    }
    pieces
}

/// Frames copied and frames re-encoded.
pub fn counts(pieces: &[Piece]) -> (usize, usize) {
    pieces.iter().fold((0, 0), |(c, e), p| match p {
        Piece::Copy { len, .. } => (c + len, e),
        Piece::Encode { len, .. } => (c, e + len),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn identity(n: u32) -> Vec<Option<u32>> {
        (0..n).map(Some).collect()
    }

    #[test]
    fn an_unedited_video_is_one_copy() {
        let pieces = split(&identity(100), &[0, 25, 50, 75], 100);
        assert_eq!(
            pieces,
            vec![Piece::Copy {
                out: 0,
                source: 0,
                len: 100
            }]
        );
    }

    #[test]
    fn an_edit_re_encodes_only_its_gops() {
        let mut shown = identity(100);
        shown[30..34].iter_mut().for_each(|s| *s = None); // a rendered mouth
        let pieces = split(&shown, &[0, 25, 50, 75], 100);
        assert_eq!(
            pieces,
            vec![
                Piece::Copy {
                    out: 0,
                    source: 0,
                    len: 25
                },
                Piece::Encode { out: 25, len: 25 },
                Piece::Copy {
                    out: 50,
                    source: 50,
                    len: 50
                },
            ]
        );
    }

    #[test]
    fn a_deletion_re_encodes_from_the_cut_to_the_next_keyframe() {
        // Source frames 40..60 deleted: output 40.. shows source 60..
        let shown: Vec<Option<u32>> = (0..40).chain(60..100).map(Some).collect();
        let pieces = split(&shown, &[0, 25, 50, 75], 100);
        assert_eq!(
            pieces,
            vec![
                Piece::Copy {
                    out: 0,
                    source: 0,
                    len: 25
                },
                // Source 25..40, then 60..75 up to the keyframe at 75.
                Piece::Encode { out: 25, len: 30 },
                Piece::Copy {
                    out: 55,
                    source: 75,
                    len: 25
                },
            ]
        );
        assert_eq!(counts(&pieces), (50, 30));
    }

    #[test]
    fn frames_past_the_source_end_are_not_copied() {
        let shown = [Some(8), Some(9), Some(10), Some(11)];
        assert_eq!(
            split(&shown, &[0, 8], 10),
            vec![
                Piece::Copy {
                    out: 0,
                    source: 8,
                    len: 2
                },
                Piece::Encode { out: 2, len: 2 },
            ]
        );
    }

    #[test]
    fn no_keyframes_means_no_copies() {
        let pieces = split(&identity(10), &[], 10);
        assert_eq!(pieces, vec![Piece::Encode { out: 0, len: 10 }]);
        // Only frame 0 a keyframe: the whole source is one GOP, copied whole.
        assert_eq!(
            split(&identity(10), &[0], 10),
            vec![Piece::Copy {
                out: 0,
                source: 0,
                len: 10
            }]
        );
    }

    fn shown_strategy() -> impl Strategy<Value = (Vec<Option<u32>>, Vec<u32>, u32)> {
        (1u32..200).prop_flat_map(|n| {
            (
                // Output: pieces of the source in order with cuts, jumps and rendered frames.
                proptest::collection::vec(
                    prop_oneof![
                        3 => (0..n, 1usize..40).prop_map(|(s, l)| (Some(s), l)),
                        1 => (1usize..10).prop_map(|l| (None, l)),
                    ],
                    1..8,
                )
                .prop_map(move |parts| {
                    let mut out = Vec::new();
                    for (start, len) in parts {
                        for i in 0..len {
                            out.push(start.map(|s| (s + i as u32).min(n + 5)));
                        }
                    }
                    out
                }),
                proptest::collection::vec(0..n + 3, 0..12),
                Just(n),
            )
        })
    }

    proptest! {
        #[test]
        fn pieces_partition_the_output_and_copy_only_whole_gops(
            (shown, keys, n) in shown_strategy()
        ) {
            let pieces = split(&shown, &keys, n);
            // A partition of 0..len in order.
            let mut at = 0;
            for p in &pieces {
                prop_assert_eq!(p.out_range().start, at);
                prop_assert!(!p.out_range().is_empty());
                at = p.out_range().end;
            }
            prop_assert_eq!(at, shown.len());
            let is_key = |s: u32| keys.contains(&s);
            for p in &pieces {
                if let Piece::Copy { out, source, len } = *p {
                    // Copies show exactly the source frames, unchanged.
                    for i in 0..len {
                        prop_assert_eq!(shown[out + i], Some(source + i as u32));
                    }
                    // From a keyframe to a keyframe or the end.
                    prop_assert!(is_key(source));
                    let end = source + len as u32;
                    prop_assert!(end == n || is_key(end));
                }
            }
            // Maximal: no re-encoded range holds a whole copyable GOP.
            let mut sorted: Vec<u32> = keys.iter().copied().filter(|&k| k < n).collect();
            sorted.sort_unstable();
            sorted.dedup();
            for p in &pieces {
                if let Piece::Encode { out, len } = *p {
                    for k in out..out + len {
                        let Some(key) = shown[k] else { continue };
                        let Ok(i) = sorted.binary_search(&key) else { continue };
                        let gop_end = sorted.get(i + 1).copied().unwrap_or(n);
                        let g = (gop_end - key) as usize;
                        let whole = k + g <= out + len
                            && (0..g).all(|j| shown[k + j] == Some(key + j as u32));
                        prop_assert!(!whole, "a copyable GOP {}..{} was re-encoded", key, gop_end);
                    }
                }
            }
            let (c, e) = counts(&pieces);
            prop_assert_eq!(c + e, shown.len());
        }
    }
}
