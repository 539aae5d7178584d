//! The aligner's output and how raw PocketSphinx segments become it: words with times,
//! confidence and the pronunciation chosen; phones with times, silences as `sp`.

use serde::{Deserialize, Serialize};
use std::ops::Range;

use super::samples::Samples;
use super::sphinx::{RawSegment, FRAME_RATE};
use super::AlignError;
use crate::timeline::Word;

/// One display word of the transcript, timed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignedWord {
    pub text: String,
    /// Seconds; `None` when the word could not be aligned (or is not spoken, e.g. "—").
    pub start: Option<f64>,
    pub end: Option<f64>,
    /// Goodness of pronunciation in (0, 1]: the forced path's mean per-frame acoustic
    /// log-likelihood against the best-fitting sound of each frame (1 = nothing fits better).
    pub confidence: Option<f32>,
    /// The pronunciation the aligner chose (model phones, space-separated), e.g. "r eh d" for
    /// "read(2)".
    pub pronunciation: Option<String>,
    /// Placed by the acoustic aligner (with phones).
    pub aligned: bool,
    /// How the word got its times: "aligned", "fallback" (warped from synthetic speech, no
    /// phones, low confidence) or "none". Absent in files written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
}

/// How a word got its times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Timing {
    Aligned,
    Fallback,
    None,
}

impl AlignedWord {
    /// How the word got its times (older files: from `aligned` and the times).
    pub fn timing(&self) -> Timing {
        self.timing.unwrap_or(match (self.aligned, self.start) {
            (true, _) => Timing::Aligned,
            (false, Some(_)) => Timing::Fallback,
            (false, None) => Timing::None,
        })
    }
}

/// One phone, or a silence (`sp`, with `word: None`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignedPhone {
    /// ARPABET without stress (upper case), or `sp`.
    pub label: String,
    pub start: f64,
    pub end: f64,
    /// Index of the display word this phone belongs to.
    pub word: Option<usize>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    pub words: Vec<AlignedWord>,
    pub phones: Vec<AlignedPhone>,
    /// Display words that are spoken but got no times.
    pub unaligned_words: Vec<usize>,
}

/// A stretch of the recording aligned on its own: a run of spoken tokens and the samples
/// that hold them.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Piece {
    pub tokens: Range<usize>,
    pub samples: Range<usize>,
}

impl Piece {
    /// Two pieces: the tokens split in the middle, the audio at the quietest 50 ms window of
    /// its middle third (a pause is the likeliest place between two words).
    pub fn halves(&self, pcm: &Samples) -> Result<(Piece, Piece), AlignError> {
        let mid_tok = self.tokens.start + self.tokens.len() / 2;
        let len = self.samples.len();
        let (from, to) = (
            self.samples.start + len / 3,
            self.samples.start + 2 * len / 3,
        );
        let audio = pcm.window(from..to)?;
        let win = 800;
        let mut best = (f64::MAX, (from + to) / 2);
        let mut at = 0;
        while at + win <= audio.len() {
            let e: f64 = audio[at..at + win]
                .iter()
                .map(|&s| (s as f64).powi(2))
                .sum();
            if e < best.0 {
                best = (e, from + at + win / 2);
            }
            at += win / 2;
        }
        Ok((
            Piece {
                tokens: self.tokens.start..mid_tok,
                samples: self.samples.start..best.1,
            },
            Piece {
                tokens: mid_tok..self.tokens.end,
                samples: best.1..self.samples.end,
            },
        ))
    }
}

/// Goodness of pronunciation: PocketSphinx normalizes acoustic scores in every frame by the
/// best senone of that frame, so a phone's score is its log-likelihood deficit against the
/// best-fitting sound, frame by frame (0 = nothing fits better). Units: log base 1.0001 of
/// senone scores shifted right by 10 bits, i.e. 1024e-4 nats. The mean deficit per frame,
/// in nats, is mapped to (0, 1] with scale [`GOP_NATS_PER_FRAME`] (deficit = scale → 1/e).
/// On clip-d the right transcript's words mostly have deficits of 0.3–1.7 nats/frame and an
/// unrelated transcript's 2–4.6.
fn confidence(forced: f64, frames: i32) -> f32 {
    let deficit_nats = (-forced / frames.max(1) as f64 * 1024e-4).max(0.0);
    (-deficit_nats / GOP_NATS_PER_FRAME).exp() as f32
}

/// Scale of the confidence mapping (see [`confidence`]).
pub const GOP_NATS_PER_FRAME: f64 = 2.0;

