//! What the keyboard does while the caret is in the transcript: input events (typed text,
//! keys, the platform's cut/copy/paste) → caret moves and [`EditorAction`]s.
//!
//! Owns only the caret arithmetic; the document changes are the app's (it applies the
//! actions). Row moves (↑/↓, Home/End, PageUp/PageDown) use the laid-out galley.

use std::sync::Arc;

use egui::text::{CCursor, Galley};
use egui::{Event, Key, Modifiers};

use super::{EditorAction, TextEditor};
use crate::transcript::Caret;

/// Rows one PageUp/PageDown moves.
const PAGE_ROWS: usize = 12;

impl TextEditor {
    /// Handle input events (the editor has keyboard focus) until one changes the words:
    /// the rest wait for the next frame (`pending`), when the text has the change, since
    /// each keystroke is read against the words as they are after the one before.
    pub(super) fn handle_events(
        &mut self,
        events: Vec<Event>,
        galley: &Arc<Galley>,
        out: &mut Vec<EditorAction>,
    ) {
        let mut events = events.into_iter();
        while let Some(e) = events.next() {
            match &e {
                Event::Text(t) if !t.is_empty() => self.typed(t, "Type", out),
                Event::Paste(t) => self.paste(t, out),
                Event::Cut => self.cut(out),
                Event::Copy => out.push(EditorAction::Copy(self.selected_text())),
                Event::Key {
                    key,
                    pressed: true,
                    modifiers,
                    ..
                } => self.key(*key, *modifiers, galley, out),
                _ => {}
            }
            let changes = out.iter().any(|a| {
                matches!(
                    a,
                    EditorAction::Splice(..) | EditorAction::Cut(_) | EditorAction::PasteMove(_)
                )
            });
            if changes {
                self.pending.extend(events);
                return;
            }
        }
    }

    fn key(&mut self, key: Key, m: Modifiers, galley: &Arc<Galley>, out: &mut Vec<EditorAction>) {
        let word = m.command;
        let sel = self.selection();
        let pos = self.view.caret_pos(self.caret);
        match key {
            Key::Escape => out.push(EditorAction::Leave),
            Key::Backspace => {
                let splice = if m.command {
                    self.view.delete_word_back(self.caret)
                } else {
                    self.view.backspace(sel, self.caret)
                };
                match (splice, self.caret) {
                    (Some(s), _) => out.push(EditorAction::Splice(s, "Delete")),
                    // Backspace over a typed space: back to the end of the word before.
                    (None, Caret::Gap(k)) if k > 0 => {
                        self.move_to(self.view.span(k - 1).end, false)
                    }
                    (None, _) => {}
                }
            }
            Key::Delete => {
                let splice = if m.command {
                    self.view
                        .word_for_seek(pos)
                        .map(|w| crate::transcript::Splice {
                            words: w..w + 1,
                            tokens: Vec::new(),
                            landing: crate::transcript::Landing::In { word: w, offset: 0 },
                        })
                } else {
                    self.view.delete_forward(sel, self.caret)
                };
                if let Some(s) = splice {
                    out.push(EditorAction::Splice(s, "Delete"));
                }
            }
            Key::ArrowLeft => {
                let to = match (word, sel.is_empty() || m.shift) {
                    (true, _) => self.view.prev_word_start(pos),
                    (false, true) => pos.saturating_sub(1),
                    (false, false) => sel.start,
                };
                self.move_to(to, m.shift);
            }
            Key::ArrowRight => {
                let to = match (word, sel.is_empty() || m.shift) {
                    (true, _) => self.view.next_word_end(pos),
                    (false, true) => (pos + 1).min(self.view.len_chars()),
                    (false, false) => sel.end,
                };
                self.move_to(to, m.shift);
            }
            Key::ArrowUp | Key::ArrowDown | Key::PageUp | Key::PageDown => {
                let rows = if matches!(key, Key::PageUp | Key::PageDown) {
                    PAGE_ROWS
                } else {
                    1
                };
                let up = matches!(key, Key::ArrowUp | Key::PageUp);
                let (mut c, mut h) = (CCursor::new(self.shown.shown_pos(pos)), self.h_pos);
                for _ in 0..rows {
                    (c, h) = if up {
                        galley.cursor_up_one_row(&c, h)
                    } else {
                        galley.cursor_down_one_row(&c, h)
                    };
                }
                self.move_to(self.shown.view_pos(c.index.0), m.shift);
                self.h_pos = h;
                return;
            }
            Key::Home | Key::End => {
                let c = CCursor::new(self.shown.shown_pos(pos));
                let to = match (key == Key::Home, m.command) {
                    (true, true) => 0,
                    (false, true) => self.view.len_chars(),
                    (true, false) => self.shown.view_pos(galley.cursor_begin_of_row(&c).index.0),
                    (false, false) => self.shown.view_pos(galley.cursor_end_of_row(&c).index.0),
                };
                self.move_to(to, m.shift);
            }
            Key::A if m.command => {
                self.anchor = 0;
                self.caret = Caret::At(self.view.len_chars());
            }
            // Without the platform's clipboard shortcuts (a test harness), the keys.
            Key::X if m.command => self.cut(out),
            Key::C if m.command => out.push(EditorAction::Copy(self.selected_text())),
            Key::V if m.command && self.cut.is_some() => {
                let text = self
                    .cut
                    .as_ref()
                    .map(|c| c.text.clone())
                    .unwrap_or_default();
                self.paste(&text, out);
            }
            _ => return,
        }
        self.h_pos = None;
    }

