//! The edit as the clips of an NLE timeline (issue 23): each run of output frames that shows
//! source frames in order is one clip of the source with frame-exact in and out points, and
//! each synthesized segment is one clip of its own rendered media file. The clips tile the
//! output in order, so their durations add up to the plan's.

/// What one output frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shown {
    /// Source frame `n`, unchanged.
    Source(u32),
    /// A frame of synthesized segment `s`.
    Synthesized(usize),
}

/// One clip on the timeline's track, in output order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NleClip {
    /// Output frames `out..out + len` are source frames `source..source + len`.
    Source { out: usize, source: u32, len: usize },
    /// Output frames `out..out + len` are the whole media file of segment `segment`.
    Synthesized {
        out: usize,
        segment: usize,
        len: usize,
    },
}

impl NleClip {
    pub fn out_range(&self) -> std::ops::Range<usize> {
        match *self {
            NleClip::Source { out, len, .. } | NleClip::Synthesized { out, len, .. } => {
                out..out + len
            }
        }
    }
}

/// The clips of an output whose frames show `frames`.
pub fn clips(frames: &[Shown]) -> Vec<NleClip> {
    let mut out: Vec<NleClip> = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        match (out.last_mut(), *f) {
            (Some(NleClip::Source { source, len, .. }), Shown::Source(s))
                if *source + *len as u32 == s =>
            {
                *len += 1
            }
            (Some(NleClip::Synthesized { segment, len, .. }), Shown::Synthesized(s))
                if *segment == s =>
            {
                *len += 1
            }
            (_, Shown::Source(s)) => out.push(NleClip::Source {
                out: k,
                source: s,
                len: 1,
            }),
            (_, Shown::Synthesized(s)) => out.push(NleClip::Synthesized {
                out: k,
                segment: s,
                len: 1,
            }),
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_deletion_and_an_insertion_make_four_clips() {
        let mut frames: Vec<Shown> = (0..10).chain(20..30).map(Shown::Source).collect();
        frames.splice(5..5, [Shown::Synthesized(0); 3]);
        assert_eq!(
            clips(&frames),
            vec![
                NleClip::Source {
                    out: 0,
                    source: 0,
                    len: 5
                },
                NleClip::Synthesized {
                    out: 5,
                    segment: 0,
                    len: 3
                },
                NleClip::Source {
                    out: 8,
                    source: 5,
                    len: 5
                },
                NleClip::Source {
                    out: 13,
                    source: 20,
                    len: 10
                },
            ]
        );
    }

    proptest! {
        #[test]
        fn clips_tile_the_output_exactly_and_are_maximal(
            frames in proptest::collection::vec(
                prop_oneof![
                    4 => (0u32..60).prop_map(Shown::Source),
                    1 => (0usize..3).prop_map(Shown::Synthesized),
                ],
                0..200,
            )
        ) {
            // Make runs likely: each source frame follows its predecessor most of the time.
            let frames: Vec<Shown> = frames
                .iter()
                .enumerate()
                .map(|(k, f)| match (*f, k.checked_sub(1).map(|j| frames[j])) {
                    (Shown::Source(s), Some(Shown::Source(p))) if s % 5 != 0 => Shown::Source(p + 1),
                    (f, _) => f,
                })
                .collect();
            let cs = clips(&frames);
            let mut at = 0;
            for c in &cs {
                prop_assert_eq!(c.out_range().start, at);
                prop_assert!(!c.out_range().is_empty());
                at = c.out_range().end;
                match *c {
                    NleClip::Source { out, source, len } => {
                        for i in 0..len {
                            prop_assert_eq!(frames[out + i], Shown::Source(source + i as u32));
                        }
                    }
                    NleClip::Synthesized { out, segment, len } => {
                        for i in 0..len {
                            prop_assert_eq!(frames[out + i], Shown::Synthesized(segment));
                        }
                    }
                }
            }
            prop_assert_eq!(at, frames.len());
            // Maximal: two neighbouring clips could not be one.
            for w in cs.windows(2) {
                let joinable = match (w[0], w[1]) {
                    (NleClip::Source { source, len, .. }, NleClip::Source { source: s2, .. }) => {
                        source + len as u32 == s2
                    }
                    (
                        NleClip::Synthesized { segment, .. },
                        NleClip::Synthesized { segment: s2, .. },
                    ) => segment == s2,
                    _ => false,
                };
                prop_assert!(!joinable);
            }
        }
    }
}
