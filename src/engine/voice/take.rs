//! Voices for new words other than the speaker's own (issue 7, options 2 and 3): an
//! espeak-ng TTS utterance, timed by the synthesizer itself ([`super::tts`]), or a recorded
//! take (a WAV of the new words), force-aligned with the same aligner as the source
//! (`engine::align`). Either way the new words' phones and their lengths come from the audio
//! that will be heard, and the video is retimed to it phone by phone.
//!
//! Reads files and runs espeak-ng; the plan only sees the prepared [`Take`]s.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::engine::align::{align, AlignError, AlignedPhone, ModelPaths};
use crate::engine::job::JobContext;
use crate::engine::media::{AudioReader, MediaError};

/// Which voice speaks new words.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum VoiceChoice {
    /// The speaker's own phones from the corpus, stretched (the default).
    #[default]
    Own,
    /// espeak-ng speaking the new words with `voice` (any language it has).
    Tts { voice: String },
    /// A recording of all new words, in order.
    Recorded { path: PathBuf },
}

impl VoiceChoice {
    /// `own`, `tts`, `tts:VOICE` or a path to a recording.
    pub fn parse(s: &str, language: &str) -> Self {
        match s {
            "own" => Self::Own,
            "tts" => Self::Tts {
                voice: default_tts_voice(language),
            },
            _ => match s.strip_prefix("tts:") {
                Some(v) => Self::Tts {
                    voice: v.to_string(),
                },
                None => Self::Recorded {
                    path: PathBuf::from(s),
                },
            },
        }
    }

    /// As [`VoiceChoice::parse`], for a value typed by the user (`--voice`): refuses an empty
    /// value, a malformed espeak-ng voice name, and a recording that is not an existing file,
    /// saying what was expected.
    pub fn from_arg(s: &str, language: &str) -> Result<Self, VoiceArgError> {
        let bad = |problem: String| VoiceArgError {
            value: s.to_string(),
            problem,
        };
        if s.trim().is_empty() {
            return Err(bad("it is empty".into()));
        }
        let choice = Self::parse(s, language);
        match &choice {
            Self::Own => {}
            Self::Tts { voice } if !crate::engine::phonetics::is_voice_name(voice) => {
                return Err(bad(format!(
                    "{voice:?} is not an espeak-ng voice name (letters, digits, '-', '_', '+'; e.g. tts:en-us)"
                )));
            }
            Self::Tts { .. } => {}
            Self::Recorded { path } if path.is_dir() => {
                return Err(bad(format!("{} is a folder", path.display())));
            }
            Self::Recorded { path } if !path.exists() => {
                return Err(bad(format!("there is no file {}", path.display())));
            }
            Self::Recorded { .. } => {}
        }
        Ok(choice)
    }

    pub fn describe(&self) -> String {
        match self {
            Self::Own => "own voice".into(),
            Self::Tts { voice } => format!("espeak-ng TTS ({voice})"),
            Self::Recorded { path } => format!("recorded take {}", path.display()),
        }
    }
}

/// The espeak-ng voice `tts` means for a project in `language`: the language itself, except
/// that plain English is American English (`en-us`; espeak-ng's `en` is British). On the
/// intelligibility benchmark (`tests/intelligibility.rs`, 35 inserted words over clip-a, -b
/// and -f) Whisper heard 21 words said by `en-us` against 15 by `en`.
pub fn default_tts_voice(language: &str) -> String {
    if language.eq_ignore_ascii_case("en") {
        "en-us".into()
    } else {
        language.to_string()
    }
}

/// A `--voice` value that names no voice.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--voice {value:?}: {problem}; expected own (the speaker's voice), tts, tts:VOICE (espeak-ng) or a WAV/audio file of the new words")]
pub struct VoiceArgError {
    pub value: String,
    pub problem: String,
}

