//! Which parts of an export can be stream-copied from the source and which must be
//! re-encoded (smart rendering, issue 23): the pure decision, before any codec is touched.
//!
//! An output frame is *copyable* when it is the source frame it shows, unchanged: not in an
//! edited region and in source order with its neighbours. Packets are copied in decode
//! order from a keyframe on, so a copy starts at a keyframe that decoding can start from
//! (an IDR, or a CRA whose leading pictures are dropped) and ends where a later keyframe's
//! packets begin: at that keyframe's first *leading* picture (pictures shown before it but
//! decoded after it, the B-frames of an open GOP; for a closed GOP the keyframe itself), or
//! at the source's end. Every output frame outside such a run is re-encoded. The split is
//! the largest copy possible: a re-encoded range never holds a whole copyable unit (from a
//! startable keyframe to the next cut).

/// A keyframe of the source, as smart rendering sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyPoint {
    /// The keyframe's index (display order).
    pub frame: u32,
    /// The first frame of its leading pictures (`frame` when it has none): a copy of the
    /// frames before this keyframe ends here.
    pub leading_from: u32,
    /// Whether a copy may start here (decoding from here needs nothing earlier).
    pub can_start: bool,
}

impl KeyPoint {
    /// A keyframe of a closed GOP (an IDR): no leading pictures, a copy may start here.
    pub fn closed(frame: u32) -> Self {
        Self {
            frame,
            leading_from: frame,
            can_start: true,
        }
    }
}

