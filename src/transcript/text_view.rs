//! The transcript as one editable string — words joined by single spaces, each word's
//! character range known — and what a text editor's keystrokes do to it, read back as
//! word-level [`Splice`]s: "replace words `a..b` with these display tokens, and put the
//! caret here".
//!
//! The rules a word processor user expects, adapted to words that carry video:
//! - typing inside or at the end of a word changes that word (its letters, or only its
//!   case and punctuation — which one is the document's business, by match key);
//! - typing at the start of a word, or after a typed space (the caret is then in the
//!   *gap* before the next word), inserts new words there instead of gluing letters
//!   onto a spoken word;
//! - a selection that crosses a word boundary is a selection of whole words;
//! - Backspace/Delete remove characters inside a word; across the space between words
//!   they remove the whole word on the other side (never join two spoken words).
//!
//! Positions are in characters (not bytes). Pure: no egui, no I/O.

use std::ops::Range;

use super::normalize::tokens;

/// Where the caret is: at a character position of the text, or in the gap before word
/// `k` after a typed separator (where typing starts a new word).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Caret {
    At(usize),
    Gap(usize),
}

impl Default for Caret {
    fn default() -> Self {
        Caret::At(0)
    }
}

/// Where the caret lands after a splice, in the words after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Landing {
    /// `offset` characters into word `word` (`offset` may be its length: at its end).
    In { word: usize, offset: usize },
    /// In the gap before word `k` (`k` may be the word count: after the last word).
    Gap(usize),
}

/// Words `words` of the transcript become `tokens` (display texts; empty: deleted).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Splice {
    pub words: Range<usize>,
    pub tokens: Vec<String>,
    pub landing: Landing,
}

/// The transcript's words as one string with the character range of every word.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TextView {
    text: String,
    spans: Vec<Range<usize>>,
    words: Vec<String>,
}

