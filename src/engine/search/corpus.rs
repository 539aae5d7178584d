//! The recording's phones prepared for searching: each phone reduced to a phoneme code, a
//! viseme code and a duration, laid out as parallel arrays (structure of arrays, so the
//! matching loops touch only what they compare), plus an index of positions per phoneme.
//!
//! Built from an [`Alignment`], from timeline [`Phone`]s, or from the `PHONES.json` text
//! (`{"phones":[{"label","start","end"}]}`). Must not read files: callers pass the text.

use std::collections::HashMap;

use serde::Deserialize;

use super::SearchError;
use crate::engine::align::{AlignedPhone, Alignment};
use crate::timeline::{Phone, Word};
use crate::transcript::viseme::{phoneme_identity, viseme_of, viseme_of_arpabet, Viseme};

/// Phoneme code of silence (`sp`, `sil`, empty label).
pub(crate) const SILENCE: u16 = 0;

/// Interns phoneme identities (stress removed) into small integer codes; silence is 0.
#[derive(Debug, Clone, Default)]
pub(crate) struct Codes {
    ids: HashMap<String, u16>,
    next: u16,
    /// Every phoneme its own viseme ([`Corpus::new_phonemic`]).
    phonemic: bool,
}

/// A phone label as the matching loops see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) struct Code {
    /// Equal codes ⇔ the same phoneme (ARPABET symbol without stress).
    pub phoneme: u16,
    /// Equal codes ⇔ the same viseme of Table 1; unknown symbols get a code of their own.
    pub viseme: u16,
}

impl Code {
    pub fn is_silence(self) -> bool {
        self.phoneme == SILENCE
    }
}

/// The label normalized for lookups: silences become `sp`, lower-case ARPABET is upper-cased.
/// Other lower-case letters are IPA (espeak-ng's phonemes of other languages: `h`, `e`,
/// `ts`, …) and stay as they are; so does `y`, which in IPA is the vowel of German "über",
/// not ARPABET's glide.
pub(crate) fn normalize_label(label: &str) -> String {
    let t = label.trim();
    if matches!(t, "" | "sp" | "sil" | "SIL" | "SP" | "<sil>") {
        return "sp".into();
    }
    if t.bytes().all(|b| b.is_ascii_alphanumeric()) {
        let upper = t.to_ascii_uppercase();
        if upper == t || (t != "y" && viseme_of_arpabet(&upper).is_some()) {
            return upper;
        }
    }
    t.to_string()
}

impl Codes {
    pub fn new() -> Self {
        Self {
            ids: HashMap::new(),
            next: 1,
            phonemic: false,
        }
    }

    /// The code of `label` (any stress digit ignored), creating one for a new phoneme.
    pub fn code(&mut self, label: &str) -> Code {
        let label = normalize_label(label);
        if label == "sp" {
            return Code {
                phoneme: SILENCE,
                viseme: Viseme::SILENCE as u16,
            };
        }
        let identity = phoneme_identity(&label).to_string();
        let next = &mut self.next;
        let phoneme = *self.ids.entry(identity).or_insert_with(|| {
            let c = *next;
            *next = next.saturating_add(1);
            c
        });
        self.with_viseme(&label, phoneme)
    }

    /// The code of `label` without creating one: an unknown phoneme gets a code no corpus
    /// phone has (so it never counts as "the same phoneme").
    pub fn lookup(&self, label: &str) -> Code {
        let label = normalize_label(label);
        if label == "sp" {
            return Code {
                phoneme: SILENCE,
                viseme: Viseme::SILENCE as u16,
            };
        }
        let phoneme = self
            .ids
            .get(phoneme_identity(&label))
            .copied()
            .unwrap_or(u16::MAX);
        self.with_viseme(&label, phoneme)
    }

    fn with_viseme(&self, label: &str, phoneme: u16) -> Code {
        let viseme = match viseme_of(label).filter(|_| !self.phonemic) {
            Some(v) => v as u16,
            // Unknown symbols (and, phonemic, every phoneme) share a viseme with nothing
            // but the same symbol.
            None => 64 + phoneme.min(u16::MAX - 64),
        };
        Code { phoneme, viseme }
    }
}

/// One corpus phone as given (label, times in seconds).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CorpusPhone {
    pub label: String,
    pub start: f64,
    pub end: f64,
}

