//! Grapheme-to-phoneme: display tokens → phones and visemes.
//!
//! English (`en`, `en-us`, …): each spoken word (see [`super::normalize::spoken_words`]) is
//! looked up in CMUdict (all variants kept, the first is primary); derived forms are tried
//! next (leading apostrophe, final period, hyphen parts, possessive and contraction
//! suffixes); anything still unknown goes to an [`OovPronouncer`] (espeak-ng in the engine)
//! whose IPA is mapped to ARPABET by [`super::ipa::arpabet_from_english_ipa`].
//!
//! Other languages: the token goes to the pronouncer for that language; phones are IPA
//! symbols (stress dropped) and visemes come from the feature mapping in [`super::ipa`].
//!
//! This module must not do I/O itself: the outside world is reached only through the trait.

use serde::{Deserialize, Serialize};

use crate::timeline::Word;

use super::cmudict::CmuDict;
use super::ipa::{arpabet_from_english_ipa, ipa_phones, UnknownIpa};
use super::normalize::spoken_words;
use super::viseme::{viseme_of, Viseme};

/// Where a pronunciation came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Every spoken word was found in CMUdict (directly or as a derived form).
    CmuDict,
    /// At least one spoken word came from the fallback (espeak-ng).
    G2p,
}

/// A fallback pronouncer could not pronounce a word.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no pronunciation for {word:?} in language {lang:?}: {reason}")]
pub struct OovError {
    pub word: String,
    pub lang: String,
    pub reason: String,
}

/// Pronounces words the dictionary does not know. Implemented by the engine with espeak-ng.
pub trait OovPronouncer {
    /// IPA for one word in espeak-ng's `--ipa --sep=_` form (phonemes separated by `_`,
    /// stress marks `ˈ ˌ`). `lang` is an espeak-ng voice such as `en-us` or `de`.
    fn ipa(&self, word: &str, lang: &str) -> Result<String, OovError>;
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum G2pError {
    #[error(transparent)]
    Oov(#[from] OovError),
    #[error("espeak-ng output for {word:?} could not be mapped: {source}")]
    UnknownIpa { word: String, source: UnknownIpa },
    #[error("the fallback returned no phones for {word:?} in language {lang:?}")]
    Empty { word: String, lang: String },
}

/// The pronunciation of one display token.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pronunciation {
    /// The display token.
    pub text: String,
    /// What is said for it (lower case), e.g. `["twenty", "nineteen"]` for "2019".
    pub spoken: Vec<String>,
    /// Primary phones: ARPABET with stress (English) or IPA (other languages).
    pub phones: Vec<String>,
    /// One viseme per phone.
    pub visemes: Vec<Viseme>,
    /// All whole-token pronunciations, primary first (combinations of dictionary variants,
    /// at most [`MAX_VARIANTS`]); for the aligner to choose from.
    pub variants: Vec<Vec<String>>,
    pub source: Source,
}

/// Cap on the combinations of dictionary variants kept per token.
pub const MAX_VARIANTS: usize = 16;

/// Whether a language code selects the English (CMUdict/ARPABET) path.
pub fn is_english(lang: &str) -> bool {
    let l = lang.to_ascii_lowercase();
    l == "en" || l.starts_with("en-") || l.starts_with("en_")
}

/// The espeak-ng voice used for English fallback pronunciations (ARPABET is American).
pub const ENGLISH_VOICE: &str = "en-us";

/// Dictionary + fallback for one language.
pub struct G2p<'a, P: OovPronouncer + ?Sized> {
    dict: &'a CmuDict<'a>,
    oov: &'a P,
    lang: String,
}

fn possessive(base: &[String]) -> Vec<String> {
    let last = base.last().map(String::as_str).unwrap_or("");
    let mut out = base.to_vec();
    match last {
        "S" | "Z" | "SH" | "ZH" | "CH" | "JH" => out.extend(["IH0".into(), "Z".into()]),
        "P" | "T" | "K" | "F" | "TH" => out.push("S".into()),
        _ => out.push("Z".into()),
    }
    out
}

