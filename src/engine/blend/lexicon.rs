//! New words said the way this speaker says them: where a typed word also occurs in the
//! aligned recording, its phones are the pronunciation the aligner heard there (the most
//! frequent one, when the speaker used several), not the dictionary's first variant. So
//! "was" typed by a speaker who says W AH Z is searched as W AH Z — which the corpus has,
//! as whole words — instead of the citation form W AA1 Z.
//!
//! Pure: built from the source words; words inside excluded source ranges do not count
//! (a held-out sentence must not lend its own pronunciations).

use std::collections::HashMap;

use super::Pronounce;
use crate::timeline::Word;
use crate::transcript::normalize::match_key;

/// Per word (its [`match_key`]), the speaker's pronunciation, when one is clear.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpeakerLexicon {
    words: HashMap<String, Vec<String>>,
}

impl SpeakerLexicon {
    /// From the aligned `words`, leaving out those overlapping an `excluded` range
    /// (`[start_s, end_s]`). A word the speaker pronounced in several ways gets the most
    /// frequent; a tie between the top two leaves it to the dictionary.
    pub fn from_words(words: &[Word], excluded: &[[f64; 2]]) -> Self {
        let mut counts: HashMap<String, Vec<(Vec<String>, usize)>> = HashMap::new();
        for w in words {
            let (Some(a), Some(b)) = (w.start, w.end) else {
                continue;
            };
            if w.phones.is_empty() || excluded.iter().any(|r| a.0 < r[1] && b.0 > r[0]) {
                continue;
            }
            let key = match_key(&w.text);
            if key.is_empty() {
                continue;
            }
            let phones: Vec<String> = w.phones.iter().map(|p| p.symbol.clone()).collect();
            let seen = counts.entry(key).or_default();
            match seen.iter_mut().find(|(p, _)| *p == phones) {
                Some((_, n)) => *n += 1,
                None => seen.push((phones, 1)),
            }
        }
        let words = counts
            .into_iter()
            .filter_map(|(key, mut seen)| {
                seen.sort_by_key(|s| std::cmp::Reverse(s.1));
                let clear = seen.get(1).is_none_or(|second| second.1 < seen[0].1);
                clear.then(|| (key, seen.swap_remove(0).0))
            })
            .collect();
        Self { words }
    }

    /// The speaker's phones for `token`, if the recording has them.
    pub fn phones(&self, token: &str) -> Option<&[String]> {
        self.words.get(&match_key(token)).map(Vec::as_slice)
    }

    pub fn len(&self) -> usize {
        self.words.len()
    }

    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }
}

/// The speaker's pronunciation where the recording has the word, else `inner`'s.
pub(super) struct SpeakerPronouncer<'a> {
    pub lexicon: SpeakerLexicon,
    pub inner: Box<dyn Pronounce + 'a>,
}

impl Pronounce for SpeakerPronouncer<'_> {
    fn phones(
        &self,
        token: &str,
        prev: Option<&str>,
        next: Option<&str>,
    ) -> Result<Vec<String>, String> {
        match self.lexicon.phones(token) {
            Some(p) => Ok(p.to_vec()),
            None => self.inner.phones(token, prev, next),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::{Phone, Seconds};

    fn word(text: &str, start: f64, phones: &[&str]) -> Word {
        let n = phones.len().max(1) as f64;
        Word {
            text: text.into(),
            start: Some(Seconds(start)),
            end: Some(Seconds(start + 0.1 * n)),
            phones: phones
                .iter()
                .enumerate()
                .map(|(i, p)| Phone {
                    symbol: p.to_string(),
                    start: Seconds(start + 0.1 * i as f64),
                    end: Seconds(start + 0.1 * (i + 1) as f64),
                })
                .collect(),
        }
    }

    #[test]
    fn the_most_frequent_pronunciation_wins_and_ties_are_left_to_the_dictionary() {
        let words = vec![
            word("was", 0.0, &["W", "AH", "Z"]),
            word("Was,", 1.0, &["W", "AH", "Z"]),
            word("was", 2.0, &["W", "AA", "Z"]),
            word("either", 3.0, &["IY", "DH", "ER"]),
            word("either", 4.0, &["AY", "DH", "ER"]),
            word("untimed", 5.0, &[]),
        ];
        let lex = SpeakerLexicon::from_words(&words, &[]);
        assert_eq!(
            lex.phones("WAS."),
            Some(&["W", "AH", "Z"].map(String::from)[..])
        );
        assert_eq!(lex.phones("either"), None, "a tie");
        assert_eq!(lex.phones("untimed"), None);
        assert_eq!(lex.len(), 1);
    }

    #[test]
    fn excluded_ranges_lend_no_pronunciations() {
        let words = vec![
            word("was", 0.0, &["W", "AH", "Z"]),
            word("was", 2.0, &["W", "AA", "Z"]),
            word("was", 4.0, &["W", "AA", "Z"]),
        ];
        let lex = SpeakerLexicon::from_words(&words, &[[1.9, 5.0]]);
        assert_eq!(
            lex.phones("was"),
            Some(&["W", "AH", "Z"].map(String::from)[..])
        );
        assert!(SpeakerLexicon::from_words(&words, &[[0.0, 9.0]]).is_empty());
    }

    struct Dict;
    impl Pronounce for Dict {
        fn phones(&self, _: &str, _: Option<&str>, _: Option<&str>) -> Result<Vec<String>, String> {
            Ok(vec!["D".into()])
        }
    }

    #[test]
    fn the_dictionary_speaks_words_the_recording_lacks() {
        let p = SpeakerPronouncer {
            lexicon: SpeakerLexicon::from_words(&[word("was", 0.0, &["W", "AH", "Z"])], &[]),
            inner: Box::new(Dict),
        };
        assert_eq!(p.phones("was", None, None).unwrap(), vec!["W", "AH", "Z"]);
        assert_eq!(p.phones("new", None, None).unwrap(), vec!["D"]);
    }
}