#[derive(Debug, thiserror::Error)]
pub enum TakeError {
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error("{what}: aligning its audio to \"{text}\" failed: {source}")]
    Align {
        what: String,
        text: String,
        source: AlignError,
    },
    #[error("{}: has no audio stream (expected a recording of the new words)", path.display())]
    NoAudio { path: PathBuf },
    #[error("espeak-ng: {0}")]
    Tts(String),
    #[error("{what}: the words {words:?} could not be found in it (aligner gave no times); record them clearly, in order")]
    Unaligned { what: String, words: Vec<String> },
}

/// Prepared audio of new words: samples at the plan's rate and channel count, and where each
/// word and phone is (seconds into `audio`).
#[derive(Debug, Clone, PartialEq)]
pub struct Take {
    /// Where it came from, for the plan and messages.
    pub label: String,
    /// Interleaved, at `rate` with `channels`.
    pub audio: Arc<Vec<f32>>,
    pub rate: u32,
    pub channels: u16,
    /// Per word: its time span in the take.
    pub words: Vec<[f64; 2]>,
    /// Phones (ARPABET without stress, and `sp`) with times and their word.
    pub phones: Vec<AlignedPhone>,
}

impl Take {
    pub fn frames(&self) -> u64 {
        (self.audio.len() / usize::from(self.channels.max(1))) as u64
    }
}

fn read(path: &Path, rate: u32, channels: u16) -> Result<(Vec<f32>, Vec<f32>), TakeError> {
    let full = AudioReader::open(path, Some(rate), Some(channels))?
        .ok_or_else(|| TakeError::NoAudio {
            path: path.to_path_buf(),
        })?
        .read_all()?
        .data;
    let mono16 = AudioReader::open(path, Some(16_000), Some(1))?
        .ok_or_else(|| TakeError::NoAudio {
            path: path.to_path_buf(),
        })?
        .read_all()?
        .data;
    Ok((full, mono16))
}

fn aligned(
    label: String,
    text: &str,
    audio: Vec<f32>,
    mono16: &[f32],
    rate: u32,
    channels: u16,
    ctx: &JobContext,
) -> Result<Take, TakeError> {
    let words = crate::transcript::words_from_text(text);
    let model = ModelPaths::locate().map_err(|source| TakeError::Align {
        what: label.clone(),
        text: text.to_string(),
        source,
    })?;
    let a = align(&words, mono16, &model, ctx).map_err(|source| TakeError::Align {
        what: label.clone(),
        text: text.to_string(),
        source,
    })?;
    let missing: Vec<String> = a
        .words
        .iter()
        .filter(|w| w.start.is_none() || w.end.is_none())
        .map(|w| w.text.clone())
        .collect();
    if !missing.is_empty() || a.words.len() != words.len() {
        return Err(TakeError::Unaligned {
            what: label,
            words: missing,
        });
    }
    let spans = a
        .words
        .iter()
        .map(|w| [w.start.unwrap_or(0.0), w.end.unwrap_or(0.0)])
        .collect();
    Ok(Take {
        label,
        audio: Arc::new(audio),
        rate,
        channels,
        words: spans,
        phones: a.phones,
    })
}

/// A recording of `text` (all new words, in order), decoded to `rate`/`channels` and aligned.
pub fn recorded_take(
    path: &Path,
    text: &str,
    rate: u32,
    channels: u16,
    ctx: &JobContext,
) -> Result<Take, TakeError> {
    let (audio, mono16) = read(path, rate, channels)?;
    aligned(
        path.display().to_string(),
        text,
        audio,
        &mono16,
        rate,
        channels,
        ctx,
    )
}

