//! The transcript as a text surface: a caret between or inside words, selection by drag,
//! Shift+click and Shift+arrows, typing that becomes words (see `transcript::text_view` for
//! the rules), and how words look — new words in their own style, low-confidence words
//! underlined, fillers tinted, the word under the playhead highlighted, and with "show
//! deletions" on the deleted spoken words struck through where they were ([`shown`]).
//!
//! Owns the caret, the selection, the laid-out text and the cut words waiting to be moved;
//! it never changes the document itself: it returns [`EditorAction`]s for the app to apply.
//! Each visible word is also an accessibility node (a screen reader, or a UI test, can find
//! and click it by its text).

mod keys;
mod shown;

use std::ops::Range;
use std::sync::Arc;

use egui::text::{CCursor, Galley, LayoutJob, TextFormat};
use egui::text_selection::CCursorRange;
use egui::{Color32, Id, Rect, Sense, Stroke};

use crate::engine::project::WordFacts;
use crate::timeline::Word;
use crate::transcript::word_edit::Origin;
use crate::transcript::{Caret, Landing, Splice, TextView};
pub use shown::DeletedWords;
use shown::ShownText;

/// Alignment confidence below which a spoken word is underlined.
const LOW_CONFIDENCE: f32 = 0.5;
/// Colour of new (not yet spoken) words.
pub const NEW_WORD: Color32 = Color32::from_rgb(230, 160, 60);

/// What the editor asks the app to do.
#[derive(Debug, Clone, PartialEq)]
pub enum EditorAction {
    /// Change the words (label: the undo step's name).
    Splice(Splice, &'static str),
    /// Cut words (remembered for a move, then deleted).
    Cut(Range<usize>),
    /// Move the cut words before word `k`.
    PasteMove(usize),
    /// Put text on the system clipboard.
    Copy(String),
    /// Move the playhead to word `k`.
    Seek(usize),
    /// Put deleted original words `original` back, before edited word `before`.
    Restore {
        before: usize,
        original: Range<usize>,
    },
    /// Leave the text (Escape): single-key shortcuts apply again.
    Leave,
}

/// Cut words waiting for Ctrl+V: their text (as put on the clipboard) and origins.
#[derive(Debug, Clone, PartialEq)]
pub struct CutWords {
    pub text: String,
    pub origins: Vec<Origin>,
}

/// What the editor shows this frame.
pub struct EditorInput<'a> {
    pub words: &'a [Word],
    pub origins: &'a [Origin],
    /// Per original word (may be empty).
    pub facts: &'a [WordFacts],
    /// Edited words suggested as fillers.
    pub fillers: &'a [Range<usize>],
    /// The word under the playhead.
    pub playing: Option<usize>,
    pub revision: u64,
    /// Deleted spoken words to show struck through, ordered by where; empty unless "show
    /// deletions" is on.
    pub deleted: &'a [DeletedWords],
}

/// (revision, wrap width, deletions shown) of the laid-out text, the galley and each word's
/// rectangle.
type LaidOut = ((u64, u32, bool), Arc<Galley>, Vec<Rect>);

#[derive(Default)]
pub struct TextEditor {
    /// Where the selection started (characters); equals the caret's position when empty.
    pub anchor: usize,
    pub caret: Caret,
    pub cut: Option<CutWords>,
    view: TextView,
    laid_out: Option<LaidOut>,
    h_pos: Option<f32>,
    scroll_to_caret: bool,
    /// Input events after one that changed the words, for the next frame.
    pending: Vec<egui::Event>,
    /// Show deleted words struck through (View ▸ Show deletions).
    pub show_deletions: bool,
    /// The deleted text in the layout, and the position maps around it.
    shown: ShownText,
}

impl TextEditor {
    pub fn id() -> Id {
        Id::unique("transcript-text")
    }

    /// Whether the caret is in the transcript (keys type).
    pub fn has_focus(ctx: &egui::Context) -> bool {
        ctx.memory(|m| m.has_focus(Self::id()))
    }

    /// The selected characters.
    pub fn selection(&self) -> Range<usize> {
        let c = self.view.caret_pos(self.caret);
        self.anchor.min(c)..self.anchor.max(c)
    }

    /// The selected words (whole words overlapping the selection).
    pub fn selected_words(&self) -> Range<usize> {
        let sel = self.selection();
        if sel.is_empty() {
            let k = self.view.word_for_seek(sel.start).unwrap_or(0);
            return k..k;
        }
        self.view.words_in(&sel)
    }

    pub fn selected_text(&self) -> String {
        self.view.slice(self.selection())
    }

