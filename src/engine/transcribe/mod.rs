//! A transcript for a recording that has none: Whisper's words ([`crate::engine::asr`]),
//! then, for English, the forced aligner's times and phones for them (`engine::align`,
//! measured more exact than Whisper's own times). Each word's confidence combines both:
//! the lower of Whisper's probability and the aligner's goodness of pronunciation, so a
//! word either of them doubts is shown as doubtful. Hesitations Whisper leaves out are
//! looked for in the pauses ([`fillers`]) and become words marked as fillers. Used by
//! `retake transcribe` and by annotate's draft path.

pub mod fillers;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::engine::align::{self, AlignError, Alignment, ModelPaths, Timing};
use crate::engine::asr::{self, AsrError, Recognizer, WindowReport};
use crate::engine::job::{Cancelled, JobContext};
use crate::engine::media::{AudioReader, MediaError};
use crate::transcript;

#[derive(Debug, thiserror::Error)]
pub enum TranscribeError {
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error("{}: contains no audio stream to transcribe", path.display())]
    NoAudio { path: PathBuf },
    #[error(transparent)]
    Asr(#[from] AsrError),
    #[error("{}: {source}", path.display())]
    Align { path: PathBuf, source: AlignError },
    #[error("transcribe cancelled")]
    Cancelled(#[from] Cancelled),
}

#[derive(Debug, Clone)]
pub struct TranscribeOptions {
    /// Whisper model name ([`asr::DEFAULT_MODEL`]).
    pub model: String,
    /// Language code; `None` detects it.
    pub language: Option<String>,
}

impl Default for TranscribeOptions {
    fn default() -> Self {
        Self {
            model: asr::DEFAULT_MODEL.to_owned(),
            language: None,
        }
    }
}

/// One word of the draft.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DraftWord {
    pub text: String,
    /// Seconds, from the aligner; `None` when the language has no aligner (or, rarely, no
    /// placement at all worked).
    pub start: Option<f64>,
    pub end: Option<f64>,
    /// "aligned" (acoustically, with phones), "fallback" (warped from synthetic speech) or
    /// "none".
    pub timing: Timing,
    /// In [0, 1]: the lower of Whisper's probability and the aligner's confidence.
    pub confidence: f64,
    /// Whisper's own probability for the word.
    pub probability: f64,
    /// A hesitation ("um", "uh") rather than a word of the text.
    pub filler: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Draft {
    pub model: String,
    pub language: String,
    pub language_probability: f64,
    pub text: String,
    pub words: Vec<DraftWord>,
    pub windows: Vec<WindowReport>,
    pub audio_s: f64,
    pub elapsed_s: f64,
    /// The aligner's full output (phones), for annotate.
    #[serde(skip)]
    pub alignment: Option<Alignment>,
}

impl Draft {
    pub fn speed_x_realtime(&self) -> f64 {
        self.audio_s / self.elapsed_s.max(1e-9)
    }
}

/// Transcribe the speech of `media`: Whisper's words, aligned when the language is English.
pub fn transcribe_file(
    media: &Path,
    opts: &TranscribeOptions,
    ctx: &JobContext,
) -> Result<Draft, TranscribeError> {
    let started = std::time::Instant::now();
    ctx.report(0.0, "loading the Whisper model");
    let recognizer = Recognizer::load(&opts.model)?;
    ctx.check_cancelled()?;
    ctx.report(0.02, "decoding audio");
    let audio = AudioReader::open(media, Some(asr::SAMPLE_RATE as u32), Some(1))?
        .ok_or_else(|| TranscribeError::NoAudio {
            path: media.to_path_buf(),
        })?
        .read_all()?;
    let recognition =
        recognizer.recognize(&audio.data, opts.language.as_deref(), &ctx.sub(0.05, 0.85))?;
    let english = transcript::g2p::is_english(&recognition.language);
    let mut words = transcript::words_from_text(&recognition.text);
    let mut probabilities: Vec<f64> = (0..words.len())
        .map(|i| {
            if words.len() == recognition.words.len() {
                recognition.words[i].probability
            } else {
                mean(recognition.words.iter().map(|w| w.probability))
            }
        })
        .collect();
    let mut heard = vec![false; words.len()];
    let aligner_ran = english && !words.is_empty();
    let aligned = if aligner_ran {
        ctx.report(0.85, "aligning the words to the speech");
        let wrap = |source| TranscribeError::Align {
            path: media.to_path_buf(),
            source,
        };
        let model = ModelPaths::locate().map_err(wrap)?;
        match align::align(&words, &audio.data, &model, &ctx.sub(0.85, 0.93)) {
            Ok(first) => Some((first, model)),
            // Too quiet to align (or nothing spoken to align): Whisper's words stay untimed.
            Err(AlignError::Silent { .. } | AlignError::NoWords) => None,
            Err(e) => return Err(wrap(e)),
        }
    } else {
        None
    };
    let alignment = if let Some((first, model)) = aligned {
        ctx.check_cancelled()?;
        ctx.report(0.93, "listening for fillers in the pauses");
        let spans: Vec<(f64, f64)> = first
            .words
            .iter()
            .filter(|w| w.timing() != Timing::None)
            .filter_map(|w| Some((w.start?, w.end?)))
            .collect();
        let mut alignment = first;
        for f in fillers::find(&audio.data, &spans, &model).into_iter().rev() {
            let at = alignment
                .words
                .iter()
                .position(|w| w.start.is_some_and(|s| s > f.start))
                .unwrap_or(words.len());
            words.insert(at, crate::timeline::Word::untimed(f.word.text.clone()));
            probabilities.insert(at, f64::from(f.confidence));
            heard.insert(at, true);
            alignment.insert_word(at, f.word, f.phones);
        }
        Some(alignment)
    } else {
        None
    };
    let draft_words: Vec<DraftWord> = words
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let probability = probabilities[i];
            let aligned = alignment.as_ref().and_then(|a| a.words.get(i));
            let (start, end, aligner_conf) = match aligned {
                Some(a) if a.timing() != Timing::None => {
                    (a.start, a.end, a.confidence.map(f64::from))
                }
                _ => (None, None, None),
            };
            let confidence = match (aligner_conf, aligner_ran) {
                (Some(c), _) => probability.min(c),
                // No aligner for the language: Whisper's word alone.
                (None, false) => probability,
                // Spoken but not placed: never shown as confident.
                (None, true) => probability.min(0.25),
            };
            let key = transcript::match_key(&w.text);
            DraftWord {
                text: w.text.clone(),
                start,
                end,
                timing: aligned.map_or(Timing::None, |a| a.timing()),
                confidence,
                probability,
                filler: heard[i] || transcript::fillers::is_hesitation(&key),
            }
        })
        .collect();
    let text = draft_words
        .iter()
        .map(|w| w.text.as_str())
        .collect::<Vec<_>>()
        .join(" ");
    ctx.report(1.0, "done");
    Ok(Draft {
        model: recognizer.name.clone(),
        language: recognition.language,
        language_probability: recognition.language_probability,
        text,
        words: draft_words,
        windows: recognition.windows,
        audio_s: audio.duration_s(),
        elapsed_s: started.elapsed().as_secs_f64(),
        alignment,
    })
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}
