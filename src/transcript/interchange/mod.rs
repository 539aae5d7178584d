//! Transcript interchange formats: import plain text, SRT, WebVTT and Whisper JSON; export words and
//! phones as SRT, WebVTT and Praat TextGrid (long format), and read TextGrids back (the
//! format forced aligners write).
//!
//! Parsers take text and return values or an error naming the line and what was expected;
//! exporters need timed words and say which word is untimed. No file access here: the engine
//! reads and writes the files.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::timeline::{Seconds, Word};

use super::normalize::words_from_text;

pub mod subtitles;
pub mod textgrid;
pub mod whisper_json;

pub use subtitles::{parse_srt, parse_vtt, srt_from_words, vtt_from_words};
pub use textgrid::{textgrid_from_words, words_from_textgrid};
pub use whisper_json::import_whisper_json;

/// One subtitle cue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cue {
    pub start: Seconds,
    pub end: Seconds,
    /// Text with markup removed and lines joined by spaces.
    pub text: String,
}

/// Words of an imported transcript, with the cue times that bracket them when the source had
/// any (the aligner can use these as constraints; the words themselves stay untimed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportedTranscript {
    pub words: Vec<Word>,
    pub cues: Vec<CueSpan>,
}

/// The words `words` were spoken between `start` and `end`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CueSpan {
    pub start: Seconds,
    pub end: Seconds,
    pub words: Range<usize>,
}

/// What an exported cue or interval holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// One cue per word.
    Words,
    /// One cue per phone.
    Phones,
    /// One cue per sentence.
    Sentences,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InterchangeError {
    #[error("{format} line {line}: expected {expected}, got {got:?}")]
    Syntax {
        format: &'static str,
        line: usize,
        expected: &'static str,
        got: String,
    },
    #[error("{format} line {line}: cue ends before it starts")]
    Backwards { format: &'static str, line: usize },
    #[error("word {index} ({text:?}) has no start/end time; align the transcript first")]
    Untimed { index: usize, text: String },
    #[error("{tier} tier: interval {index} starts before the previous one ends")]
    Overlap { tier: &'static str, index: usize },
}

/// Plain text: every token is a word, no times.
pub fn import_plain(text: &str) -> ImportedTranscript {
    ImportedTranscript {
        words: words_from_text(text),
        cues: Vec::new(),
    }
}

/// Words of a list of cues, with each cue's span.
pub fn import_cues(cues: &[Cue]) -> ImportedTranscript {
    let mut words = Vec::new();
    let mut spans = Vec::new();
    for cue in cues {
        let start = words.len();
        words.extend(words_from_text(&cue.text));
        if words.len() > start {
            spans.push(CueSpan {
                start: cue.start,
                end: cue.end,
                words: start..words.len(),
            });
        }
    }
    ImportedTranscript { words, cues: spans }
}

/// An SRT file's words and cue spans.
pub fn import_srt(text: &str) -> Result<ImportedTranscript, InterchangeError> {
    parse_srt(text).map(|c| import_cues(&c))
}

/// A WebVTT file's words and cue spans.
pub fn import_vtt(text: &str) -> Result<ImportedTranscript, InterchangeError> {
    parse_vtt(text).map(|c| import_cues(&c))
}

/// Start and end of word `index`, or the error naming it.
pub(crate) fn word_times(words: &[Word], index: usize) -> Result<(f64, f64), InterchangeError> {
    let w = &words[index];
    match (w.start, w.end) {
        (Some(s), Some(e)) => Ok((s.0, e.0)),
        _ => Err(InterchangeError::Untimed {
            index,
            text: w.text.clone(),
        }),
    }
}