/// The entry of `variants` spelled exactly `phones` (a rule's choice among a word's
/// dictionary pronunciations; `None` when the dictionary does not list it).
pub fn variant_spelled<'v>(
    variants: &'v [Vec<String>],
    phones: &[&str],
) -> Option<&'v Vec<String>> {
    variants
        .iter()
        .find(|v| v.len() == phones.len() && v.iter().zip(phones).all(|(a, b)| a == b))
}

/// Cartesian product of per-part variants, primary first, capped.
fn combine(parts: &[Vec<Vec<String>>]) -> Vec<Vec<String>> {
    let mut acc: Vec<Vec<String>> = vec![Vec::new()];
    for variants in parts {
        let mut next = Vec::new();
        for prefix in &acc {
            for v in variants {
                if next.len() >= MAX_VARIANTS {
                    break;
                }
                let mut p = prefix.clone();
                p.extend(v.iter().cloned());
                next.push(p);
            }
        }
        acc = next;
    }
    acc
}

impl<'a, P: OovPronouncer + ?Sized> G2p<'a, P> {
    pub fn new(dict: &'a CmuDict<'a>, oov: &'a P, lang: &str) -> Self {
        Self {
            dict,
            oov,
            lang: lang.to_string(),
        }
    }

    /// Dictionary variants of one lower-case spoken word, including derived forms.
    pub fn lookup(&self, word: &str) -> Vec<Vec<String>> {
        self.lookup_depth(word, 0)
    }

    fn lookup_depth(&self, word: &str, depth: u8) -> Vec<Vec<String>> {
        let direct = self.dict.variants(word);
        if !direct.is_empty() || depth > 3 || word.is_empty() {
            return direct;
        }
        if let Some(rest) = word.strip_prefix('\'') {
            return self.lookup_depth(rest, depth + 1);
        }
        if let Some(rest) = word.strip_suffix('.') {
            return self.lookup_depth(rest, depth + 1);
        }
        if let Some(rest) = word.strip_suffix('\'') {
            return self.lookup_depth(rest, depth + 1);
        }
        if word.contains('-') {
            let parts: Vec<Vec<Vec<String>>> = word
                .split('-')
                .filter(|p| !p.is_empty())
                .map(|p| self.lookup_depth(p, depth + 1))
                .collect();
            if !parts.is_empty() && parts.iter().all(|p| !p.is_empty()) {
                return combine(&parts);
            }
            return Vec::new();
        }
        // "n't" is not derived: its base is irregular (don't, won't, can't).
        let suffixes: [(&str, &[&str]); 5] = [
            ("'ll", &["L"]),
            ("'re", &["ER0"]),
            ("'ve", &["V"]),
            ("'d", &["D"]),
            ("'m", &["M"]),
        ];
        for (suffix, phones) in suffixes {
            if let Some(base) = word.strip_suffix(suffix) {
                let tail: Vec<String> = phones.iter().map(|p| p.to_string()).collect();
                return self
                    .lookup_depth(base, depth + 1)
                    .into_iter()
                    .map(|mut v| {
                        v.extend(tail.iter().cloned());
                        v
                    })
                    .collect();
            }
        }
        if let Some(base) = word.strip_suffix("'s") {
            return self
                .lookup_depth(base, depth + 1)
                .iter()
                .map(|v| possessive(v))
                .collect();
        }
        if let Some(base) = word.strip_suffix("s'") {
            return self.lookup_depth(&format!("{base}s"), depth + 1);
        }
        Vec::new()
    }

    fn fallback(&self, word: &str, voice: &str) -> Result<String, G2pError> {
        let ipa = self.oov.ipa(word, voice)?;
        if ipa
            .trim_matches(|c: char| c == '_' || c.is_whitespace())
            .is_empty()
        {
            return Err(G2pError::Empty {
                word: word.to_string(),
                lang: voice.to_string(),
            });
        }
        Ok(ipa)
    }