#[derive(Deserialize)]
struct PhonesFile {
    phones: Vec<CorpusPhone>,
}

/// The searchable recording.
#[derive(Debug, Clone)]
pub struct Corpus {
    pub(crate) codes: Codes,
    pub(crate) code: Vec<Code>,
    pub(crate) dur: Vec<f64>,
    pub(crate) labels: Vec<String>,
    pub(crate) start: Vec<f64>,
    /// Per phoneme code (index = code): the code, its positions (increasing) and the
    /// (min, max) of its durations.
    pub(crate) groups: Vec<Group>,
}

/// All corpus phones of one phoneme.
#[derive(Debug, Clone)]
pub(crate) struct Group {
    pub code: Code,
    pub positions: Vec<u32>,
    /// (duration, position), sorted by duration then position.
    pub by_duration: Vec<(f64, u32)>,
    pub dur_min: f64,
    pub dur_max: f64,
}

impl Corpus {
    /// Phones with labels and times; an error names the first bad phone.
    pub fn new(phones: &[CorpusPhone]) -> Result<Self, SearchError> {
        Self::build(phones, Codes::new())
    }

    /// As [`Corpus::new`], for matching sounds rather than mouths: every phoneme is its own
    /// viseme, so `C_vis` is 0 for the same phoneme and 1 for any other. The speaker's own
    /// voice for new words is cut from such a match: a /p/ looks like a /b/ but does not
    /// sound like one.
    pub fn new_phonemic(phones: &[CorpusPhone]) -> Result<Self, SearchError> {
        Self::build(
            phones,
            Codes {
                phonemic: true,
                ..Codes::new()
            },
        )
    }