    /// The word the caret is in or at (where typing is previewed).
    pub fn caret_word(&self) -> Option<usize> {
        match self.caret {
            Caret::Gap(k) => k.checked_sub(1),
            Caret::At(c) => self.view.word_at(c),
        }
    }

    /// Select edited words `range` (e.g. after a click on the tracks).
    pub fn select_words(&mut self, range: Range<usize>) {
        self.sync(None);
        let (a, b) = (
            self.view.span(range.start),
            self.view.span(range.end.max(1) - 1),
        );
        self.anchor = a.start;
        self.caret = Caret::At(if range.is_empty() { a.start } else { b.end });
    }

    /// Refresh the text after the document changed (`words`), placing the caret at `landing`.
    pub fn after_change(&mut self, words: &[Word], landing: Option<Landing>) {
        self.view = TextView::new(words.iter().map(|w| w.text.as_str()));
        self.laid_out = None;
        if let Some(l) = landing {
            self.caret = self.view.landing_pos(l);
            self.anchor = self.view.caret_pos(self.caret);
            self.scroll_to_caret = true;
        }
        self.sync(None);
    }

    /// Keep caret and anchor inside the text.
    fn sync(&mut self, _: Option<()>) {
        let n = self.view.len_chars();
        self.anchor = self.anchor.min(n);
        if let Caret::At(c) = self.caret {
            self.caret = Caret::At(c.min(n));
        }
        if let Caret::Gap(k) = self.caret {
            if k > self.view.word_count() {
                self.caret = Caret::At(n);
            }
        }
    }

    /// Draw the transcript and handle pointer and keyboard; the actions for the app.
    pub fn show(&mut self, ui: &mut egui::Ui, input: &EditorInput) -> Vec<EditorAction> {
        let mut out = Vec::new();
        let width = ui.available_width().max(80.0);
        let key = (input.revision, width as u32, !input.deleted.is_empty());
        if self.view.word_count() != input.words.len()
            || self
                .laid_out
                .as_ref()
                .is_none_or(|(k, _, _)| k.0 != input.revision)
        {
            self.view = TextView::new(input.words.iter().map(|w| w.text.as_str()));
            self.sync(None);
        }
        if self.laid_out.as_ref().is_none_or(|(k, _, _)| *k != key) {
            self.shown = ShownText::new(&self.view, input.deleted);
            let galley = ui
                .painter()
                .layout_job(layout(ui, input, &self.view, &self.shown, width));
            let rects = word_rects(&galley, &self.view, &self.shown);
            self.laid_out = Some((key, galley, rects));
        }
        let Some((_, galley, rects)) = self.laid_out.clone() else {
            return out;
        };
        let size = galley.size().max(egui::vec2(width, 24.0));
        let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
        let response = ui
            .interact(rect, Self::id(), Sense::click_and_drag())
            .union(response);
        response.widget_info(|| {
            egui::WidgetInfo::labeled(egui::Role::MultilineTextInput, true, "Transcript")
        });
        let origin = rect.min;
        self.pointer(ui, &response, &galley, origin, &mut out);
        if response.has_focus() {
            ui.memory_mut(|m| {
                m.set_focus_lock_filter(
                    Self::id(),
                    egui::EventFilter {
                        tab: true,
                        horizontal_arrows: true,
                        vertical_arrows: true,
                        escape: true,
                    },
                )
            });
            let mut events = std::mem::take(&mut self.pending);
            events.extend(ui.input(|i| i.events.clone()));
            self.handle_events(events, &galley, &mut out);
            if !self.pending.is_empty() {
                ui.ctx().request_repaint();
            }
        }
        self.paint(ui, input, &galley, &rects, origin, response.has_focus());
        // One accessibility node per visible word, labelled with its text.
        let clip = ui.clip_rect();
        for (i, (r, w)) in rects.iter().zip(input.words).enumerate() {
            let r = r.translate(origin.to_vec2());
            if r.intersects(clip) {
                ui.interact(r, Self::id().with(i), Sense::hover())
                    .widget_info(|| egui::WidgetInfo::labeled(egui::Role::Label, true, &w.text));
            }
        }
        out
    }

