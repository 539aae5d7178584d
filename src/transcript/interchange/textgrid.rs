//! Praat TextGrid (long text format) with two interval tiers, `words` and `phones`: writing
//! timed words, and reading such a grid back (as written by Praat or forced aligners such as
//! the Montreal Forced Aligner). Gaps become empty intervals, as Praat requires tiers to
//! cover the whole time range. Text in, text out; no I/O.

use crate::timeline::{Phone, Seconds, Word};

use super::{word_times, InterchangeError};

/// Gaps shorter than this (seconds) are treated as contiguous.
const EPS: f64 = 1e-9;

fn quote(text: &str) -> String {
    format!("\"{}\"", text.replace('"', "\"\""))
}

fn tier(
    name: &'static str,
    items: &[(f64, f64, String)],
    xmax: f64,
    out: &mut String,
    number: usize,
) -> Result<(), InterchangeError> {
    let mut intervals: Vec<(f64, f64, &str)> = Vec::new();
    let mut t = 0.0;
    for (index, (s, e, text)) in items.iter().enumerate() {
        if *s < t - EPS || e < s {
            return Err(InterchangeError::Overlap { tier: name, index });
        }
        if *s > t + EPS {
            intervals.push((t, *s, ""));
        }
        intervals.push((s.max(t), *e, text));
        t = *e;
    }
    if xmax > t + EPS || intervals.is_empty() {
        intervals.push((t, xmax, ""));
    }
    out.push_str(&format!(
        "    item [{number}]:\n        class = \"IntervalTier\" \n        name = {} \n        \
         xmin = 0 \n        xmax = {xmax} \n        intervals: size = {} \n",
        quote(name),
        intervals.len()
    ));
    for (k, (s, e, text)) in intervals.iter().enumerate() {
        out.push_str(&format!(
            "        intervals [{}]:\n            xmin = {s} \n            xmax = {e} \n            \
             text = {} \n",
            k + 1,
            quote(text)
        ));
    }
    Ok(())
}

/// A long-format TextGrid with a `words` and a `phones` tier; every word must be timed.
pub fn textgrid_from_words(words: &[Word]) -> Result<String, InterchangeError> {
    let mut word_items = Vec::with_capacity(words.len());
    let mut phone_items = Vec::new();
    for i in 0..words.len() {
        let (s, e) = word_times(words, i)?;
        word_items.push((s, e, words[i].text.clone()));
        phone_items.extend(
            words[i]
                .phones
                .iter()
                .map(|p| (p.start.0, p.end.0, p.symbol.clone())),
        );
    }
    let xmax = word_items
        .iter()
        .chain(&phone_items)
        .map(|x| x.1)
        .fold(0.0, f64::max);
    let mut out = format!(
        "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\nxmin = 0 \nxmax = {xmax} \n\
         tiers? <exists> \nsize = 2 \nitem []: \n"
    );
    tier("words", &word_items, xmax, &mut out, 1)?;
    tier("phones", &phone_items, xmax, &mut out, 2)?;
    Ok(out)
}

#[derive(Default)]
struct ParsedTier {
    name: String,
    intervals: Vec<(f64, f64, String)>,
}

fn value<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let rest = line.trim().strip_prefix(key)?.trim_start();
    Some(rest.strip_prefix('=')?.trim())
}

fn unquote(v: &str) -> String {
    let v = v.trim();
    let inner = v
        .strip_prefix('"')
        .and_then(|s| s.strip_suffix('"'))
        .unwrap_or(v);
    inner.replace("\"\"", "\"")
}

