//! Where source instants play in a plan's output, for showing an edit on the output
//! timeline (the tracks panel draws words and phones where they are heard, under an output
//! playhead). Kept source audio plays at rate 1, so each audio piece that reads the source
//! maps a source interval to an output interval by a shift; a source instant plays once per
//! piece that reads it (never, when its words were deleted).

use super::plan::{AudioSource, Plan};

/// A stretch of output that plays source audio at rate 1, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceSpan {
    pub out_start_s: f64,
    pub out_end_s: f64,
    pub src_start_s: f64,
}

impl SourceSpan {
    pub fn src_end_s(&self) -> f64 {
        self.src_start_s + (self.out_end_s - self.out_start_s)
    }

    /// The output time at which source second `s` plays in this span, if it does.
    pub fn output_time(&self, s: f64) -> Option<f64> {
        (self.src_start_s..self.src_end_s())
            .contains(&s)
            .then_some(self.out_start_s + (s - self.src_start_s))
    }
}

/// The source stretches of `plan`, in output order (fades around the pieces not counted).
pub fn source_spans(plan: &Plan) -> Vec<SourceSpan> {
    let rate = f64::from(plan.sample_rate.max(1));
    plan.audio
        .iter()
        .filter_map(|p| match p.source {
            AudioSource::Source { start } if p.len > 0 => Some(SourceSpan {
                out_start_s: p.out_start as f64 / rate,
                out_end_s: (p.out_start + p.len) as f64 / rate,
                src_start_s: start as f64 / rate,
            }),
            _ => None,
        })
        .collect()
}

/// Output intervals whose audio is not source audio (own-voice units, takes), seconds.
pub fn other_audio(plan: &Plan) -> Vec<[f64; 2]> {
    let rate = f64::from(plan.sample_rate.max(1));
    plan.audio
        .iter()
        .filter(|p| {
            p.len > 0
                && matches!(
                    p.source,
                    AudioSource::OwnVoice { .. } | AudioSource::Take { .. }
                )
        })
        .map(|p| {
            [
                p.out_start as f64 / rate,
                (p.out_start + p.len) as f64 / rate,
            ]
        })
        .collect()
}

/// The identity map of an unedited source of `duration_s` seconds.
pub fn identity(duration_s: f64) -> Vec<SourceSpan> {
    vec![SourceSpan {
        out_start_s: 0.0,
        out_end_s: duration_s,
        src_start_s: 0.0,
    }]
}

/// Items (sorted by start, not overlapping, as source `[start, end]` seconds from `span_of`)
/// that play within the output window `window`, with their output interval (clipped to
/// the span that plays them; an item cut by an edit appears once per piece of it):
/// `(item index, [out_start, out_end])`, in span order. A piece holding less than half of
/// its item is left out: a cut may sit a few milliseconds inside a deleted neighbour, whose
/// sliver is not that word being heard.
pub fn items_in_output<T>(
    spans: &[SourceSpan],
    items: &[T],
    span_of: impl Fn(&T) -> [f64; 2],
    window: [f64; 2],
) -> Vec<(usize, [f64; 2])> {
    let mut out = Vec::new();
    for s in spans {
        let lo = s.out_start_s.max(window[0]);
        let hi = s.out_end_s.min(window[1]);
        if hi <= lo {
            continue;
        }
        let (src_lo, src_hi) = (
            s.src_start_s + (lo - s.out_start_s),
            s.src_start_s + (hi - s.out_start_s),
        );
        let first = items.partition_point(|it| span_of(it)[1] <= src_lo);
        for (k, it) in items.iter().enumerate().skip(first) {
            let [a, b] = span_of(it);
            if a >= src_hi {
                break;
            }
            let (ca, cb) = (a.max(s.src_start_s), b.min(s.src_end_s()));
            if cb > ca && 2.0 * (cb - ca) >= b - a {
                let (a, b) = (ca, cb);
                let shift = s.out_start_s - s.src_start_s;
                out.push((k, [a + shift, b + shift]));
            }
        }
    }
    out
}