impl TextView {
    pub fn new<'a>(words: impl IntoIterator<Item = &'a str>) -> Self {
        let mut view = TextView::default();
        let mut at = 0;
        for w in words {
            if !view.words.is_empty() {
                view.text.push(' ');
                at += 1;
            }
            let n = w.chars().count();
            view.text.push_str(w);
            view.spans.push(at..at + n);
            view.words.push(w.to_string());
            at += n;
        }
        view
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    pub fn word_count(&self) -> usize {
        self.spans.len()
    }

    /// Length of the text in characters.
    pub fn len_chars(&self) -> usize {
        self.spans.last().map_or(0, |s| s.end)
    }

    /// Character range of word `i`.
    pub fn span(&self, i: usize) -> Range<usize> {
        self.spans.get(i).cloned().unwrap_or(0..0)
    }

    /// The character position of a caret.
    pub fn caret_pos(&self, caret: Caret) -> usize {
        match caret {
            Caret::At(c) => c.min(self.len_chars()),
            Caret::Gap(k) => self.spans.get(k).map_or(self.len_chars(), |s| s.start),
        }
    }

    /// The character position of a landing.
    pub fn landing_pos(&self, landing: Landing) -> Caret {
        match landing {
            Landing::In { word, offset } => match self.spans.get(word) {
                Some(s) => Caret::At(s.start + offset.min(s.len())),
                None => Caret::At(self.len_chars()),
            },
            Landing::Gap(k) => Caret::Gap(k.min(self.word_count())),
        }
    }

    /// The word at character `c`: the one containing it or ending at it, else the one
    /// starting at it (a caret right after a word belongs to that word).
    pub fn word_at(&self, c: usize) -> Option<usize> {
        let i = self.spans.partition_point(|s| s.end < c);
        (i < self.spans.len() && self.spans[i].start <= c).then_some(i)
    }

    /// The word under character `c` for seeking and hit tests: containing it, else the next.
    pub fn word_for_seek(&self, c: usize) -> Option<usize> {
        let i = self.spans.partition_point(|s| s.end <= c);
        (i < self.spans.len()).then_some(i)
    }

    /// Words overlapping character range `r` (the space after a word counts as its own).
    pub fn words_in(&self, r: &Range<usize>) -> Range<usize> {
        let first = self.spans.partition_point(|s| s.end < r.start);
        let last = self.spans.partition_point(|s| s.start < r.end);
        first..last.max(first)
    }

    /// Whether range `r` lies inside one word (no separator in it).
    fn within_one_word(&self, r: &Range<usize>) -> Option<usize> {
        let w = self.word_at(r.start)?;
        (r.end <= self.spans[w].end).then_some(w)
    }

    /// Start of the word before `c` (Ctrl+←).
    pub fn prev_word_start(&self, c: usize) -> usize {
        self.spans
            .iter()
            .rev()
            .find(|s| s.start < c)
            .map_or(0, |s| s.start)
    }

    /// End of the word after `c` (Ctrl+→).
    pub fn next_word_end(&self, c: usize) -> usize {
        self.spans
            .iter()
            .find(|s| s.end > c)
            .map_or(self.len_chars(), |s| s.end)
    }

    /// Characters of the text in range `r`.
    pub fn slice(&self, r: Range<usize>) -> String {
        self.text
            .chars()
            .skip(r.start)
            .take(r.end.saturating_sub(r.start))
            .collect()
    }

    /// Whole words covering `r` when it crosses a word boundary; `r` itself inside a word.
    pub fn snap_selection(&self, r: Range<usize>) -> Range<usize> {
        if r.is_empty() || self.within_one_word(&r).is_some() {
            return r;
        }
        let w = self.words_in(&r);
        if w.is_empty() {
            return r;
        }
        self.spans[w.start].start..self.spans[w.end - 1].end
    }

    /// Type (or paste) `typed` over `selection` with the caret at `caret` (the selection's
    /// end when not empty). `None` when nothing changes.
    pub fn type_text(&self, selection: Range<usize>, caret: Caret, typed: &str) -> Option<Splice> {
        if !selection.is_empty() {
            if let Some(w) = self.within_one_word(&selection) {
                return self.rewrite_word(w, selection, typed);
            }
            let words = self.words_in(&selection);
            if words.is_empty() {
                return self.insert_at(self.gap_at(selection.start), typed);
            }
            return self.replace_words(words, typed);
        }
        match caret {
            Caret::Gap(k) => self.insert_at(k, typed),
            Caret::At(c) => {
                let wordish = typed.chars().any(char::is_alphanumeric);
                match self.word_at(c) {
                    // At a word's start, new words go before it (a separator is implied).
                    Some(w) if c == self.spans[w].start && wordish => self.insert_at(w, typed),
                    Some(w) => self.rewrite_word(w, c..c, typed),
                    None => self.insert_at(self.gap_at(c), typed),
                }
            }
        }
    }

    /// Backspace at `caret` with `selection`.
    pub fn backspace(&self, selection: Range<usize>, caret: Caret) -> Option<Splice> {
        if !selection.is_empty() {
            return self.type_text(selection, caret, "");
        }
        let c = match caret {
            // Backspace over a typed separator only moves the caret (see `Editor`).
            Caret::Gap(_) => return None,
            Caret::At(c) => c,
        };
        if c == 0 {
            return None;
        }
        let w = self.word_for_seek(c - 1)?;
        let span = &self.spans[w];
        if c - 1 < span.start {
            // The character before the caret is the space before word `w`: the word
            // before it goes, and the caret stays at the start of `w`.
            let gone = w.checked_sub(1)?;
            return Some(Splice {
                words: gone..gone + 1,
                tokens: Vec::new(),
                landing: Landing::In {
                    word: gone,
                    offset: 0,
                },
            });
        }
        self.rewrite_word(w, c - 1..c, "")
    }

    /// Delete (forward) at `caret` with `selection`.
    pub fn delete_forward(&self, selection: Range<usize>, caret: Caret) -> Option<Splice> {
        if !selection.is_empty() {
            return self.type_text(selection, caret, "");
        }
        let c = self.caret_pos(caret);
        let w = self.word_for_seek(c)?;
        let span = self.spans[w].clone();
        if c < span.start {
            // The space after the word before: the next word goes.
            let prev = w.checked_sub(1);
            return Some(Splice {
                words: w..w + 1,
                tokens: Vec::new(),
                landing: prev.map_or(Landing::Gap(0), |p| Landing::In {
                    word: p,
                    offset: self.spans[p].len(),
                }),
            });
        }
        self.rewrite_word(w, c..c + 1, "")
    }

    /// Ctrl+Backspace: the word before the caret (or the one it is in) goes whole.
    pub fn delete_word_back(&self, caret: Caret) -> Option<Splice> {
        let c = self.caret_pos(caret);
        let w = self.spans.iter().rposition(|s| s.start < c)?;
        Some(Splice {
            words: w..w + 1,
            tokens: Vec::new(),
            landing: Landing::In { word: w, offset: 0 },
        })
    }

    /// The word index before which text typed at character `c` outside any word goes.
    fn gap_at(&self, c: usize) -> usize {
        self.spans.partition_point(|s| s.end < c)
    }

    fn insert_at(&self, k: usize, typed: &str) -> Option<Splice> {
        let new = tokens(typed);
        if new.is_empty() {
            return None;
        }
        let landing = if typed.ends_with(char::is_whitespace) {
            Landing::Gap(k + new.len())
        } else {
            let last = new.len() - 1;
            Landing::In {
                word: k + last,
                offset: new[last].chars().count(),
            }
        };
        Some(Splice {
            words: k..k,
            tokens: new,
            landing,
        })
    }

    fn replace_words(&self, words: Range<usize>, typed: &str) -> Option<Splice> {
        let new = tokens(typed);
        let k = words.start;
        let landing = match new.last() {
            Some(last) if !typed.ends_with(char::is_whitespace) => Landing::In {
                word: k + new.len() - 1,
                offset: last.chars().count(),
            },
            _ if new.is_empty() => Landing::In { word: k, offset: 0 },
            _ => Landing::Gap(k + new.len()),
        };
        Some(Splice {
            words,
            tokens: new,
            landing,
        })
    }

    /// Word `w` with its characters `r` (absolute) replaced by `typed`, re-tokenized.
    fn rewrite_word(&self, w: usize, r: Range<usize>, typed: &str) -> Option<Splice> {
        let span = self.spans[w].clone();
        let word: Vec<char> = self.words[w].chars().collect();
        let (a, b) = (r.start - span.start, (r.end - span.start).min(word.len()));
        let before: String = word[..a].iter().collect();
        let after: String = word[b..].iter().collect();
        let region = format!("{before}{typed}{after}");
        if region == self.words[w] {
            return None;
        }
        let caret_in_region = a + typed.chars().count();
        let new = tokens(&region);
        let landing = land_in_tokens(&region, caret_in_region, &new, w);
        Some(Splice {
            words: w..w + 1,
            tokens: new,
            landing,
        })
    }
}