    /// Move the caret to character `to`, extending the selection when `extend`.
    pub(super) fn move_to(&mut self, to: usize, extend: bool) {
        let to = to.min(self.view.len_chars());
        if !extend {
            self.anchor = to;
        }
        self.caret = Caret::At(to);
        self.scroll_to_caret = true;
    }

    fn typed(&mut self, text: &str, label: &'static str, out: &mut Vec<EditorAction>) {
        let text = text.replace(['\n', '\r', '\t'], " ");
        match self.view.type_text(self.selection(), self.caret, &text) {
            Some(s) => out.push(EditorAction::Splice(s, label)),
            None if text.trim().is_empty() => {
                // A space where it changes nothing: the caret moves into the gap after the
                // word it is at, so the next letters start a new word.
                let pos = self.view.caret_pos(self.caret);
                if let Some(w) = self.view.word_at(pos) {
                    if pos == self.view.span(w).end {
                        self.caret = Caret::Gap(w + 1);
                        self.anchor = self.view.caret_pos(self.caret);
                    }
                }
            }
            None => {}
        }
    }

    /// Ctrl+X: the selected words (whole words) leave the text and wait to be pasted.
    fn cut(&mut self, out: &mut Vec<EditorAction>) {
        let sel = self.selection();
        if sel.is_empty() {
            return;
        }
        let words = self.view.words_in(&sel);
        if !words.is_empty() {
            out.push(EditorAction::Cut(words));
        }
    }

    /// Ctrl+V: the cut words move here when the clipboard still holds them; other text is
    /// typed in as new words.
    fn paste(&mut self, text: &str, out: &mut Vec<EditorAction>) {
        let same = |a: &str, b: &str| a.split_whitespace().eq(b.split_whitespace());
        if self.cut.as_ref().is_some_and(|c| same(&c.text, text)) {
            let at = self.paste_point();
            out.push(EditorAction::PasteMove(at));
            return;
        }
        self.typed(text, "Paste", out);
    }

    /// The word boundary nearest the caret (where pasted words go).
    fn paste_point(&self) -> usize {
        match self.caret {
            Caret::Gap(k) => k,
            Caret::At(c) => match self.view.word_at(c) {
                Some(w) => {
                    let s = self.view.span(w);
                    if c <= s.start + s.len() / 2 {
                        w
                    } else {
                        w + 1
                    }
                }
                None => self.view.word_for_seek(c).unwrap_or(self.view.word_count()),
            },
        }
    }
}