    fn pointer(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        galley: &Arc<Galley>,
        origin: egui::Pos2,
        out: &mut Vec<EditorAction>,
    ) {
        let Some(pos) = response.interact_pointer_pos() else {
            return;
        };
        let g = galley.cursor_from_pos(pos - origin).index.0;
        let c = self.shown.view_pos(g);
        let shift = ui.input(|i| i.modifiers.shift);
        if let (true, Some((before, original))) =
            (response.double_clicked(), self.shown.deleted_at(g))
        {
            out.push(EditorAction::Restore { before, original });
        } else if response.double_clicked() {
            if let Some(w) = self.view.word_for_seek(c) {
                let s = self.view.span(w);
                self.anchor = s.start;
                self.caret = Caret::At(s.end);
            }
        } else if response.clicked() || response.drag_started() {
            response.request_focus();
            self.move_to(c, shift);
            if !shift && response.clicked() {
                if let Some(w) = self.view.word_for_seek(c) {
                    out.push(EditorAction::Seek(w));
                }
            }
        } else if response.dragged() {
            self.move_to(c, true);
        }
    }

    fn paint(
        &mut self,
        ui: &egui::Ui,
        input: &EditorInput,
        galley: &Arc<Galley>,
        rects: &[Rect],
        origin: egui::Pos2,
        focused: bool,
    ) {
        let painter = ui.painter();
        if let Some(r) = input.playing.and_then(|i| rects.get(i)) {
            let playing = Color32::from_rgba_unmultiplied(90, 140, 255, 70);
            painter.rect_filled(r.translate(origin.to_vec2()).expand(1.0), 2.0, playing);
        }
        let mut galley = Arc::clone(galley);
        let sel = self.selection();
        if !sel.is_empty() {
            egui::text_selection::visuals::paint_text_selection(
                &mut galley,
                ui.visuals(),
                &CCursorRange::two(
                    CCursor::new(self.shown.shown_pos(sel.start)),
                    CCursor::new(self.shown.shown_pos(sel.end)),
                ),
                None,
            );
        }
        painter.galley(origin, Arc::clone(&galley), ui.visuals().text_color());
        if focused {
            let at = self.shown.shown_pos(self.view.caret_pos(self.caret));
            let mut caret = galley.pos_from_cursor(CCursor::new(at));
            if let Caret::Gap(_) = self.caret {
                // In the gap: just before the next word, after the space.
                caret = caret.translate(egui::vec2(-2.0, 0.0));
            }
            let caret = caret.translate(origin.to_vec2());
            egui::text_selection::visuals::paint_cursor_end(painter, ui.visuals(), caret);
            if std::mem::take(&mut self.scroll_to_caret) {
                ui.scroll_to_rect(caret.expand(24.0), None);
            }
        }
    }
}

/// The text of `view` as a layout job, each word in its style, with `shown`'s deleted text.
fn layout(
    ui: &egui::Ui,
    input: &EditorInput,
    view: &TextView,
    shown: &ShownText,
    width: f32,
) -> LayoutJob {
    let font = egui::FontId::proportional(17.0);
    let text = ui.visuals().text_color();
    let plain = TextFormat::simple(font.clone(), text);
    let mut deleted = TextFormat::simple(font.clone(), ui.visuals().weak_text_color());
    deleted.strikethrough = Stroke::new(1.5, ui.visuals().weak_text_color());
    let mut job = LayoutJob::default();
    job.wrap.max_width = width;
    let mut paragraph = 0;
    for (i, w) in input.words.iter().enumerate() {
        if i > 0 {
            let ends = paragraph >= PARAGRAPH_WORDS && ends_sentence(&input.words[i - 1].text);
            if ends {
                paragraph = 0;
            }
            job.append(if ends { "\n" } else { " " }, 0.0, plain.clone());
        }
        paragraph += 1;
        for t in shown.before_word(i) {
            job.append(t, 0.0, deleted.clone());
        }
        let mut f = plain.clone();
        match input.origins.get(i) {
            Some(Origin::Spoken(k)) => {
                if let Some(facts) = input.facts.get(*k) {
                    if facts.confidence < LOW_CONFIDENCE {
                        f.underline = Stroke::new(1.5, Color32::from_rgb(210, 80, 80));
                    }
                }
            }
            _ => {
                f.italics = true;
                f.color = NEW_WORD;
            }
        }
        if input.fillers.iter().any(|r| r.contains(&i)) {
            f.background = Color32::from_rgba_unmultiplied(200, 170, 40, 60);
        }
        job.append(&w.text, 0.0, f);
    }
    for t in shown.before_word(input.words.len()) {
        job.append(t, 0.0, deleted.clone());
    }
    debug_assert_eq!(
        job.text.chars().count(),
        view.len_chars() + shown.extra_chars()
    );
    job
}

