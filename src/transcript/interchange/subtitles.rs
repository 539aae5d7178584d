//! SRT and WebVTT: parsing cues (markup stripped) and writing timed words, phones or
//! sentences as cues. Text in, text out; no I/O.

use crate::timeline::{Seconds, Word};
use crate::transcript::normalize::sentences;

use super::{word_times, Cue, InterchangeError, Level};

/// `h:mm:ss,mmm` (SRT, `sep = ','`) or `hh:mm:ss.mmm` (WebVTT, `sep = '.'`).
fn timestamp(seconds: f64, sep: char) -> String {
    let ms = (seconds.max(0.0) * 1000.0).round() as u64;
    let (h, m, s, f) = (ms / 3_600_000, ms / 60_000 % 60, ms / 1000 % 60, ms % 1000);
    format!("{h:02}:{m:02}:{s:02}{sep}{f:03}")
}

/// Parses `[hh:]mm:ss[,.]mmm`.
fn parse_timestamp(s: &str) -> Option<f64> {
    let s = s.trim();
    let (clock, frac) = s.rsplit_once([',', '.'])?;
    if frac.len() != 3 || !frac.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let parts: Vec<&str> = clock.split(':').collect();
    if parts.len() < 2 || parts.len() > 3 || parts.iter().any(|p| p.is_empty()) {
        return None;
    }
    let mut total = 0.0;
    for p in &parts {
        if !p.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        total = total * 60.0 + p.parse::<f64>().ok()?;
    }
    let ms: f64 = frac.parse().ok()?;
    Some(total + ms / 1000.0)
}

/// Parses `start --> end [settings]`.
fn parse_timing(line: &str) -> Option<(f64, f64)> {
    let (a, b) = line.split_once("-->")?;
    let end = b.split_whitespace().next()?;
    Some((parse_timestamp(a)?, parse_timestamp(end)?))
}

/// Removes `<…>` and `{…}` markup and decodes the common entities.
fn strip_markup(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut depth: Option<char> = None;
    for c in text.chars() {
        match (depth, c) {
            (None, '<') => depth = Some('>'),
            (None, '{') => depth = Some('}'),
            (Some(close), c) if c == close => depth = None,
            (Some(_), _) => {}
            (None, c) => out.push(c),
        }
    }
    out.replace("&amp;", "&")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&nbsp;", " ")
        .replace("&lrm;", "")
        .replace("&rlm;", "")
}

/// Blocks of non-empty lines with the 1-based number of their first line.
fn blocks(text: &str) -> Vec<(usize, Vec<&str>)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    let mut current: Vec<&str> = Vec::new();
    let mut first = 0;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() {
            if !current.is_empty() {
                out.push((first, std::mem::take(&mut current)));
            }
        } else {
            if current.is_empty() {
                first = i + 1;
            }
            current.push(line);
        }
    }
    if !current.is_empty() {
        out.push((first, current));
    }
    out
}

fn cue_from_block(
    format: &'static str,
    first: usize,
    lines: &[&str],
) -> Result<Cue, InterchangeError> {
    let Some(t) = lines.iter().position(|l| l.contains("-->")) else {
        // After a cue number the timing line is the next one: name that line.
        let numbered = lines.len() > 1 && lines[0].trim().chars().all(|c| c.is_ascii_digit());
        let at = usize::from(numbered);
        return Err(InterchangeError::Syntax {
            format,
            line: first + at,
            expected: "a cue timing line `00:00:01,000 --> 00:00:02,000`",
            got: lines.get(at).map(|l| l.to_string()).unwrap_or_default(),
        });
    };
    let line = first + t;
    let (start, end) = parse_timing(lines[t]).ok_or_else(|| InterchangeError::Syntax {
        format,
        line,
        expected: "`start --> end` with times like 00:00:01,000",
        got: lines[t].to_string(),
    })?;
    if end < start {
        return Err(InterchangeError::Backwards { format, line });
    }
    let text: Vec<String> = lines[t + 1..]
        .iter()
        .map(|l| strip_markup(l).trim().to_string())
        .filter(|l| !l.is_empty())
        .collect();
    Ok(Cue {
        start: Seconds(start),
        end: Seconds(end),
        text: text.join(" "),
    })
}

