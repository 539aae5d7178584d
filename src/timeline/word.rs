//! Words and phones of a transcript, with optional times once aligned.
//!
//! Pure data: no I/O, no knowledge of how times were obtained.

use serde::{Deserialize, Serialize};

use super::Seconds;

/// One phone of a word: an ARPABET symbol (stress digit kept when known) and its time span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Phone {
    pub symbol: String,
    pub start: Seconds,
    pub end: Seconds,
}

/// One word of the transcript as the user sees it. `start`/`end` are `None` until aligned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Word {
    /// The word as written, punctuation attached (for display).
    pub text: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Seconds>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<Seconds>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phones: Vec<Phone>,
}

impl Word {
    /// Whether the word has a time span.
    pub fn is_timed(&self) -> bool {
        self.start.is_some() && self.end.is_some()
    }

    pub fn untimed(text: impl Into<String>) -> Self {
        Self {
            text: text.into(),
            start: None,
            end: None,
            phones: Vec::new(),
        }
    }
}

/// Rounding slack of the time checks, seconds.
const SLACK_S: f64 = 1e-3;
/// How far a phone may start before the one before it ends, or a word before the one
/// before it starts: the aligner keeps every phone at least one 10 ms frame long, so phones
/// clamped to the end of a piece overlap their neighbour by one frame.
const ORDER_SLACK_S: f64 = 0.015;

/// Why timed words cannot be right: the first problem found, naming the word (its index
/// and text) and the times. Checked: times are finite, `0 ≤ start ≤ end ≤ duration_s`,
/// timed words start in order, and each phone lies inside its word, in order.
pub fn check_times(words: &[Word], duration_s: f64) -> Result<(), String> {
    let mut last_start = f64::NEG_INFINITY;
    for (i, w) in words.iter().enumerate() {
        let name = || format!("word {i} ({:?})", w.text);
        let (start, end) = match (w.start, w.end) {
            (Some(a), Some(b)) => (a.0, b.0),
            (None, None) if w.phones.is_empty() => continue,
            _ => {
                return Err(format!(
                    "{}: has only one of start and end, or phones without times",
                    name()
                ))
            }
        };
        if !start.is_finite() || !end.is_finite() {
            return Err(format!("{}: times {start}..{end} are not numbers", name()));
        }
        if end < start - SLACK_S {
            return Err(format!(
                "{}: ends at {end:.3} s, before it starts ({start:.3} s)",
                name()
            ));
        }
        if start < -SLACK_S || end > duration_s + SLACK_S {
            return Err(format!(
                "{}: times {start:.3}..{end:.3} s are not inside the recording's 0..{duration_s:.3} s",
                name()
            ));
        }
        if start < last_start - ORDER_SLACK_S {
            return Err(format!(
                "{}: starts at {start:.3} s, before the word before it ({last_start:.3} s)",
                name()
            ));
        }
        last_start = start;
        let mut phone_end = start;
        for p in &w.phones {
            let (a, b) = (p.start.0, p.end.0);
            let inside = a.is_finite()
                && b.is_finite()
                && a >= phone_end - ORDER_SLACK_S
                && a >= start - SLACK_S
                && b >= a - SLACK_S
                && b <= end + SLACK_S;
            if !inside {
                return Err(format!(
                    "{}: phone {} at {a:.3}..{b:.3} s is not inside the word's {start:.3}..{end:.3} s in order",
                    name(),
                    p.symbol
                ));
            }
            phone_end = b;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timed(text: &str, a: f64, b: f64, phones: &[(f64, f64)]) -> Word {
        Word {
            text: text.into(),
            start: Some(Seconds(a)),
            end: Some(Seconds(b)),
            phones: phones
                .iter()
                .map(|&(s, e)| Phone {
                    symbol: "AH".into(),
                    start: Seconds(s),
                    end: Seconds(e),
                })
                .collect(),
        }
    }

    #[test]
    fn consistent_times_pass_and_each_inconsistency_is_named() {
        let good = vec![
            timed("a", 0.1, 0.3, &[(0.1, 0.2), (0.2, 0.3)]),
            Word::untimed("b"),
            timed("c", 0.3, 0.5, &[]),
        ];
        assert_eq!(check_times(&good, 1.0), Ok(()));
        // What the aligner writes at the end of a piece: phones clamped into its last
        // 10 ms frame overlap the phone before by that frame.
        let clamped = vec![timed(
            "e",
            0.4,
            0.5,
            &[(0.4, 0.5), (0.49, 0.5), (0.49, 0.5)],
        )];
        assert_eq!(check_times(&clamped, 1.0), Ok(()));
        for (words, says) in [
            (vec![timed("x", 0.5, 0.2, &[])], "before it starts"),
            (vec![timed("x", 0.1, 2.0, &[])], "inside the recording"),
            (vec![timed("x", f64::NAN, 0.2, &[])], "not numbers"),
            (
                vec![timed("x", 0.5, 0.6, &[]), timed("y", 0.2, 0.3, &[])],
                "before the word before it",
            ),
            (vec![timed("x", 0.1, 0.3, &[(0.1, 0.4)])], "phone AH"),
            (
                vec![timed("x", 0.1, 0.3, &[(0.2, 0.3), (0.1, 0.2)])],
                "phone AH",
            ),
        ] {
            let e = check_times(&words, 1.0).unwrap_err();
            assert!(e.contains(says) && e.contains("word"), "{e}");
        }
        let mut half = Word::untimed("h");
        half.start = Some(Seconds(0.1));
        assert!(check_times(&[half], 1.0).unwrap_err().contains("only one"));
    }
}