/// espeak-ng saying `text` with `voice`, at `rate`/`channels`, timed by the synthesizer's own
/// phoneme events ([`super::tts`]): no aligner, so any espeak-ng language works.
pub fn tts_take(text: &str, voice: &str, rate: u32, channels: u16) -> Result<Take, TakeError> {
    let lib = crate::engine::espeak_lib::Library::get().map_err(|e| {
        TakeError::Tts(format!(
            "{e}; install the espeak-ng package (it brings the library)"
        ))
    })?;
    let speech = lib
        .synth(text, voice)
        .map_err(|e| TakeError::Tts(format!("voice `{voice}`: {e}")))?;
    let words: Vec<String> = crate::transcript::words_from_text(text)
        .into_iter()
        .map(|w| w.text)
        .collect();
    let label = format!("espeak-ng ({voice})");
    let (spans, phones) = super::tts::timed(&speech, &words, voice)
        .map_err(|e| TakeError::Tts(format!("voice `{voice}`: {e}")))?;
    if spans.iter().all(|s| s[1] <= s[0]) {
        return Err(TakeError::Tts(format!(
            "voice `{voice}` said no phoneme of {words:?}"
        )));
    }
    let audio = resampled(&speech, rate, channels)?;
    Ok(Take {
        label,
        audio: Arc::new(audio),
        rate,
        channels,
        words: spans,
        phones,
    })
}

/// The synthesizer's mono 16-bit speech at `rate` with `channels`, through the same decoder
/// and resampler as every other audio (a temporary WAV file).
fn resampled(
    speech: &crate::engine::espeak_lib::synth::Speech,
    rate: u32,
    channels: u16,
) -> Result<Vec<f32>, TakeError> {
    use std::io::Write;
    let io = |e: std::io::Error| {
        TakeError::Tts(format!("writing its speech to a temporary WAV file: {e}"))
    };
    let mut file = tempfile::Builder::new()
        .prefix("retake-tts-")
        .suffix(".wav")
        .tempfile()
        .map_err(io)?;
    let wav = crate::engine::media::pcm16_wav(speech.rate, 1, &speech.samples);
    file.write_all(&wav)
        .and_then(|()| file.flush())
        .map_err(io)?;
    let path = file.path().to_path_buf();
    let audio = AudioReader::open(&path, Some(rate), Some(channels))?
        .ok_or(TakeError::NoAudio { path })?
        .read_all()?
        .data;
    Ok(audio)
}

/// A take and the range of one insertion's words in it.
pub type TakeWords = (Arc<Take>, std::ops::Range<usize>);