/// Parses SubRip (`.srt`).
pub fn parse_srt(text: &str) -> Result<Vec<Cue>, InterchangeError> {
    blocks(text)
        .iter()
        .map(|(first, lines)| cue_from_block("SRT", *first, lines))
        .collect()
}

/// Parses WebVTT (`.vtt`): the `WEBVTT` header is required; NOTE, STYLE and REGION blocks
/// are skipped.
pub fn parse_vtt(text: &str) -> Result<Vec<Cue>, InterchangeError> {
    let all = blocks(text);
    let Some((_, header)) = all.first() else {
        return Err(InterchangeError::Syntax {
            format: "WebVTT",
            line: 1,
            expected: "the `WEBVTT` header",
            got: String::new(),
        });
    };
    if !header[0].starts_with("WEBVTT") {
        return Err(InterchangeError::Syntax {
            format: "WebVTT",
            line: 1,
            expected: "the `WEBVTT` header",
            got: header[0].to_string(),
        });
    }
    // The header block may run straight into a cue when no blank line follows it.
    let mut cues = Vec::new();
    if header.iter().any(|l| l.contains("-->")) {
        let t = header.iter().position(|l| l.contains("-->")).unwrap_or(0);
        let start = header[..t].len().saturating_sub(1);
        cues.push(cue_from_block("WebVTT", 1 + start, &header[start..])?);
    }
    for (first, lines) in &all[1..] {
        let head = lines[0];
        if ["NOTE", "STYLE", "REGION"]
            .iter()
            .any(|k| head == *k || head.starts_with(&format!("{k} ")))
        {
            continue;
        }
        cues.push(cue_from_block("WebVTT", *first, lines)?);
    }
    Ok(cues)
}

/// The cues to export at `level`.
pub fn cues_from_words(words: &[Word], level: Level) -> Result<Vec<Cue>, InterchangeError> {
    let mut cues = Vec::new();
    match level {
        Level::Words => {
            for i in 0..words.len() {
                let (s, e) = word_times(words, i)?;
                cues.push(Cue {
                    start: Seconds(s),
                    end: Seconds(e),
                    text: words[i].text.clone(),
                });
            }
        }
        Level::Phones => {
            for w in words {
                cues.extend(w.phones.iter().map(|p| Cue {
                    start: p.start,
                    end: p.end,
                    text: p.symbol.clone(),
                }));
            }
        }
        Level::Sentences => {
            for r in sentences(words) {
                let (s, _) = word_times(words, r.start)?;
                let (_, e) = word_times(words, r.end - 1)?;
                let text: Vec<&str> = words[r].iter().map(|w| w.text.as_str()).collect();
                cues.push(Cue {
                    start: Seconds(s),
                    end: Seconds(e),
                    text: text.join(" "),
                });
            }
        }
    }
    Ok(cues)
}

/// SubRip text for timed words.
pub fn srt_from_words(words: &[Word], level: Level) -> Result<String, InterchangeError> {
    let mut out = String::new();
    for (i, c) in cues_from_words(words, level)?.iter().enumerate() {
        out.push_str(&format!(
            "{}\n{} --> {}\n{}\n\n",
            i + 1,
            timestamp(c.start.0, ','),
            timestamp(c.end.0, ','),
            c.text
        ));
    }
    Ok(out)
}