/// A word's acoustic score: PocketSphinx scores phones (and states), not word segments, so
/// the word's score is the sum over its phones.
fn segment_score(seg: &RawSegment) -> f64 {
    if seg.children.is_empty() {
        seg.score as f64
    } else {
        seg.children.iter().map(segment_score).sum()
    }
}

/// A spoken token with its forced-alignment segment (phones as children).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TimedToken {
    pub token: usize,
    pub segment: RawSegment,
}

/// `seg` moved later by `offset` frames (a piece's own times → the recording's).
pub(super) fn shifted(mut seg: RawSegment, offset: i32) -> RawSegment {
    seg.start += offset;
    for c in &mut seg.children {
        *c = shifted(c.clone(), offset);
    }
    seg
}

/// `seg` (and its children) limited to frames `[lo, hi)`, keeping at least one frame each.
pub(super) fn clipped(mut seg: RawSegment, (lo, hi): (i32, i32)) -> RawSegment {
    let end = (seg.start + seg.frames).min(hi);
    seg.start = seg.start.clamp(lo, (hi - 1).max(lo));
    seg.frames = (end - seg.start).max(1);
    seg.children = seg
        .children
        .into_iter()
        .map(|c| clipped(c, (seg.start, seg.start + seg.frames)))
        .collect();
    seg
}

fn secs(frames: i32) -> f64 {
    frames as f64 / FRAME_RATE
}

/// Build the alignment of the display `words` from timed tokens (`flat[i].0` is the display
/// word of token `i`; `timed` holds (token index, word segment with phone children)).
pub(super) fn assemble(
    words: &[Word],
    flat: &[(usize, String)],
    mut timed: Vec<TimedToken>,
    duration_s: f64,
) -> Alignment {
    timed.sort_by_key(|t| t.token);
    let mut out: Vec<AlignedWord> = words
        .iter()
        .map(|w| AlignedWord {
            text: w.text.clone(),
            start: None,
            end: None,
            confidence: None,
            pronunciation: None,
            aligned: false,
            timing: None,
        })
        .collect();
    let mut phones = Vec::new();
    let mut token_timed = vec![false; flat.len()];
    for t in &timed {
        let (tok, seg) = (&t.token, &t.segment);
        token_timed[*tok] = true;
        let wi = flat[*tok].0;
        let w = &mut out[wi];
        let (s, e) = (secs(seg.start), secs(seg.start + seg.frames));
        w.start = Some(w.start.map_or(s, |x| x.min(s)));
        w.end = Some(w.end.map_or(e, |x| x.max(e)));
        let c = confidence(segment_score(seg), seg.frames);
        w.confidence = Some(w.confidence.map_or(c, |x: f32| x.min(c)));
        let pron: Vec<String> = seg.children.iter().map(|p| p.name.to_lowercase()).collect();
        let pron = pron.join(" ");
        w.pronunciation = Some(match w.pronunciation.take() {
            Some(prev) => format!("{prev} | {pron}"),
            None => pron,
        });
        for p in &seg.children {
            phones.push(AlignedPhone {
                label: p.name.to_uppercase(),
                start: secs(p.start),
                end: secs(p.start + p.frames),
                word: Some(wi),
            });
        }
    }
    for (wi, w) in out.iter_mut().enumerate() {
        let toks: Vec<usize> = (0..flat.len()).filter(|&t| flat[t].0 == wi).collect();
        w.aligned = !toks.is_empty() && toks.iter().all(|&t| token_timed[t]);
        w.timing = Some(if w.aligned {
            Timing::Aligned
        } else {
            Timing::None
        });
        if !w.aligned {
            w.start = None;
            w.end = None;
            w.confidence = None;
            w.pronunciation = None;
        }
    }
    phones.retain(|p| p.word.is_some_and(|wi| out[wi].aligned));
    let phones = with_silences(phones, duration_s);
    let unaligned_words = (0..words.len())
        .filter(|&wi| !out[wi].aligned && flat.iter().any(|(w, _)| *w == wi))
        .collect();
    Alignment {
        words: out,
        phones,
        unaligned_words,
    }
}

/// Fill every gap between phones (and before the first / after the last) with `sp`.
fn with_silences(phones: Vec<AlignedPhone>, duration_s: f64) -> Vec<AlignedPhone> {
    let mut out = Vec::with_capacity(phones.len() * 2);
    let mut t = 0.0;
    for p in phones {
        if p.start > t + 1e-6 {
            out.push(AlignedPhone {
                label: "sp".into(),
                start: t,
                end: p.start,
                word: None,
            });
        }
        t = t.max(p.end);
        out.push(p);
    }
    if duration_s > t + 1e-6 {
        out.push(AlignedPhone {
            label: "sp".into(),
            start: t,
            end: duration_s,
            word: None,
        });
    }
    out
}