    /// Pronounces one display token; `next` is the following token (for "Dr.", "No.").
    pub fn pronounce_token(
        &self,
        token: &str,
        next: Option<&str>,
    ) -> Result<Pronunciation, G2pError> {
        if !is_english(&self.lang) {
            return self.pronounce_foreign(token);
        }
        let spoken = spoken_words(token, next);
        let mut parts = Vec::with_capacity(spoken.len());
        let mut source = Source::CmuDict;
        for word in &spoken {
            let mut variants = self.lookup(word);
            if variants.is_empty() && token.to_lowercase().contains(&format!("{word}.")) {
                // Dotted abbreviations the dictionary spells with their period ("cr.").
                variants = self.lookup(&format!("{word}."));
            }
            if variants.is_empty() {
                let ipa = self.fallback(word.trim_matches('\''), ENGLISH_VOICE)?;
                let phones =
                    arpabet_from_english_ipa(&ipa).map_err(|source| G2pError::UnknownIpa {
                        word: word.clone(),
                        source,
                    })?;
                if phones.is_empty() {
                    return Err(G2pError::Empty {
                        word: word.clone(),
                        lang: ENGLISH_VOICE.to_string(),
                    });
                }
                source = Source::G2p;
                parts.push(vec![phones]);
            } else {
                parts.push(variants);
            }
        }
        let variants = combine(&parts);
        let phones = variants.first().cloned().unwrap_or_default();
        let visemes = phones.iter().filter_map(|p| viseme_of(p)).collect();
        Ok(Pronunciation {
            text: token.to_string(),
            spoken,
            phones,
            visemes,
            variants,
            source,
        })
    }

    fn pronounce_foreign(&self, token: &str) -> Result<Pronunciation, G2pError> {
        let word: String = token
            .trim_matches(|c: char| !c.is_alphanumeric() && !matches!(c, '$' | '€' | '%'))
            .to_string();
        if word.is_empty() {
            return Ok(Pronunciation {
                text: token.to_string(),
                spoken: Vec::new(),
                phones: Vec::new(),
                visemes: Vec::new(),
                variants: Vec::new(),
                source: Source::G2p,
            });
        }
        let ipa = self.fallback(&word, &self.lang)?;
        let phones = ipa_phones(&ipa).map_err(|source| G2pError::UnknownIpa {
            word: word.clone(),
            source,
        })?;
        let mut symbols = Vec::with_capacity(phones.len());
        let mut visemes = Vec::with_capacity(phones.len());
        for p in phones {
            // ipa_phones only yields symbols with known letters, so the viseme exists.
            if let Some(v) = viseme_of(&p.symbol) {
                visemes.push(v);
                symbols.push(p.symbol);
            }
        }
        if symbols.is_empty() {
            return Err(G2pError::Empty {
                word,
                lang: self.lang.clone(),
            });
        }
        Ok(Pronunciation {
            text: token.to_string(),
            spoken: vec![word],
            phones: symbols.clone(),
            visemes,
            variants: vec![symbols],
            source: Source::G2p,
        })
    }