    fn build(phones: &[CorpusPhone], mut codes: Codes) -> Result<Self, SearchError> {
        let mut code = Vec::with_capacity(phones.len());
        let mut dur = Vec::with_capacity(phones.len());
        let mut groups: Vec<Group> = Vec::new();
        if phones.len() >= u32::MAX as usize {
            return Err(SearchError::BadCorpus("more than 2^32 phones".into()));
        }
        for (i, p) in phones.iter().enumerate() {
            let d = p.end - p.start;
            if !(p.start.is_finite() && p.end.is_finite() && d >= 0.0) {
                return Err(SearchError::BadCorpus(format!(
                    "phone {i} ({:?}) has start {} and end {}; expected finite times with end ≥ start",
                    p.label, p.start, p.end
                )));
            }
            let c = codes.code(&p.label);
            code.push(c);
            dur.push(d);
            let g = c.phoneme as usize;
            if groups.len() <= g {
                groups.resize_with(g + 1, || Group {
                    code: c,
                    positions: Vec::new(),
                    by_duration: Vec::new(),
                    dur_min: f64::INFINITY,
                    dur_max: f64::NEG_INFINITY,
                });
            }
            let group = &mut groups[g];
            group.code = c;
            group.positions.push(i as u32);
            group.by_duration.push((d, i as u32));
            group.dur_min = group.dur_min.min(d);
            group.dur_max = group.dur_max.max(d);
        }
        for g in &mut groups {
            g.by_duration
                .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        Ok(Self {
            codes,
            code,
            dur,
            labels: phones.iter().map(|p| normalize_label(&p.label)).collect(),
            start: phones.iter().map(|p| p.start).collect(),
            groups,
        })
    }

    /// The aligner's phones (silences included) of a project.
    pub fn from_alignment(alignment: &Alignment) -> Result<Self, SearchError> {
        Self::from_aligned_phones(&alignment.phones)
    }

    pub fn from_aligned_phones(phones: &[AlignedPhone]) -> Result<Self, SearchError> {
        let phones: Vec<CorpusPhone> = phones
            .iter()
            .map(|p| CorpusPhone {
                label: p.label.clone(),
                start: p.start,
                end: p.end,
            })
            .collect();
        Self::new(&phones)
    }

    /// Timeline phones (e.g. the phones of a project's timed words, without silences).
    pub fn from_timeline_phones(phones: &[Phone]) -> Result<Self, SearchError> {
        let phones: Vec<CorpusPhone> = phones
            .iter()
            .map(|p| CorpusPhone {
                label: p.symbol.clone(),
                start: p.start.0,
                end: p.end.0,
            })
            .collect();
        Self::new(&phones)
    }

    /// The phones of timed words (e.g. a project's `transcript.words` when it has no
    /// `alignment`), with an `sp` filling every gap between phones.
    pub fn from_words(words: &[Word]) -> Result<Self, SearchError> {
        Self::new(&phones_of_words(words))
    }

    /// Parse the text of a `PHONES.json` file: `{"phones":[{"label","start","end"}]}`.
    pub fn from_phones_json(text: &str) -> Result<Self, SearchError> {
        let file: PhonesFile = serde_json::from_str(text).map_err(|e| {
            SearchError::BadCorpus(format!(
                "expected {{\"phones\":[{{\"label\",\"start\",\"end\"}}]}}: {e}"
            ))
        })?;
        let corpus = Self::new(&file.phones)?;
        if corpus.code.iter().all(|c| c.is_silence()) {
            return Err(SearchError::BadCorpus(
                "it has no speech phones to match (only silences, or none at all)".into(),
            ));
        }
        Ok(corpus)
    }

    pub fn len(&self) -> usize {
        self.code.len()
    }

    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// Normalized label of phone `i` (`sp` for silences, stress kept when given).
    pub fn label(&self, i: usize) -> Option<&str> {
        self.labels.get(i).map(String::as_str)
    }

    /// Start time (seconds) of phone `i`, or the end of the last phone for `i == len`.
    pub fn time_at(&self, i: usize) -> f64 {
        match self.start.get(i) {
            Some(&t) => t,
            None => match (self.start.last(), self.dur.last()) {
                (Some(s), Some(d)) => s + d,
                _ => 0.0,
            },
        }
    }

    /// Duration of phone `i` in seconds.
    pub fn duration(&self, i: usize) -> Option<f64> {
        self.dur.get(i).copied()
    }
}

/// The phones of timed words as corpus phones, with an `sp` filling every gap between them.
pub fn phones_of_words(words: &[Word]) -> Vec<CorpusPhone> {
    let mut phones: Vec<CorpusPhone> = Vec::new();
    let mut t: Option<f64> = None;
    for p in words
        .iter()
        .filter(|w| w.is_timed())
        .flat_map(|w| &w.phones)
    {
        if let Some(t) = t.filter(|&t| p.start.0 > t + 1e-6) {
            phones.push(CorpusPhone {
                label: "sp".into(),
                start: t,
                end: p.start.0,
            });
        }
        t = Some(t.map_or(p.end.0, |t| t.max(p.end.0)));
        phones.push(CorpusPhone {
            label: p.symbol.clone(),
            start: p.start.0,
            end: p.end.0,
        });
    }
    phones
}

#[cfg(test)]
mod tests {
    use super::{normalize_label, Corpus, CorpusPhone};

    #[test]
    fn a_phonemic_corpus_gives_every_phoneme_its_own_viseme() {
        let phones: Vec<CorpusPhone> = ["P", "B", "M", "sp"]
            .iter()
            .enumerate()
            .map(|(i, l)| CorpusPhone {
                label: (*l).into(),
                start: i as f64 * 0.1,
                end: i as f64 * 0.1 + 0.1,
            })
            .collect();
        let mouths = Corpus::new(&phones).unwrap();
        let sounds = Corpus::new_phonemic(&phones).unwrap();
        assert_eq!(
            mouths.code[0].viseme, mouths.code[1].viseme,
            "P and B look alike"
        );
        assert_ne!(
            sounds.code[0].viseme, sounds.code[1].viseme,
            "and sound different"
        );
        assert_ne!(sounds.code[1].viseme, sounds.code[2].viseme);
        assert!(sounds.code[3].is_silence());
        for c in [&mouths, &sounds] {
            assert_eq!(c.codes.lookup("B1").phoneme, c.code[1].phoneme);
        }
    }

    #[test]
    fn lower_case_arpabet_is_upper_cased_and_ipa_is_kept() {
        for (given, want) in [
            ("aa1", "AA1"),
            ("hh", "HH"),
            ("B", "B"),
            ("b", "B"),
            ("<sil>", "sp"),
            ("h", "h"),
            ("e", "e"),
            ("ts", "ts"),
            ("y", "y"),
            ("aː", "aː"),
        ] {
            assert_eq!(normalize_label(given), want, "{given}");
        }
    }
}