/// Output times where the edit cut, within an output of `duration_s`: every start and end of
/// a source stretch that does not simply continue the one before (or after) it — a jump in
/// the source, or new words coming in or going out.
pub fn cuts(spans: &[SourceSpan], duration_s: f64) -> Vec<f64> {
    const EPS: f64 = 1e-6;
    let continues = |a: &SourceSpan, b: &SourceSpan| {
        (b.out_start_s - a.out_end_s).abs() <= EPS && (b.src_start_s - a.src_end_s()).abs() <= EPS
    };
    let mut out = Vec::new();
    for (k, s) in spans.iter().enumerate() {
        let prev = k.checked_sub(1).map(|j| &spans[j]);
        if s.out_start_s > EPS && !prev.is_some_and(|p| continues(p, s)) {
            out.push(s.out_start_s);
        }
        let next = spans.get(k + 1);
        if s.out_end_s < duration_s - EPS && !next.is_some_and(|n| continues(s, n)) {
            out.push(s.out_end_s);
        }
    }
    out.dedup_by(|a, b| (*a - *b).abs() <= EPS);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Output 0–2 s plays source 0–2 s, 2–3 s plays source 5–6 s (3–5 s deleted).
    fn edit() -> Vec<SourceSpan> {
        vec![
            SourceSpan {
                out_start_s: 0.0,
                out_end_s: 2.0,
                src_start_s: 0.0,
            },
            SourceSpan {
                out_start_s: 2.0,
                out_end_s: 3.0,
                src_start_s: 5.0,
            },
        ]
    }

    #[test]
    fn kept_items_move_with_their_audio_and_deleted_ones_vanish() {
        let phones = [[0.5, 1.0], [1.8, 2.4], [3.0, 4.0], [5.2, 5.6], [6.5, 7.0]];
        let got = items_in_output(&edit(), &phones, |p| *p, [0.0, 10.0]);
        // Item 1 (1.8–2.4 s) is cut by the edit: only a third of it plays, so it is not
        // shown; items 2 and 4 do not play at all.
        let want = vec![(0, [0.5, 1.0]), (3, [2.2, 2.6])];
        assert_eq!(got.len(), want.len(), "{got:?}");
        for ((k, g), (wk, w)) in got.iter().zip(&want) {
            assert_eq!(k, wk);
            assert!(
                (g[0] - w[0]).abs() < 1e-9 && (g[1] - w[1]).abs() < 1e-9,
                "{got:?}"
            );
        }
        // The window clips by output time.
        let late = items_in_output(&edit(), &phones, |p| *p, [2.1, 3.0]);
        assert_eq!(late.iter().map(|x| x.0).collect::<Vec<_>>(), vec![3]);
        assert_eq!(edit()[1].output_time(5.5), Some(2.5));
        assert_eq!(edit()[1].output_time(4.0), None);
    }

    #[test]
    fn items_across_a_span_start_or_the_window_edge_are_found_and_clipped() {
        // An item starting before the second span's source start (4.8–5.4 s: 0.4 s of its
        // 0.6 s play at 2.0–2.4 s), and a window starting inside an item.
        let phones = [[0.5, 1.0], [4.8, 5.4], [5.6, 5.9]];
        let got = items_in_output(&edit(), &phones, |p| *p, [2.2, 3.0]);
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0].0, 1);
        assert!((got[0].1[0] - 2.0).abs() < 1e-9 && (got[0].1[1] - 2.4).abs() < 1e-9);
        assert_eq!(got[1].0, 2);
        assert!((got[1].1[0] - 2.6).abs() < 1e-9 && (got[1].1[1] - 2.9).abs() < 1e-9);
        // The window starting inside the first item still finds it.
        let early = items_in_output(&edit(), &phones, |p| *p, [0.7, 0.8]);
        assert_eq!(early.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0]);
    }

    #[test]
    fn a_sliver_of_a_deleted_word_at_a_cut_is_not_shown() {
        // Word 2.0–2.3 s deleted, but the kept span runs 10 ms into it.
        let spans = [SourceSpan {
            out_start_s: 0.0,
            out_end_s: 2.01,
            src_start_s: 0.0,
        }];
        let words = [[1.5, 1.9], [2.0, 2.3]];
        let got = items_in_output(&spans, &words, |w| *w, [0.0, 10.0]);
        assert_eq!(got.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0]);
    }

    #[test]
    fn cuts_are_where_the_source_jumps_or_new_words_come_in() {
        assert_eq!(cuts(&edit(), 3.0), vec![2.0]);
        assert!(cuts(&identity(10.0), 10.0).is_empty());
        // A piece that continues the previous one is no cut.
        let mut split = identity(4.0);
        split[0].out_end_s = 2.0;
        split.push(SourceSpan {
            out_start_s: 2.0,
            out_end_s: 4.0,
            src_start_s: 2.0,
        });
        assert!(cuts(&split, 4.0).is_empty());
        // New words 2.0–2.5 s between two source stretches, and new words at the very start.
        let inserted = [
            SourceSpan {
                out_start_s: 0.0,
                out_end_s: 2.0,
                src_start_s: 0.0,
            },
            SourceSpan {
                out_start_s: 2.5,
                out_end_s: 4.5,
                src_start_s: 2.0,
            },
        ];
        assert_eq!(cuts(&inserted, 4.5), vec![2.0, 2.5]);
        let leading = [SourceSpan {
            out_start_s: 0.8,
            out_end_s: 4.0,
            src_start_s: 0.2,
        }];
        assert_eq!(cuts(&leading, 4.0), vec![0.8]);
    }
}