    /// Pronounces every word of a transcript.
    pub fn pronounce_words(&self, words: &[Word]) -> Result<Vec<Pronunciation>, G2pError> {
        (0..words.len())
            .map(|i| {
                let next = words.get(i + 1).map(|w| w.text.as_str());
                self.pronounce_token(&words[i].text, next)
            })
            .collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use std::cell::RefCell;

    use super::*;
    use crate::transcript::normalize::words_from_text;

    const DICT: &str = "\
hello HH AH0 L OW1
hello(2) HH EH0 L OW1
world W ER1 L D
twenty T W EH1 N T IY0
twenty(2) T W EH1 N IY0
nineteen N AY1 N T IY1 N
doctor D AA1 K T ER0
smith S M IH1 TH
well W EH1 L
known N OW1 N
do D UW1
boss B AO1 S
cat K AE1 T
";

    /// A fake fallback that records what it was asked and answers canned IPA.
    struct Canned {
        asked: RefCell<Vec<(String, String)>>,
    }

    impl OovPronouncer for Canned {
        fn ipa(&self, word: &str, lang: &str) -> Result<String, OovError> {
            self.asked.borrow_mut().push((word.into(), lang.into()));
            match word {
                "zorblax" => Ok("z_ˈoːɹ_b_l_æ_k_s".into()),
                "bearbeiten" => Ok("b_ə__ˈa_ɾ_b_aɪ_t_ə_n".into()),
                "silent" => Ok("_".into()),
                _ => Err(OovError {
                    word: word.into(),
                    lang: lang.into(),
                    reason: "not canned".into(),
                }),
            }
        }
    }

    fn canned() -> Canned {
        Canned {
            asked: RefCell::new(Vec::new()),
        }
    }

    #[test]
    fn dictionary_words_numbers_and_derived_forms() {
        let dict = CmuDict::parse(DICT).unwrap();
        let oov = canned();
        let g = G2p::new(&dict, &oov, "en");
        let words = words_from_text("Hello, Dr. Smith! 2019 well-known boss's don't cat's");
        let err = g.pronounce_words(&words).unwrap_err();
        assert!(
            matches!(err, G2pError::Oov(ref e) if e.word == "don't"),
            "{err}"
        );
        let oov = canned();
        let g = G2p::new(&dict, &oov, "en");
        let words = words_from_text("Hello, Dr. Smith! 2019 well-known boss's cat's");
        let p = g.pronounce_words(&words).unwrap();
        assert_eq!(p[0].phones, ["HH", "AH0", "L", "OW1"]);
        assert_eq!(p[0].variants.len(), 2);
        assert_eq!(p[1].spoken, ["doctor"]);
        assert_eq!(p[3].spoken, ["twenty", "nineteen"]);
        assert_eq!(
            p[3].phones.join(" "),
            "T W EH1 N T IY0 N AY1 N T IY1 N",
            "spelled-out numbers go through the dictionary word by word"
        );
        assert_eq!(p[3].variants.len(), 2);
        assert_eq!(p[4].phones.join(" "), "W EH1 L N OW1 N");
        assert_eq!(p[5].phones.join(" "), "B AO1 S IH0 Z");
        assert_eq!(p[6].phones.join(" "), "K AE1 T S");
        assert!(p.iter().all(|x| x.source == Source::CmuDict));
        assert!(p.iter().all(|x| x.visemes.len() == x.phones.len()));
        assert!(oov.asked.borrow().is_empty(), "no fallback for known words");
    }

    #[test]
    fn oov_words_go_to_the_fallback_as_american_english() {
        let dict = CmuDict::parse(DICT).unwrap();
        let oov = canned();
        let g = G2p::new(&dict, &oov, "en-US");
        let p = g.pronounce_token("Zorblax!", None).unwrap();
        assert_eq!(p.phones.join(" "), "Z AO1 R B L AE0 K S");
        assert_eq!(p.source, Source::G2p);
        assert_eq!(p.visemes.len(), 8);
        assert_eq!(
            oov.asked.borrow().as_slice(),
            [("zorblax".to_string(), "en-us".to_string())]
        );
        assert!(matches!(
            g.pronounce_token("silent", None),
            Err(G2pError::Empty { .. })
        ));
    }

    #[test]
    fn other_languages_use_ipa_phones_and_feature_visemes() {
        let dict = CmuDict::parse(DICT).unwrap();
        let oov = canned();
        let g = G2p::new(&dict, &oov, "de");
        let p = g.pronounce_token("bearbeiten,", None).unwrap();
        assert_eq!(
            p.phones,
            ["b", "ə", "a", "ɾ", "b", "aɪ", "t", "ə", "n"].map(String::from)
        );
        assert_eq!(p.visemes.len(), p.phones.len());
        assert_eq!(p.visemes[0], Viseme::V13);
        assert_eq!(p.source, Source::G2p);
        assert_eq!(oov.asked.borrow()[0].1, "de");
    }
}