impl Alignment {
    /// Insert `word` (aligned on its own, e.g. a filler heard in a pause) as display word
    /// `at`, with its `phones`: later word indices move up by one, and the silence (`sp`)
    /// it was spoken in is cut back to make room.
    pub fn insert_word(&mut self, at: usize, word: AlignedWord, phones: Vec<AlignedPhone>) {
        let at = at.min(self.words.len());
        for p in &mut self.phones {
            if let Some(w) = p.word.as_mut() {
                if *w >= at {
                    *w += 1;
                }
            }
        }
        for u in &mut self.unaligned_words {
            if *u >= at {
                *u += 1;
            }
        }
        self.words.insert(at, word);
        let (Some(first), Some(last)) = (phones.first(), phones.last()) else {
            return;
        };
        let (start, end) = (first.start, last.end);
        let mut kept: Vec<AlignedPhone> = Vec::with_capacity(self.phones.len() + phones.len() + 1);
        for p in self.phones.drain(..) {
            let overlaps = p.start < end && p.end > start;
            if p.word.is_some() || !overlaps {
                kept.push(p);
                continue;
            }
            if p.start < start {
                kept.push(AlignedPhone {
                    end: start,
                    ..p.clone()
                });
            }
            if p.end > end {
                kept.push(AlignedPhone { start: end, ..p });
            }
        }
        kept.extend(phones.into_iter().map(|p| AlignedPhone {
            word: Some(at),
            ..p
        }));
        kept.sort_by(|a, b| a.start.total_cmp(&b.start));
        self.phones = kept;
    }

    /// The aligned words as timeline words with their phones (unaligned words untimed), for
    /// the project and for TextGrid/SRT export.
    pub fn timed_words(&self) -> Vec<Word> {
        use crate::timeline::{Phone, Seconds};
        self.words
            .iter()
            .enumerate()
            .map(|(i, w)| Word {
                text: w.text.clone(),
                start: w.start.map(Seconds),
                end: w.end.map(Seconds),
                phones: self
                    .phones
                    .iter()
                    .filter(|p| p.word == Some(i))
                    .map(|p| Phone {
                        symbol: p.label.clone(),
                        start: Seconds(p.start),
                        end: Seconds(p.end),
                    })
                    .collect(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phone(label: &str, start: f64, end: f64, word: Option<usize>) -> AlignedPhone {
        AlignedPhone {
            label: label.into(),
            start,
            end,
            word,
        }
    }

    fn word(text: &str, start: f64, end: f64) -> AlignedWord {
        AlignedWord {
            text: text.into(),
            start: Some(start),
            end: Some(end),
            confidence: Some(0.9),
            pronunciation: None,
            aligned: true,
            timing: Some(Timing::Aligned),
        }
    }

    #[test]
    fn inserted_word_renumbers_and_takes_its_silence() {
        let mut a = Alignment {
            words: vec![
                word("so", 0.0, 0.3),
                word("first", 1.0, 1.4),
                word("x", 2.0, 2.1),
            ],
            phones: vec![
                phone("S", 0.0, 0.3, Some(0)),
                phone("sp", 0.3, 1.0, None),
                phone("F", 1.0, 1.4, Some(1)),
                phone("X", 2.0, 2.1, Some(2)),
            ],
            unaligned_words: vec![2],
        };
        a.insert_word(
            1,
            word("um", 0.5, 0.8),
            vec![phone("AH", 0.5, 0.7, None), phone("M", 0.7, 0.8, None)],
        );
        let texts: Vec<&str> = a.words.iter().map(|w| w.text.as_str()).collect();
        assert_eq!(texts, ["so", "um", "first", "x"]);
        assert_eq!(a.unaligned_words, vec![3]);
        let labels: Vec<(&str, Option<usize>)> = a
            .phones
            .iter()
            .map(|p| (p.label.as_str(), p.word))
            .collect();
        assert_eq!(
            labels,
            [
                ("S", Some(0)),
                ("sp", None),
                ("AH", Some(1)),
                ("M", Some(1)),
                ("sp", None),
                ("F", Some(2)),
                ("X", Some(3))
            ]
        );
        assert_eq!(a.phones[1].end, 0.5);
        assert_eq!(a.phones[4].start, 0.8);
        assert_eq!(a.timed_words()[1].phones.len(), 2);
    }
}