/// Words in a paragraph before a sentence end may close it. The transcript is laid out in
/// paragraphs (a `\n` instead of the space between two words, the same one character, so
/// positions do not change) because egui lays out and caches each paragraph of a job on
/// its own: a keystroke then lays out its paragraph again, not the whole transcript (an
/// hour's 10 000 words took 50–175 ms a keystroke as one paragraph). A paragraph ends only
/// at a sentence end, so an edit moves at most the paragraph break after it.
const PARAGRAPH_WORDS: usize = 40;

fn ends_sentence(word: &str) -> bool {
    word.trim_end_matches(['"', '\'', ')', '”', '’'])
        .ends_with(['.', '?', '!'])
}

/// The rectangles of cursors at ascending char `indices`, as `Galley::pos_from_cursor`
/// places them (without preferring the next row), in one pass over the rows instead of
/// one pass per cursor (20 000 passes over 1 300 rows for an hour's transcript).
fn cursor_rects(galley: &Galley, indices: impl Iterator<Item = usize>) -> Vec<Rect> {
    let mut out = Vec::new();
    let (mut row_nr, mut start) = (0, egui::text::CharIndex::ZERO);
    for index in indices {
        let index = egui::text::CharIndex::from(index);
        loop {
            let Some(row) = galley.rows.get(row_nr).filter(|_| index >= start) else {
                out.push(galley.pos_from_cursor(CCursor {
                    index,
                    prefer_next_row: false,
                }));
                break;
            };
            if index <= start + row.char_count_excluding_newline() {
                let x = row.x_offset(index - start) + row.pos.x;
                out.push(Rect::from_min_max(
                    egui::pos2(x, row.min_y()),
                    egui::pos2(x, row.max_y()),
                ));
                break;
            }
            start += row.char_count_including_newline();
            row_nr += 1;
        }
    }
    out
}

/// Each word's rectangle in galley coordinates (the first row it is on).
fn word_rects(galley: &Galley, view: &TextView, shown: &ShownText) -> Vec<Rect> {
    let ends = (0..view.word_count()).flat_map(|i| {
        let s = view.span(i);
        [shown.shown_pos(s.start), shown.shown_pos(s.end)]
    });
    let at = cursor_rects(galley, ends);
    at.chunks_exact(2)
        .map(|ab| {
            let (a, b) = (ab[0], ab[1]);
            if (a.min.y - b.min.y).abs() < 1.0 {
                Rect::from_min_max(a.min, egui::pos2(b.max.x.max(a.min.x + 2.0), a.max.y))
            } else {
                Rect::from_min_size(a.min, egui::vec2(8.0, a.height()))
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wrapped transcript of several paragraphs, laid out by egui's fonts.
    fn galley(text: &str, width: f32) -> Arc<Galley> {
        let ctx = egui::Context::default();
        let mut out = None;
        let mut output = ctx.run_pass(egui::RawInput::default(), |ctx| {
            let mut job = LayoutJob::simple(
                text.to_string(),
                egui::FontId::proportional(17.0),
                Color32::WHITE,
                width,
            );
            job.break_on_newline = true;
            out = Some(ctx.fonts_mut(|f| f.layout_job(job)));
        });
        output.textures_delta.clear();
        out.expect("laid out")
    }

    #[test]
    fn cursor_rects_in_one_pass_are_where_egui_puts_each_cursor() {
        let sentence = "So this is what we did. Really, it worked? Yes! ";
        let text: String = (0..3)
            .map(|_| sentence.repeat(3).trim_end().to_string() + "\n")
            .collect::<String>()
            + "the end";
        let g = galley(&text, 180.0);
        assert!(g.rows.len() > 6, "the text wraps: {} rows", g.rows.len());
        let n = text.chars().count();
        let indices: Vec<usize> = (0..=n).collect();
        let fast = cursor_rects(&g, indices.iter().copied());
        for (&i, got) in indices.iter().zip(&fast) {
            let want = g.pos_from_cursor(CCursor::new(i));
            assert_eq!(*got, want, "cursor {i}");
        }
        // Repeated indices (a word's end is the next separator's start) are answered alike.
        let twice = cursor_rects(&g, [5, 5, 40, 40].into_iter());
        assert_eq!(twice[0], twice[1]);
        assert_eq!(twice[2], g.pos_from_cursor(CCursor::new(40)));
    }

    #[test]
    fn paragraphs_end_at_sentence_ends_only() {
        assert!(ends_sentence("did."));
        assert!(ends_sentence("really?\""));
        assert!(ends_sentence("yes!)"));
        assert!(!ends_sentence("Mr"));
        assert!(!ends_sentence("well,"));
    }
}