/// Reads a long-format TextGrid: the first tier named like `words` gives the words, the
/// first named like `phones` gives each word's phones (by time containment). Empty intervals
/// and silence labels (`sil`, `sp`, `<eps>`) are not words.
pub fn words_from_textgrid(text: &str) -> Result<Vec<Word>, InterchangeError> {
    let mut tiers: Vec<ParsedTier> = Vec::new();
    let mut pending: (Option<f64>, Option<f64>) = (None, None);
    let mut saw_header = false;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let bad = |expected| InterchangeError::Syntax {
            format: "TextGrid",
            line: i + 1,
            expected,
            got: raw.to_string(),
        };
        if line.starts_with("File type") {
            saw_header = line.contains("ooTextFile");
        } else if line.starts_with("class =") {
            tiers.push(ParsedTier::default());
        } else if let (Some(v), Some(t)) = (value(line, "name"), tiers.last_mut()) {
            t.name = unquote(v);
        } else if let Some(v) = value(line, "xmin") {
            pending.0 = Some(v.parse().map_err(|_| bad("a number after `xmin =`"))?);
        } else if let Some(v) = value(line, "xmax") {
            pending.1 = Some(v.parse().map_err(|_| bad("a number after `xmax =`"))?);
        } else if let Some(v) = value(line, "text") {
            let (Some(s), Some(e), Some(t)) = (pending.0, pending.1, tiers.last_mut()) else {
                return Err(bad("`xmin` and `xmax` before `text` inside a tier"));
            };
            t.intervals.push((s, e, unquote(v)));
        }
    }
    if !saw_header {
        return Err(InterchangeError::Syntax {
            format: "TextGrid",
            line: 1,
            expected: "`File type = \"ooTextFile\"` (long text format)",
            got: text.lines().next().unwrap_or("").to_string(),
        });
    }
    let find = |names: &[&str]| {
        tiers
            .iter()
            .find(|t| names.contains(&t.name.to_lowercase().as_str()))
    };
    let is_silence = |t: &str| matches!(t.trim(), "" | "sil" | "sp" | "spn" | "<eps>" | "SIL");
    let mut words: Vec<Word> = find(&["words", "word"])
        .map(|t| {
            t.intervals
                .iter()
                .filter(|(_, _, text)| !is_silence(text))
                .map(|(s, e, text)| Word {
                    text: text.clone(),
                    start: Some(Seconds(*s)),
                    end: Some(Seconds(*e)),
                    phones: Vec::new(),
                })
                .collect()
        })
        .unwrap_or_default();
    if let Some(phones) = find(&["phones", "phone", "phonemes"]) {
        for (s, e, sym) in phones.intervals.iter().filter(|x| !is_silence(&x.2)) {
            let mid = (s + e) / 2.0;
            if let Some(w) = words.iter_mut().find(|w| {
                w.start.is_some_and(|ws| ws.0 <= mid) && w.end.is_some_and(|we| mid <= we.0)
            }) {
                w.phones.push(Phone {
                    symbol: sym.clone(),
                    start: Seconds(*s),
                    end: Seconds(*e),
                });
            }
        }
    }
    Ok(words)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn word(text: &str, s: f64, e: f64, phones: &[(&str, f64, f64)]) -> Word {
        Word {
            text: text.into(),
            start: Some(Seconds(s)),
            end: Some(Seconds(e)),
            phones: phones
                .iter()
                .map(|(p, a, b)| Phone {
                    symbol: (*p).into(),
                    start: Seconds(*a),
                    end: Seconds(*b),
                })
                .collect(),
        }
    }

    #[test]
    fn writes_long_format_with_gaps_and_reads_it_back() {
        let words = vec![
            word("say", 0.1, 0.4, &[("S", 0.1, 0.2), ("EY1", 0.2, 0.4)]),
            word("\"hi\"", 0.6, 0.9, &[("HH", 0.6, 0.7), ("AY1", 0.7, 0.9)]),
        ];
        let tg = textgrid_from_words(&words).unwrap();
        assert!(tg.starts_with("File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n"));
        assert!(tg.contains("name = \"words\" \n        xmin = 0 \n        xmax = 0.9 \n        intervals: size = 4"), "{tg}");
        assert!(tg.contains("text = \"\"\"hi\"\"\" "), "quotes are doubled");
        assert!(
            tg.contains("intervals: size = 6"),
            "phones tier with 2 gaps"
        );
        assert_eq!(words_from_textgrid(&tg).unwrap(), words);
    }

    #[test]
    fn rejects_untimed_overlapping_and_foreign_input() {
        assert!(matches!(
            textgrid_from_words(&[Word::untimed("x")]),
            Err(InterchangeError::Untimed { index: 0, .. })
        ));
        let overlapping = [word("a", 0.0, 0.5, &[]), word("b", 0.4, 0.8, &[])];
        assert_eq!(
            textgrid_from_words(&overlapping),
            Err(InterchangeError::Overlap {
                tier: "words",
                index: 1
            })
        );
        assert!(words_from_textgrid("hello").is_err());
        let empty = textgrid_from_words(&[]).unwrap();
        assert!(empty.contains("intervals: size = 1"));
        assert!(words_from_textgrid(&empty).unwrap().is_empty());
    }
}
