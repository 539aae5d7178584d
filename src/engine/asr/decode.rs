//! Greedy decoding of one 30 s window: the prompt (previous text, start of transcript,
//! language, task, no timestamps), Whisper's token suppression, the no-speech test on the
//! start-of-transcript position, and the repetition test (zlib compression ratio) that sends
//! a looping window back without its previous-text prompt. Also language identification.

use std::io::Write;

use super::model::{CrossKv, Whisper};
use super::ops::log_softmax;
use super::vocab::Vocab;

/// A window whose no-speech probability is above this and whose mean token log
/// probability is below [`LOGPROB_THRESHOLD`] is silence (Whisper's defaults).
pub const NO_SPEECH_THRESHOLD: f64 = 0.6;
pub const LOGPROB_THRESHOLD: f64 = -1.0;
/// Text whose zlib compression ratio is above this is a repetition loop.
pub const COMPRESSION_THRESHOLD: f64 = 2.4;
/// Previous-text tokens kept in the prompt (Whisper keeps the last 223).
const MAX_PROMPT: usize = 223;

/// One decoded token and its probability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Token {
    pub id: u32,
    pub logprob: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct WindowText {
    pub tokens: Vec<Token>,
    pub no_speech_prob: f64,
    pub avg_logprob: f64,
    pub compression_ratio: f64,
}

impl WindowText {
    /// Whisper's silence rule.
    pub fn is_silence(&self) -> bool {
        self.no_speech_prob > NO_SPEECH_THRESHOLD && self.avg_logprob < LOGPROB_THRESHOLD
    }
}

/// The most probable language of the window and its probability.
pub fn detect_language(model: &Whisper, vocab: &Vocab, cross: &CrossKv) -> (String, f64) {
    let mut state = model.new_state();
    let logits = model.decode(&[vocab.sot], cross, &mut state, &[0]);
    let Some(logits) = logits.first() else {
        return ("en".into(), 0.0);
    };
    let lang_logits: Vec<f32> = vocab
        .languages
        .iter()
        .map(|(id, _)| {
            logits
                .get(*id as usize)
                .copied()
                .unwrap_or(f32::NEG_INFINITY)
        })
        .collect();
    let lp = log_softmax(&lang_logits);
    lp.iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, &p)| (vocab.languages[i].1.clone(), p.exp()))
        .unwrap_or_else(|| ("en".into(), 0.0))
}

/// Decode one window greedily; `previous` is the text tokens of the windows before it.
pub fn decode_window(
    model: &Whisper,
    vocab: &Vocab,
    cross: &CrossKv,
    language: u32,
    previous: &[u32],
) -> WindowText {
    let first = decode_once(model, vocab, cross, language, previous);
    if first.compression_ratio > COMPRESSION_THRESHOLD && !previous.is_empty() {
        let again = decode_once(model, vocab, cross, language, &[]);
        if again.compression_ratio < first.compression_ratio {
            return again;
        }
    }
    first
}

fn decode_once(
    model: &Whisper,
    vocab: &Vocab,
    cross: &CrossKv,
    language: u32,
    previous: &[u32],
) -> WindowText {
    let mut prompt = Vec::new();
    if !previous.is_empty() {
        prompt.push(vocab.start_of_prev);
        prompt.extend_from_slice(&previous[previous.len().saturating_sub(MAX_PROMPT)..]);
    }
    let sot_index = prompt.len();
    prompt.extend([vocab.sot, language, vocab.transcribe, vocab.no_timestamps]);
    let max_new = (model.max_positions() / 2).min(model.max_positions() - prompt.len());

    let mut state = model.new_state();
    let rows = model.decode(&prompt, cross, &mut state, &[sot_index, prompt.len() - 1]);
    let no_speech_prob = rows
        .first()
        .map(|l| log_softmax(l)[vocab.no_speech as usize].exp())
        .unwrap_or(0.0);
    let mut logits = rows.get(1).cloned().unwrap_or_default();
    let mut tokens: Vec<Token> = Vec::new();
    let mut sum_logprob = 0.0;
    for step in 0..max_new {
        suppress(&mut logits, vocab, step == 0);
        let lp = log_softmax(&logits);
        let Some((id, &logprob)) = lp.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
            break;
        };
        let id = id as u32;
        sum_logprob += logprob;
        if id == vocab.eot {
            break;
        }
        tokens.push(Token { id, logprob });
        match model.decode(&[id], cross, &mut state, &[0]).pop() {
            Some(l) => logits = l,
            None => break,
        }
    }
    let ids: Vec<u32> = tokens.iter().map(|t| t.id).collect();
    let text = vocab.text(&ids);
    WindowText {
        avg_logprob: sum_logprob / (tokens.len() + 1) as f64,
        compression_ratio: compression_ratio(&text),
        no_speech_prob,
        tokens,
    }
}

/// Whisper's suppression: its list of non-speech tokens at every step, blank and
/// end-of-text at the first, and every special or timestamp token except end-of-text.
fn suppress(logits: &mut [f32], vocab: &Vocab, first: bool) {
    let mut mask = |ids: &[u32]| {
        for &id in ids {
            if let Some(l) = logits.get_mut(id as usize) {
                *l = f32::NEG_INFINITY;
            }
        }
    };
    mask(&vocab.suppress);
    if first {
        mask(&vocab.suppress_at_begin);
    }
    for l in logits.iter_mut().skip(vocab.eot as usize + 1) {
        *l = f32::NEG_INFINITY;
    }
}

/// `len(text) / len(zlib(text))`, Whisper's measure of repetition.
pub fn compression_ratio(text: &str) -> f64 {
    if text.is_empty() {
        return 0.0;
    }
    let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    if enc.write_all(text.as_bytes()).is_err() {
        return 0.0;
    }
    match enc.finish() {
        Ok(z) if !z.is_empty() => text.len() as f64 / z.len() as f64,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repetition_compresses_and_speech_does_not() {
        let speech = "So the first thing I want to talk about is how we got here, and why.";
        let loop_text = "thank you thank you thank you ".repeat(12);
        assert!(compression_ratio(speech) < COMPRESSION_THRESHOLD);
        assert!(compression_ratio(&loop_text) > COMPRESSION_THRESHOLD);
        assert_eq!(compression_ratio(""), 0.0);
    }
}
