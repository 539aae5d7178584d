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
/// `(item index, [out_start, out_end])`, in span order.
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
            let (a, b) = (a.max(s.src_start_s), b.min(s.src_end_s()));
            if b > a {
                let shift = s.out_start_s - s.src_start_s;
                out.push((k, [a + shift, b + shift]));
            }
        }
    }
    out
}

/// Output times where the source jumps (one piece of source audio followed by another that
/// does not continue it, or by new words): where the edit cut.
pub fn cuts(spans: &[SourceSpan]) -> Vec<f64> {
    spans
        .windows(2)
        .filter(|w| {
            (w[1].out_start_s - w[0].out_end_s).abs() > 1e-6
                || (w[1].src_start_s - w[0].src_end_s()).abs() > 1e-6
        })
        .map(|w| w[0].out_end_s)
        .collect()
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
        let want = vec![
            (0, [0.5, 1.0]),
            // Cut by the edit: only what plays is shown.
            (1, [1.8, 2.0]),
            (3, [2.2, 2.6]),
        ];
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
    fn cuts_are_where_the_source_jumps() {
        assert_eq!(cuts(&edit()), vec![2.0]);
        assert!(cuts(&identity(10.0)).is_empty());
        // A piece that continues the previous one is no cut.
        let mut split = identity(4.0);
        split[0].out_end_s = 2.0;
        split.push(SourceSpan {
            out_start_s: 2.0,
            out_end_s: 4.0,
            src_start_s: 2.0,
        });
        assert!(cuts(&split).is_empty());
    }
}