/// WebVTT text for timed words.
pub fn vtt_from_words(words: &[Word], level: Level) -> Result<String, InterchangeError> {
    let mut out = String::from("WEBVTT\n\n");
    for c in cues_from_words(words, level)? {
        let text = c
            .text
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;");
        out.push_str(&format!(
            "{} --> {}\n{}\n\n",
            timestamp(c.start.0, '.'),
            timestamp(c.end.0, '.'),
            text
        ));
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::timeline::Phone;
    use crate::transcript::interchange::{import_srt, import_vtt};

    fn timed(text: &str, s: f64, e: f64) -> Word {
        let mut w = Word::untimed(text);
        w.start = Some(Seconds(s));
        w.end = Some(Seconds(e));
        w
    }

    #[test]
    fn srt_parses_with_markup_crlf_and_missing_indices() {
        let srt = "\u{feff}1\r\n00:00:01,000 --> 00:00:02,500\r\n<i>Hello,</i> world.\r\n\r\n\
                   00:00:03,000 --> 00:00:04,000 X1:0\r\n{\\an8}Second\r\nline\r\n";
        let cues = parse_srt(srt).unwrap();
        assert_eq!(cues.len(), 2);
        assert_eq!(cues[0].text, "Hello, world.");
        assert_eq!((cues[0].start, cues[0].end), (Seconds(1.0), Seconds(2.5)));
        assert_eq!(cues[1].text, "Second line");
        let imported = import_srt(srt).unwrap();
        assert_eq!(imported.words.len(), 4);
        assert_eq!(imported.cues[1].words, 2..4);
    }

    #[test]
    fn srt_errors_name_the_line() {
        // After the cue number, the line that should be the timing line is named.
        let err = parse_srt("1\n00:00:01,000 -> 00:00:02,000\nhi\n").unwrap_err();
        assert!(
            matches!(err, InterchangeError::Syntax { line: 2, .. }),
            "{err}"
        );
        let err = parse_srt("hello\nthere\n").unwrap_err();
        assert!(
            matches!(err, InterchangeError::Syntax { line: 1, .. }),
            "{err}"
        );
        let err = parse_srt("\n\n1\n00:00:0x,000 --> 00:00:02,000\nhi\n").unwrap_err();
        assert!(
            matches!(err, InterchangeError::Syntax { line: 4, .. }),
            "{err}"
        );
        let err = parse_srt("1\n00:00:03,000 --> 00:00:02,000\nhi\n").unwrap_err();
        assert_eq!(
            err,
            InterchangeError::Backwards {
                format: "SRT",
                line: 2
            }
        );
    }

    #[test]
    fn vtt_parses_header_notes_ids_and_voice_tags() {
        let vtt = "WEBVTT - demo\n\nNOTE a comment\nspanning lines\n\nSTYLE\n::cue {}\n\n\
                   intro\n01:02.000 --> 01:03.250 align:start\n<v Ann>Hi &amp; bye\n\n\
                   01:00:00.000 --> 01:00:01.000\n<c.loud>Later</c>\n";
        let cues = parse_vtt(vtt).unwrap();
        assert_eq!(cues.len(), 2);
        assert_eq!(cues[0].text, "Hi & bye");
        assert_eq!(cues[0].start, Seconds(62.0));
        assert_eq!(cues[1].start, Seconds(3600.0));
        assert!(parse_vtt("1\n00:01.000 --> 00:02.000\nx").is_err());
        assert_eq!(import_vtt(vtt).unwrap().words.len(), 4);
    }

    #[test]
    fn export_round_trips_through_import() {
        let mut words = vec![
            timed("Hello,", 0.0, 0.42),
            timed("world.", 0.5, 1.0),
            timed("Bye.", 61.25, 3725.5),
        ];
        words[0].phones = vec![Phone {
            symbol: "HH".into(),
            start: Seconds(0.0),
            end: Seconds(0.1),
        }];
        let srt = srt_from_words(&words, Level::Words).unwrap();
        assert!(
            srt.starts_with("1\n00:00:00,000 --> 00:00:00,420\nHello,\n\n"),
            "{srt}"
        );
        assert!(srt.contains("01:02:05,500"));
        let back = parse_srt(&srt).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[2].end, Seconds(3725.5));
        let vtt = vtt_from_words(&words, Level::Sentences).unwrap();
        let back = parse_vtt(&vtt).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].text, "Hello, world.");
        assert_eq!((back[0].start, back[0].end), (Seconds(0.0), Seconds(1.0)));
        let phones = parse_srt(&srt_from_words(&words, Level::Phones).unwrap()).unwrap();
        assert_eq!(phones[0].text, "HH");
        let err = srt_from_words(&[Word::untimed("x")], Level::Words).unwrap_err();
        assert_eq!(
            err,
            InterchangeError::Untimed {
                index: 0,
                text: "x".into()
            }
        );
    }
}