/// One piece of the output, in output order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Piece {
    /// Output frames `out..out + len` are source frames `source..source + len`, copied as
    /// packets (`source` is a startable keyframe; `source + len` is a cut or the source's
    /// end).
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
/// rendered (an edited region) or otherwise not a plain source frame. `keys` are the
/// source's keyframes (any order; those at or past `source_frames` are ignored) and
/// `source_frames` its frame count.
pub fn split(shown: &[Option<u32>], keys: &[KeyPoint], source_frames: u32) -> Vec<Piece> {
    let mut starts: Vec<u32> = keys
        .iter()
        .filter(|k| k.can_start && k.frame < source_frames)
        .map(|k| k.frame)
        .collect();
    starts.sort_unstable();
    starts.dedup();
    // Where a copy may end: a keyframe's first leading picture, or the source's end.
    let mut cuts: Vec<u32> = keys
        .iter()
        .filter(|k| k.frame < source_frames)
        .map(|k| k.leading_from.min(k.frame))
        .chain(std::iter::once(source_frames))
        .collect();
    cuts.sort_unstable();
    cuts.dedup();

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
        let run_end = s0 + (end - k) as u32;
        // The run's first startable keyframe, and the last cut after it inside the run.
        let first = starts.get(starts.partition_point(|&s| s < s0)).copied();
        let last_cut = cuts[..cuts.partition_point(|&c| c <= run_end)]
            .last()
            .copied();
        match (first, last_cut) {
            (Some(a), Some(c)) if a < c => {
                let out_a = k + (a - s0) as usize;
                push_encode(&mut pieces, k, out_a - k);
                let len = (c - a) as usize;
                pieces.push(Piece::Copy {
                    out: out_a,
                    source: a,
                    len,
                });
                push_encode(&mut pieces, out_a + len, end - (out_a + len));
            }
            _ => push_encode(&mut pieces, k, end - k),
        }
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

    fn closed(frames: &[u32]) -> Vec<KeyPoint> {
        frames.iter().copied().map(KeyPoint::closed).collect()
    }

    fn identity(n: u32) -> Vec<Option<u32>> {
        (0..n).map(Some).collect()
    }

    #[test]
    fn an_unedited_video_is_one_copy() {
        let pieces = split(&identity(100), &closed(&[0, 25, 50, 75]), 100);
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
        let pieces = split(&shown, &closed(&[0, 25, 50, 75]), 100);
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
        let pieces = split(&shown, &closed(&[0, 25, 50, 75]), 100);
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
            split(&shown, &closed(&[0, 8]), 10),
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
        let pieces = split(&identity(10), &closed(&[]), 10);
        assert_eq!(pieces, vec![Piece::Encode { out: 0, len: 10 }]);
        // Only frame 0 a keyframe: the whole source is one GOP, copied whole.
        assert_eq!(
            split(&identity(10), &closed(&[0]), 10),
            vec![Piece::Copy {
                out: 0,
                source: 0,
                len: 10
            }]
        );
    }

    #[test]
    fn an_open_gop_copy_ends_at_the_next_keyframes_leading_pictures() {
        // HEVC CRA keyframes at 250 and 500, each with one leading picture (249, 499).
        let keys = [
            KeyPoint::closed(0),
            KeyPoint {
                frame: 250,
                leading_from: 249,
                can_start: true,
            },
            KeyPoint {
                frame: 500,
                leading_from: 499,
                can_start: true,
            },
        ];
        let mut shown = identity(600);
        shown[300] = None;
        assert_eq!(
            split(&shown, &keys, 600),
            vec![
                Piece::Copy {
                    out: 0,
                    source: 0,
                    len: 249
                },
                Piece::Encode { out: 249, len: 251 },
                Piece::Copy {
                    out: 500,
                    source: 500,
                    len: 100
                },
            ]
        );
        // Unedited: one copy through both keyframes (their leading pictures decode there).
        assert_eq!(split(&identity(600), &keys, 600).len(), 1);
    }

    #[test]
    fn a_keyframe_that_cannot_start_a_copy_is_passed_through_or_re_encoded() {
        let keys = [
            KeyPoint::closed(0),
            KeyPoint {
                frame: 50,
                leading_from: 50,
                can_start: false,
            },
        ];
        let mut shown = identity(100);
        shown[10] = None;
        assert_eq!(
            split(&shown, &keys, 100),
            vec![Piece::Encode { out: 0, len: 100 }]
        );
        assert_eq!(
            split(&identity(100), &keys, 100),
            vec![Piece::Copy {
                out: 0,
                source: 0,
                len: 100
            }]
        );
    }

    fn shown_strategy() -> impl Strategy<Value = (Vec<Option<u32>>, Vec<KeyPoint>, u32)> {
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
                proptest::collection::vec(
                    (0..n + 3, 0u32..4, proptest::bool::weighted(0.8)).prop_map(
                        |(frame, lead, can_start)| KeyPoint {
                            frame,
                            leading_from: frame.saturating_sub(lead),
                            can_start,
                        },
                    ),
                    0..12,
                ),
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
            let live: Vec<KeyPoint> = keys.iter().copied().filter(|k| k.frame < n).collect();
            let can_start = |s: u32| live.iter().any(|k| k.can_start && k.frame == s);
            let is_cut = |c: u32| c == n || live.iter().any(|k| k.leading_from == c);
            for p in &pieces {
                if let Piece::Copy { out, source, len } = *p {
                    // Copies show exactly the source frames, unchanged.
                    for i in 0..len {
                        prop_assert_eq!(shown[out + i], Some(source + i as u32));
                    }
                    // From a startable keyframe to a cut or the end.
                    prop_assert!(can_start(source));
                    prop_assert!(is_cut(source + len as u32));
                }
            }
            // Maximal: no re-encoded range holds a whole copyable unit.
            for p in &pieces {
                if let Piece::Encode { out, len } = *p {
                    for k in out..out + len {
                        let Some(key) = shown[k] else { continue };
                        if !can_start(key) {
                            continue;
                        }
                        let Some(cut) = live
                            .iter()
                            .map(|x| x.leading_from)
                            .chain(std::iter::once(n))
                            .filter(|&c| c > key)
                            .min() else { continue };
                        let g = (cut - key) as usize;
                        let whole = k + g <= out + len
                            && (0..g).all(|j| shown[k + j] == Some(key + j as u32));
                        prop_assert!(!whole, "a copyable unit {}..{} was re-encoded", key, cut);
                    }
                }
            }
            let (c, e) = counts(&pieces);
            prop_assert_eq!(c + e, shown.len());
        }
    }
}
