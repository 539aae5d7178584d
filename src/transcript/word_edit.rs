//! The edited transcript as an edit of the original — a [`Transaction`] (original →
//! edited words) plus respellings of spoken words (case and punctuation only) — and how a
//! text [`Splice`] changes it.
//!
//! This is the one definition of "is this transcript edited": the transaction is not the
//! identity. A respelled word is still the spoken word (same match key), so a change of case
//! or punctuation alone keeps the video as it is; any change of letters makes a new word.
//!
//! Words of a splice are matched to the words they replace by match key (longest common
//! subsequence), so retyping a selection as it was keeps it spoken. Pure; no I/O.

use std::collections::BTreeMap;

use super::edit::{EditError, Piece, Transaction};
use super::normalize::match_key;
use super::text_view::Splice;
use crate::timeline::Word;

/// Where a word of the edited transcript comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// Original word `k`, said in the source video.
    Spoken(usize),
    /// A word that is not in the source (synthesized).
    New(Word),
}

/// Respelled spoken words: original index → display text.
pub type Respellings = BTreeMap<usize, String>;

/// One respelling change: original word `k`, its display text before and after (`None`:
/// the original's own text).
#[derive(Debug, Clone, PartialEq)]
pub struct Respell {
    pub word: usize,
    pub before: Option<String>,
    pub after: Option<String>,
}

/// An edited transcript as the engine takes it: the edit of the original words and the
/// words it yields (with the user's display text). The one definition of "edited": the
/// edit is not the identity.
#[derive(Debug, Clone, PartialEq)]
pub struct EditedTranscript {
    pub edit: Transaction,
    pub words: Vec<Word>,
}

impl EditedTranscript {
    /// The transcript unedited.
    pub fn unedited(original: &[Word]) -> Self {
        Self {
            edit: Transaction::identity(original.len()),
            words: original.to_vec(),
        }
    }

    /// An edited transcript given as text (`--render --transcript`, a file): its words and
    /// their one diff against the original.
    pub fn of_text(original: &[Word], text: &str) -> Self {
        let words = super::words_from_text(text);
        Self {
            edit: super::diff(original, &words),
            words,
        }
    }

    /// Whether the video changes: words deleted, moved or new (a change of case or
    /// punctuation alone is not an edit).
    pub fn is_edited(&self) -> bool {
        changes_video(&self.edit)
    }