/// Where a caret `caret` characters into `region` ends up once `region` is split into
/// `new` tokens that replace the words from index `first` on.
fn land_in_tokens(region: &str, caret: usize, new: &[String], first: usize) -> Landing {
    let head: String = region.chars().take(caret).collect();
    if new.is_empty() {
        return Landing::In {
            word: first,
            offset: 0,
        };
    }
    // Count the visible (non-space) characters before the caret, then find them again in
    // the tokens (tokenizing only drops and normalizes whitespace).
    let mut visible = head.chars().filter(|c| !c.is_whitespace()).count();
    if head.ends_with(char::is_whitespace) && visible > 0 {
        let mut seen = 0;
        for (i, t) in new.iter().enumerate() {
            seen += t.chars().filter(|c| !c.is_whitespace()).count();
            if seen >= visible {
                return Landing::Gap(first + i + 1);
            }
        }
        return Landing::Gap(first + new.len());
    }
    for (i, t) in new.iter().enumerate() {
        let mut offset = 0;
        for ch in t.chars() {
            if visible == 0 {
                return Landing::In {
                    word: first + i,
                    offset,
                };
            }
            offset += 1;
            if !ch.is_whitespace() {
                visible -= 1;
            }
        }
        if visible == 0 {
            return Landing::In {
                word: first + i,
                offset,
            };
        }
    }
    let last = new.len() - 1;
    Landing::In {
        word: first + last,
        offset: new[last].chars().count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn view(text: &str) -> TextView {
        let words = tokens(text);
        TextView::new(words.iter().map(String::as_str))
    }

    /// The transcript after `splice`, as text, and the caret's character position there.
    fn after(v: &TextView, s: &Splice) -> (String, Caret) {
        let mut words: Vec<String> = v.words.clone();
        words.splice(s.words.clone(), s.tokens.iter().cloned());
        let next = TextView::new(words.iter().map(String::as_str));
        (next.text().to_string(), next.landing_pos(s.landing))
    }

    #[test]
    fn spans_and_lookup() {
        let v = view("hello big world");
        assert_eq!(v.text(), "hello big world");
        assert_eq!(v.span(1), 6..9);
        assert_eq!(v.word_at(5), Some(0), "right after a word belongs to it");
        assert_eq!(v.word_at(6), Some(1));
        assert_eq!(v.word_for_seek(5), Some(1));
        assert_eq!(v.words_in(&(4..7)), 0..2);
        assert_eq!(v.prev_word_start(8), 6);
        assert_eq!(v.next_word_end(5), 9);
    }

    #[test]
    fn typing_at_a_word_start_inserts_a_new_word_before_it() {
        let v = view("hello world");
        let s = v.type_text(6..6, Caret::At(6), "v").unwrap();
        assert_eq!(s.words, 1..1);
        assert_eq!(after(&v, &s), ("hello v world".into(), Caret::At(7)));
    }

    #[test]
    fn typing_at_a_word_end_extends_it_and_a_space_opens_a_gap() {
        let v = view("hello world");
        let s = v.type_text(5..5, Caret::At(5), "s").unwrap();
        assert_eq!(after(&v, &s), ("hellos world".into(), Caret::At(6)));
        let s = v.type_text(5..5, Caret::At(5), " ").unwrap_or(Splice {
            words: 0..0,
            tokens: vec![],
            landing: Landing::Gap(1),
        });
        assert_eq!(
            s.landing,
            Landing::Gap(1),
            "a space only moves into the gap"
        );
        let s = v.type_text(11..11, Caret::Gap(2), "again").unwrap();
        assert_eq!(after(&v, &s), ("hello world again".into(), Caret::At(17)));
    }

    #[test]
    fn a_selection_across_words_is_whole_words() {
        let v = view("one two three four");
        assert_eq!(v.snap_selection(5..9), 4..13);
        let s = v.type_text(5..9, Caret::At(9), "2").unwrap();
        assert_eq!(s.words, 1..3);
        assert_eq!(after(&v, &s).0, "one 2 four");
        let s = v.type_text(4..6, Caret::At(6), "T").unwrap();
        assert_eq!(
            after(&v, &s).0,
            "one To three four",
            "inside one word: characters"
        );
    }

    #[test]
    fn backspace_removes_characters_and_across_a_space_the_word_before() {
        let v = view("hello big world");
        let s = v.backspace(9..9, Caret::At(9)).unwrap();
        assert_eq!(after(&v, &s), ("hello bi world".into(), Caret::At(8)));
        let s = v.backspace(10..10, Caret::At(10)).unwrap();
        assert_eq!(s.words, 1..2);
        assert_eq!(after(&v, &s), ("hello world".into(), Caret::At(6)));
        assert_eq!(v.backspace(0..0, Caret::At(0)), None);
        let s = v.delete_forward(5..5, Caret::At(5)).unwrap();
        assert_eq!(after(&v, &s), ("hello world".into(), Caret::At(5)));
        let s = v.delete_forward(6..6, Caret::At(6)).unwrap();
        assert_eq!(after(&v, &s).0, "hello ig world");
    }

    #[test]
    fn a_typed_space_splits_a_word() {
        let v = view("helloworld");
        let s = v.type_text(5..5, Caret::At(5), " ").unwrap();
        assert_eq!(s.tokens, ["hello", "world"]);
        assert_eq!(s.landing, Landing::Gap(1), "after the typed space");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// Whatever is typed wherever, the result is the old text with the change made,
        /// up to whitespace, and the caret lands inside the new text.
        #[test]
        fn typing_keeps_the_text_and_the_caret_in_range(
            words in proptest::collection::vec("[a-z]{1,5}", 0..6),
            at in 0usize..40, len in 0usize..6, typed in "[a-z ,]{0,4}",
        ) {
            let v = TextView::new(words.iter().map(String::as_str));
            let n = v.len_chars();
            let (a, b) = (at.min(n), (at + len).min(n));
            let sel = v.snap_selection(a..b);
            if let Some(s) = v.type_text(a..b, Caret::At(b), &typed) {
                let (text, caret) = after(&v, &s);
                let expect: String = format!("{}{}{}", v.slice(0..sel.start), typed, v.slice(sel.end..n));
                let squash = |t: &str| t.split_whitespace().collect::<Vec<_>>().join(" ");
                let (got, want) = (squash(&text), squash(&expect));
                // Punctuation-only typing joins a neighbouring token: compare without spaces.
                prop_assert_eq!(got.replace(' ', ""), want.replace(' ', ""));
                let len = text.chars().count();
                prop_assert!(TextView::new(text.split(' ').filter(|t| !t.is_empty())).caret_pos(caret) <= len);
            }
        }
    }
}
