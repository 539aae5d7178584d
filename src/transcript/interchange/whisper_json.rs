//! Whisper's JSON output as a transcript to start from: openai-whisper and faster-whisper
//! (`segments[]` with `text` and optional `words[]`), WhisperX (`segments[].words[]` with
//! `score`), and the flat form (`words[]` of `word` or `text`, as `retake transcribe --json`
//! and the clips' reference files have). Word times become cue spans (the aligner re-times
//! the words); the words themselves stay untimed. Parsing only, no file access.

use serde_json::Value;

use super::{CueSpan, ImportedTranscript, InterchangeError};
use crate::timeline::Seconds;
use crate::transcript::normalize::words_from_text;

const FORMAT: &str = "Whisper JSON";

/// The words of a Whisper JSON transcript, with segment (or word) times as spans.
pub fn import_whisper_json(text: &str) -> Result<ImportedTranscript, InterchangeError> {
    let root: Value = serde_json::from_str(text).map_err(|e| InterchangeError::Syntax {
        format: FORMAT,
        line: e.line(),
        expected: "valid JSON",
        got: e.to_string(),
    })?;
    let structure = |expected: &'static str, got: String| InterchangeError::Syntax {
        format: FORMAT,
        line: 1,
        expected,
        got,
    };
    let Some(obj) = root.as_object() else {
        return Err(structure(
            "an object with \"segments\", \"words\" or \"text\"",
            kind(&root),
        ));
    };
    let mut out = ImportedTranscript {
        words: Vec::new(),
        cues: Vec::new(),
    };
    let mut push = |text: &str, start: Option<f64>, end: Option<f64>| {
        let from = out.words.len();
        out.words.extend(words_from_text(text));
        if let (Some(s), Some(e)) = (start, end) {
            if out.words.len() > from && e >= s {
                out.cues.push(CueSpan {
                    start: Seconds(s),
                    end: Seconds(e),
                    words: from..out.words.len(),
                });
            }
        }
    };
    if let Some(segments) = obj.get("segments") {
        let segments = segments
            .as_array()
            .ok_or_else(|| structure("\"segments\" to be a list", kind(segments)))?;
        for (i, seg) in segments.iter().enumerate() {
            match seg.get("words").and_then(Value::as_array) {
                Some(words) if !words.is_empty() => {
                    for (j, w) in words.iter().enumerate() {
                        let t = word_text(w).ok_or_else(|| {
                            structure(
                                "each word to have a \"word\" string",
                                format!("segments[{i}].words[{j}] = {w}"),
                            )
                        })?;
                        push(t, number(w, "start"), number(w, "end"));
                    }
                }
                _ => {
                    let t = seg.get("text").and_then(Value::as_str).ok_or_else(|| {
                        structure(
                            "each segment to have a \"text\" string",
                            format!("segments[{i}] = {seg}"),
                        )
                    })?;
                    push(t, number(seg, "start"), number(seg, "end"));
                }
            }
        }
    } else if let Some(words) = obj.get("words") {
        let words = words
            .as_array()
            .ok_or_else(|| structure("\"words\" to be a list", kind(words)))?;
        for (j, w) in words.iter().enumerate() {
            let t = word_text(w).ok_or_else(|| {
                structure(
                    "each word to have a \"word\" or \"text\" string",
                    format!("words[{j}] = {w}"),
                )
            })?;
            push(t, number(w, "start"), number(w, "end"));
        }
    } else if let Some(t) = obj.get("text").and_then(Value::as_str) {
        push(t, None, None);
    } else {
        return Err(structure(
            "an object with \"segments\", \"words\" or \"text\"",
            format!("keys {:?}", obj.keys().collect::<Vec<_>>()),
        ));
    }
    Ok(out)
}

fn word_text(w: &Value) -> Option<&str> {
    w.get("word")
        .or_else(|| w.get("text"))
        .and_then(Value::as_str)
}

fn number(v: &Value, key: &str) -> Option<f64> {
    v.get(key)
        .and_then(Value::as_f64)
        .filter(|x| x.is_finite() && *x >= 0.0)
}

fn kind(v: &Value) -> String {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(t: &ImportedTranscript) -> Vec<&str> {
        t.words.iter().map(|w| w.text.as_str()).collect()
    }

    #[test]
    fn reads_segments_words_and_flat_forms() {
        let openai =
            r#"{"text":" Hi there.","segments":[{"start":0.0,"end":1.2,"text":" Hi there."}]}"#;
        let t = import_whisper_json(openai).unwrap();
        assert_eq!(texts(&t), ["Hi", "there."]);
        assert_eq!(t.cues[0].words, 0..2);
        let whisperx = r#"{"segments":[{"start":0,"end":2,"text":"x","words":[
            {"word":"Hello,","start":0.1,"end":0.5,"score":0.9},{"word":"world","start":0.6,"end":1.0}]}]}"#;
        let t = import_whisper_json(whisperx).unwrap();
        assert_eq!(texts(&t), ["Hello,", "world"]);
        assert_eq!(t.cues.len(), 2);
        assert!(
            t.words.iter().all(|w| w.start.is_none()),
            "words stay untimed"
        );
        let flat =
            r#"{"model":"m","words":[{"word":" My","start":0.0,"end":0.96},{"text":"fellow"}]}"#;
        assert_eq!(texts(&import_whisper_json(flat).unwrap()), ["My", "fellow"]);
    }

    #[test]
    fn malformed_files_name_the_line_or_the_element() {
        let e = import_whisper_json("{\n\"segments\": [\n{\"text\": }\n]}").unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        let e = import_whisper_json(r#"{"words":[{"start":1}]}"#).unwrap_err();
        assert!(e.to_string().contains("words[0]"), "{e}");
        let e = import_whisper_json("[1,2]").unwrap_err();
        assert!(e.to_string().contains("a list"), "{e}");
    }
}