    /// The words as one line of text.
    pub fn text(&self) -> String {
        self.words
            .iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// Whether `edit` changes the video (the one test: not the identity).
pub fn changes_video(edit: &Transaction) -> bool {
    !edit.is_identity()
}

/// The origin of every edited word, in order.
pub fn origins(edit: &Transaction) -> Vec<Origin> {
    let mut out = Vec::with_capacity(edit.target_len());
    for p in edit.pieces() {
        match p {
            Piece::Source { start, end } => out.extend((*start..*end).map(Origin::Spoken)),
            Piece::New { words } => out.extend(words.iter().cloned().map(Origin::New)),
        }
    }
    out
}

/// The transaction whose target is `origins` (over `source_len` original words).
pub fn edit_from_origins(source_len: usize, origins: &[Origin]) -> Result<Transaction, EditError> {
    let mut pieces = Vec::new();
    for o in origins {
        pieces.push(match o {
            Origin::Spoken(k) => Piece::Source {
                start: *k,
                end: k + 1,
            },
            Origin::New(w) => Piece::New {
                words: vec![w.clone()],
            },
        });
    }
    Transaction::from_pieces(source_len, pieces)
}

/// The edited words: `edit` applied to `original`, respelled words with their new text.
pub fn render(
    original: &[Word],
    edit: &Transaction,
    respelled: &Respellings,
) -> Result<Vec<Word>, EditError> {
    let mut words = Vec::with_capacity(edit.target_len());
    for p in edit.pieces() {
        match p {
            Piece::Source { start, end } => {
                for (k, w) in original.iter().enumerate().take(*end).skip(*start) {
                    let mut w = w.clone();
                    if let Some(t) = respelled.get(&k) {
                        w.text.clone_from(t);
                    }
                    words.push(w);
                }
            }
            Piece::New { words: new } => words.extend(new.iter().cloned()),
        }
    }
    if original.len() != edit.source_len() {
        return Err(EditError::LengthMismatch {
            expected: edit.source_len(),
            got: original.len(),
        });
    }
    Ok(words)
}

/// The edit and respellings of `edited` against `original` (one diff, for edits saved as
/// words: a reopened `edits.json`).
pub fn edit_of_words(original: &[Word], edited: &[Word]) -> (Transaction, Respellings) {
    let edit = super::diff(original, edited);
    let mut respelled = Respellings::new();
    for (o, w) in origins(&edit).iter().zip(edited) {
        if let Origin::Spoken(k) = o {
            if original[*k].text != w.text {
                respelled.insert(*k, w.text.clone());
            }
        }
    }
    (edit, respelled)
}

/// `splice` applied to the edited words described by `edit` and `respelled`: the new
/// transaction and the respellings it changes.
pub fn apply_splice(
    original: &[Word],
    edit: &Transaction,
    respelled: &Respellings,
    splice: &Splice,
) -> Result<(Transaction, Vec<Respell>), EditError> {
    let mut all = origins(edit);
    let n = all.len();
    let range = splice.words.start.min(n)..splice.words.end.min(n);
    let old: Vec<Origin> = all[range.clone()].to_vec();
    let text_of = |o: &Origin| match o {
        Origin::Spoken(k) => respelled
            .get(k)
            .cloned()
            .unwrap_or_else(|| original[*k].text.clone()),
        Origin::New(w) => w.text.clone(),
    };
    let old_keys: Vec<String> = old.iter().map(|o| match_key(&text_of(o))).collect();
    let new_keys: Vec<String> = splice.tokens.iter().map(|t| match_key(t)).collect();
    let pairs = lcs(&old_keys, &new_keys);
    let mut respell = Vec::new();
    let mut replacement = Vec::with_capacity(splice.tokens.len());
    for (j, token) in splice.tokens.iter().enumerate() {
        let matched = pairs.iter().find(|(_, b)| *b == j).map(|(a, _)| &old[*a]);
        replacement.push(match matched {
            Some(Origin::Spoken(k)) => {
                let before = respelled.get(k).cloned();
                let after = (original[*k].text != *token).then(|| token.clone());
                if before != after {
                    respell.push(Respell {
                        word: *k,
                        before,
                        after,
                    });
                }
                Origin::Spoken(*k)
            }
            _ => Origin::New(Word::untimed(token.clone())),
        });
    }
    all.splice(range, replacement);
    Ok((edit_from_origins(original.len(), &all)?, respell))
}

/// Matched index pairs of a longest common subsequence of `a` and `b`.
fn lcs(a: &[String], b: &[String]) -> Vec<(usize, usize)> {
    let (n, m) = (a.len(), b.len());
    let mut t = vec![0u32; (n + 1) * (m + 1)];
    let at = |i: usize, j: usize| i * (m + 1) + j;
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            t[at(i, j)] = if a[i] == b[j] && !a[i].is_empty() {
                t[at(i + 1, j + 1)] + 1
            } else {
                t[at(i + 1, j)].max(t[at(i, j + 1)])
            };
        }
    }
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < n && j < m {
        if a[i] == b[j] && !a[i].is_empty() {
            out.push((i, j));
            i += 1;
            j += 1;
        } else if t[at(i + 1, j)] >= t[at(i, j + 1)] {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transcript::text_view::{Caret, TextView};
    use crate::transcript::words_from_text;

    fn timed(text: &str) -> Vec<Word> {
        words_from_text(text)
            .into_iter()
            .enumerate()
            .map(|(i, mut w)| {
                w.start = Some(crate::timeline::Seconds(i as f64));
                w.end = Some(crate::timeline::Seconds(i as f64 + 0.5));
                w
            })
            .collect()
    }

    /// Type `typed` at character `at` of the edited text; the new words and edit.
    fn type_at(
        original: &[Word],
        edit: &Transaction,
        re: &mut Respellings,
        at: usize,
        typed: &str,
    ) -> (Vec<Word>, Transaction) {
        let words = render(original, edit, re).unwrap();
        let view = TextView::new(words.iter().map(|w| w.text.as_str()));
        let splice = view.type_text(at..at, Caret::At(at), typed).unwrap();
        let (next, respell) = apply_splice(original, edit, re, &splice).unwrap();
        for r in respell {
            match r.after {
                Some(t) => re.insert(r.word, t),
                None => re.remove(&r.word),
            };
        }
        (render(original, &next, re).unwrap(), next)
    }

    #[test]
    fn punctuation_keeps_the_spoken_word_letters_make_a_new_one() {
        let original = timed("hello world");
        let mut re = Respellings::new();
        let id = Transaction::identity(2);
        let (words, edit) = type_at(&original, &id, &mut re, 5, ",");
        assert_eq!(words[0].text, "hello,");
        assert!(edit.is_identity(), "a comma is not an edit");
        assert!(words[0].is_timed());
        let (words, edit) = type_at(&original, &edit, &mut re, 6, "s");
        assert_eq!(words[0].text, "hello,s");
        assert!(!edit.is_identity());
        assert!(!words[0].is_timed(), "new letters: a new (untimed) word");
    }

    #[test]
    fn retyping_a_selection_as_it_was_keeps_it_spoken() {
        let original = timed("one two three");
        let view = TextView::new(original.iter().map(|w| w.text.as_str()));
        let s = view
            .type_text(0..13, Caret::At(13), "one Two three")
            .unwrap();
        let (edit, respell) = apply_splice(
            &original,
            &Transaction::identity(3),
            &Respellings::new(),
            &s,
        )
        .unwrap();
        assert!(edit.is_identity());
        assert_eq!(respell.len(), 1, "only the case of \"Two\" changed");
    }

    #[test]
    fn a_saved_edit_reads_back_as_the_same_edit() {
        let original = timed("a b c d");
        let mut edited = original.clone();
        edited.remove(1);
        edited[0].text = "A,".into();
        edited.push(Word::untimed("e"));
        let (edit, re) = edit_of_words(&original, &edited);
        assert_eq!(render(&original, &edit, &re).unwrap(), edited);
        assert_eq!(re.get(&0).map(String::as_str), Some("A,"));
    }
}