/// The takes of a plan's new-word groups (`groups[k]` = the words of the k-th insertion):
/// TTS says each group on its own; a recording holds all groups in order. Returns, per
/// group, the take and the range of its words in it.
pub fn prepare(
    choice: &VoiceChoice,
    groups: &[Vec<String>],
    rate: u32,
    channels: u16,
    ctx: &JobContext,
) -> Result<Vec<TakeWords>, TakeError> {
    match choice {
        VoiceChoice::Own => Ok(Vec::new()),
        VoiceChoice::Tts { voice } => groups
            .iter()
            .map(|g| {
                let t = tts_take(&g.join(" "), voice, rate, channels)?;
                let n = t.words.len();
                Ok((Arc::new(t), 0..n))
            })
            .collect(),
        VoiceChoice::Recorded { path } => {
            if groups.is_empty() {
                return Ok(Vec::new());
            }
            let all: Vec<String> = groups.iter().flatten().cloned().collect();
            let take = Arc::new(recorded_take(path, &all.join(" "), rate, channels, ctx)?);
            let mut at = 0;
            Ok(groups
                .iter()
                .map(|g| {
                    let r = at..at + g.len();
                    at += g.len();
                    (Arc::clone(&take), r)
                })
                .collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voice_choices_parse() {
        assert_eq!(VoiceChoice::parse("own", "en"), VoiceChoice::Own);
        assert_eq!(
            VoiceChoice::parse("tts", "de"),
            VoiceChoice::Tts { voice: "de".into() }
        );
        assert_eq!(
            VoiceChoice::parse("tts", "en"),
            VoiceChoice::Tts {
                voice: "en-us".into()
            }
        );
        assert_eq!(
            VoiceChoice::parse("tts:en", "de"),
            VoiceChoice::Tts { voice: "en".into() }
        );
        assert_eq!(
            VoiceChoice::parse("tts:en-us", "de"),
            VoiceChoice::Tts {
                voice: "en-us".into()
            }
        );
        assert_eq!(
            VoiceChoice::parse("new.wav", "en"),
            VoiceChoice::Recorded {
                path: "new.wav".into()
            }
        );
    }

    #[test]
    fn typed_voice_values_that_name_no_voice_are_refused_with_the_choices() {
        let dir = tempfile::tempdir().unwrap();
        let take = dir.path().join("take.wav");
        std::fs::write(&take, b"RIFF").unwrap();
        assert_eq!(VoiceChoice::from_arg("own", "en"), Ok(VoiceChoice::Own));
        assert_eq!(
            VoiceChoice::from_arg(take.to_str().unwrap(), "en"),
            Ok(VoiceChoice::Recorded { path: take })
        );
        for (value, says) in [
            ("", "empty"),
            ("bogus", "no file bogus"),
            ("tts:", "not an espeak-ng voice"),
            ("tts:en us", "not an espeak-ng voice"),
            (dir.path().to_str().unwrap(), "is a folder"),
        ] {
            let e = VoiceChoice::from_arg(value, "en").unwrap_err().to_string();
            assert!(
                e.contains(says) && e.contains("expected own"),
                "{value:?}: {e}"
            );
        }
    }

    #[test]
    fn tts_take_is_timed_word_by_word() {
        let t = tts_take("hello wonderful world", "en", 44_100, 2).expect("espeak-ng");
        assert_eq!(t.words.len(), 3);
        assert_eq!((t.rate, t.channels), (44_100, 2));
        let dur = t.frames() as f64 / 44_100.0;
        assert!(dur > 0.8 && dur < 4.0, "{dur}");
        for w in t.words.windows(2) {
            assert!(w[0][1] <= w[1][0] + 1e-6 && w[0][0] < w[0][1]);
        }
        let speech: Vec<&AlignedPhone> = t.phones.iter().filter(|p| p.label != "sp").collect();
        assert!(speech.len() >= 10, "{:?}", t.phones);
        assert!(speech.iter().all(|p| p.end > p.start));
        // English phonemes in the corpus's ARPABET.
        let labels: Vec<&str> = speech.iter().map(|p| p.label.as_str()).collect();
        assert_eq!(&labels[..4], ["HH", "AH", "L", "OW"], "{labels:?}");
    }

    #[test]
    fn german_french_and_spanish_takes_need_no_aligner_and_keep_ipa() {
        for (voice, text, words, sound) in [
            ("de", "Wir sehen uns morgen kurz.", 5, "ʊɐ"),
            ("fr", "Nous nous verrons demain.", 4, "ʁ"),
            ("es", "Nos vemos mañana.", 3, "ɲ"),
        ] {
            let t = tts_take(text, voice, 48_000, 1).expect(voice);
            assert_eq!(t.words.len(), words, "{voice}");
            assert!(
                t.words.iter().all(|w| w[1] > w[0]),
                "{voice}: {:?}",
                t.words
            );
            let labels: Vec<&str> = t.phones.iter().map(|p| p.label.as_str()).collect();
            assert!(labels.contains(&sound), "{voice}: {labels:?}");
            for p in &t.phones {
                assert!(
                    crate::transcript::viseme::viseme_of(&p.label).is_some() || p.label == "sp",
                    "{voice}: {p:?}"
                );
            }
            let secs = t.frames() as f64 / 48_000.0;
            let last = t.words.last().unwrap()[1];
            assert!(
                last <= secs + 1e-6 && last > secs - 0.5,
                "{voice}: {last} of {secs}"
            );
        }
    }
}
