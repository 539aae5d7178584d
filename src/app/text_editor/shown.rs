//! The text as laid out: the edited words (the [`TextView`]) and, with "show deletions" on,
//! the deleted spoken words inserted where they were, struck through. Maps character
//! positions both ways: caret, selection and word spans live in the view; a click into
//! deleted text lands in the gap where it is shown (a double-click restores it).

use std::ops::Range;

use crate::transcript::TextView;

/// Deleted spoken words as the editor shows them.
#[derive(Debug, Clone, PartialEq)]
pub struct DeletedWords {
    /// The edited word they are shown before (the word count: after the last word).
    pub before: usize,
    /// Their original word indices.
    pub original: Range<usize>,
    /// Their text.
    pub text: String,
}

/// Deleted text shown at one gap of the view.
#[derive(Debug, Clone, PartialEq)]
struct Insert {
    /// Edited word it is shown before (`== word count`: after the last word).
    before: usize,
    /// The original words it shows.
    original: Range<usize>,
    /// View position it is inserted at.
    at: usize,
    /// Its text as laid out, spaces included.
    text: String,
    chars: usize,
    /// Inserted after the text's end (shifts no view position).
    at_end: bool,
}

/// Inserts of deleted text into a view.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShownText {
    inserts: Vec<Insert>,
}

impl ShownText {
    /// `deleted` ordered by gap (see `transcript::deletions`); several runs at one gap are
    /// shown one after the other.
    pub fn new(view: &TextView, deleted: &[DeletedWords]) -> Self {
        let n = view.word_count();
        let inserts = deleted
            .iter()
            .map(|d| {
                let (before, words) = (d.before.min(n), &d.text);
                let (at, text, at_end) = if n == 0 {
                    (0, words.clone(), true)
                } else if before == n {
                    (view.len_chars(), format!(" {words}"), true)
                } else {
                    (view.span(before).start, format!("{words} "), false)
                };
                Insert {
                    before,
                    original: d.original.clone(),
                    at,
                    chars: text.chars().count(),
                    text,
                    at_end,
                }
            })
            .collect();
        Self { inserts }
    }

    /// The deleted text laid out just before edited word `i` (`i == word count`: at the end).
    pub fn before_word(&self, i: usize) -> impl Iterator<Item = &str> {
        self.inserts
            .iter()
            .filter(move |x| x.before == i)
            .map(|x| x.text.as_str())
    }

    /// Characters of deleted text in the layout.
    pub fn extra_chars(&self) -> usize {
        self.inserts.iter().map(|x| x.chars).sum()
    }

    /// View position → layout position (a caret at a word start stays right before it).
    pub fn shown_pos(&self, c: usize) -> usize {
        c + self
            .inserts
            .iter()
            .filter(|x| !x.at_end && x.at <= c)
            .map(|x| x.chars)
            .sum::<usize>()
    }

    /// The deleted words at layout position `g`, if it is inside some: (the gap they are
    /// shown in, their original indices).
    pub fn deleted_at(&self, g: usize) -> Option<(usize, Range<usize>)> {
        let mut offset = 0;
        for x in &self.inserts {
            let start = x.at + offset;
            if (start..start + x.chars).contains(&g) {
                return Some((x.before, x.original.clone()));
            }
            offset += x.chars;
        }
        None
    }

    /// Layout position → view position; inside deleted text, the gap it is shown in.
    pub fn view_pos(&self, g: usize) -> usize {
        let mut offset = 0;
        for x in &self.inserts {
            let start = x.at + offset;
            if g < start {
                break;
            }
            if g < start + x.chars {
                return x.at;
            }
            offset += x.chars;
        }
        g - offset
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(words: &[&str], deleted: &[(usize, &str)]) -> (TextView, ShownText, String) {
        let view = TextView::new(words.iter().copied());
        let deleted: Vec<DeletedWords> = deleted
            .iter()
            .enumerate()
            .map(|(i, (g, t))| DeletedWords {
                before: *g,
                original: i * 10..i * 10 + 1,
                text: t.to_string(),
            })
            .collect();
        let s = ShownText::new(&view, &deleted);
        // The layout as the editor builds it.
        let mut text = String::new();
        for (i, w) in words.iter().enumerate() {
            if i > 0 {
                text.push(' ');
            }
            s.before_word(i).for_each(|t| text.push_str(t));
            text.push_str(w);
        }
        s.before_word(words.len()).for_each(|t| text.push_str(t));
        (view, s, text)
    }

    #[test]
    fn positions_map_around_deleted_text() {
        // "a c" with "b" deleted between: "a b c"
        let (view, s, text) = shown(&["a", "c"], &[(1, "b")]);
        assert_eq!(text, "a b c");
        assert_eq!(s.extra_chars(), 2);
        assert_eq!(text.chars().count(), view.len_chars() + s.extra_chars());
        assert_eq!(s.shown_pos(0), 0);
        assert_eq!(s.shown_pos(1), 1, "the end of a stays before the deletion");
        assert_eq!(s.shown_pos(2), 4, "the start of c is after it");
        assert_eq!(s.view_pos(2), 2, "a click on b lands before c");
        assert_eq!(s.view_pos(4), 2);
        assert_eq!(s.view_pos(5), 3);
        assert_eq!(s.deleted_at(2), Some((1, 0..1)), "b is the deletion");
        assert_eq!(s.deleted_at(1), None);
        assert_eq!(s.deleted_at(4), None);
    }

    #[test]
    fn deletions_at_both_ends_and_of_everything() {
        let (view, s, text) = shown(&["b", "c"], &[(0, "a"), (2, "d e")]);
        assert_eq!(text, "a b c d e");
        assert_eq!(text.chars().count(), view.len_chars() + s.extra_chars());
        assert_eq!(s.shown_pos(0), 2);
        assert_eq!(
            s.shown_pos(view.len_chars()),
            5,
            "the end stays before the tail"
        );
        assert_eq!(s.view_pos(8), view.len_chars());
        let (_, s, text) = shown(&[], &[(0, "a b")]);
        assert_eq!(text, "a b");
        assert_eq!(s.view_pos(2), 0);
    }

    #[test]
    fn every_view_position_round_trips() {
        let (view, s, _) = shown(
            &["one", "three", "five"],
            &[(0, "zero"), (1, "two"), (2, "four"), (3, "six")],
        );
        for c in 0..=view.len_chars() {
            assert_eq!(s.view_pos(s.shown_pos(c)), c, "position {c}");
        }
    }
}
