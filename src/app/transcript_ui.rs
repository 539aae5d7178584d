//! The transcript panel: the text editor over the edited words, what its actions do to the
//! document (each one an undoable step), the "edited" notice and the filler suggestions.
//!
//! Owns the glue between `text_editor` (caret and keys) and `Document` (the edit).

use std::ops::Range;

use super::error::AppError;
use super::text_editor::{CutWords, DeletedWords, EditorAction, EditorInput, TextEditor};
use super::{Command, RetakeApp};
use crate::engine::project::WordFacts;
use crate::timeline::Word;
use crate::transcript::deletions::deleted_runs;
use crate::transcript::word_edit::Origin;
use crate::transcript::{detect_fillers, Landing};

pub fn transcript_ui(app: &mut RetakeApp, ui: &mut egui::Ui) {
    let Some(doc) = app.doc.as_ref() else { return };
    let revision = doc.revision();
    if app.fillers.as_ref().is_none_or(|(r, _)| *r != revision) {
        app.fillers = Some((revision, detect_fillers(doc.words())));
    }
    let fillers = app
        .fillers
        .as_ref()
        .map(|(_, f)| f.clone())
        .unwrap_or_default();
    let filler_ranges: Vec<Range<usize>> = fillers.iter().map(|f| f.delete.clone()).collect();
    ui.horizontal(|ui| {
        ui.heading("Transcript");
        if TextEditor::has_focus(ui.ctx()) {
            ui.weak("typing · Esc leaves the text · Ctrl+Space plays");
        } else {
            ui.weak("click into the text to edit it");
        }
    });
    let origins = doc.origins();
    let facts = word_facts_of(&doc.project.transcript);
    let deleted: &[DeletedWords] = if app.editor.show_deletions {
        if app.deletions.as_ref().is_none_or(|(r, _)| *r != revision) {
            app.deletions = Some((revision, deleted_text(&origins, doc.original_words())));
        }
        app.deletions.as_ref().map_or(&[], |(_, d)| d.as_slice())
    } else {
        &[]
    };
    let input = EditorInput {
        words: doc.words(),
        origins: &origins,
        facts: &facts,
        fillers: &filler_ranges,
        playing: app.playing_word(),
        revision,
        deleted,
    };
    let mut actions = Vec::new();
    egui::ScrollArea::vertical()
        .max_height(ui.available_height() - 120.0)
        .auto_shrink([false, true])
        .show(ui, |ui| {
            actions = app.editor.show(ui, &input);
        });
    for a in actions {
        if let Err(e) = app.apply_editor_action(ui.ctx(), a) {
            app.report(e);
        }
    }
    ui.separator();
    if app.doc.as_ref().is_some_and(super::Document::is_edited) {
        ui.colored_label(
            super::text_editor::NEW_WORD,
            "Edited. The viewer plays the edited output, with the lower face re-rendered \
             (transfer) in edited regions; Export (Ctrl+E) renders it with the watermark.",
        );
    }
    ui.horizontal(|ui| {
        ui.label(format!("{} filler suggestions", fillers.len()));
        if !fillers.is_empty() && ui.button("Remove all fillers").clicked() {
            app.execute(Command::RemoveAllFillers);
        }
    });
    for f in fillers.iter().take(4) {
        ui.weak(format!("“{}” — {}", f.text, f.detail));
    }
}

/// Per original word, what the editor marks: the draft transcript's facts (Whisper's
/// confidence, fillers), else — a transcript the user gave — the aligner's verdict: a word it
/// could not place acoustically (timed by the fallback, or not at all) is low-confidence.
fn word_facts_of(t: &crate::engine::project::TranscriptDoc) -> Vec<WordFacts> {
    if !t.word_facts.is_empty() {
        return t.word_facts.clone();
    }
    match &t.alignment {
        Some(a) if a.words.len() == t.words.len() => a
            .words
            .iter()
            .map(|w| WordFacts {
                confidence: if w.aligned {
                    1.0
                } else {
                    w.confidence.unwrap_or(0.0)
                },
                filler: false,
            })
            .collect(),
        _ => Vec::new(),
    }
}

impl RetakeApp {
    fn apply_editor_action(
        &mut self,
        ctx: &egui::Context,
        a: EditorAction,
    ) -> Result<(), AppError> {
        match a {
            EditorAction::Splice(splice, label) => {
                let doc = self.doc.as_mut().ok_or(AppError::NoProject("edit it"))?;
                let changed = doc.splice(&splice, label)?;
                let rev = doc.revision();
                self.after_edit(Some(splice.landing));
                if changed && !splice.tokens.is_empty() {
                    // The viewer follows the word being typed once its plan arrives.
                    if let Some(w) = self.editor.caret_word() {
                        self.planning.follow = Some((rev, w));
                    }
                }
            }
            EditorAction::Cut(words) => self.cut_words(words)?,
            EditorAction::PasteMove(at) => self.paste_cut(at)?,
            EditorAction::Copy(text) => {
                if !text.is_empty() {
                    ctx.copy_text(text);
                }
            }
            EditorAction::Seek(w) => self.seek_word(w),
            EditorAction::Restore { before, original } => {
                let doc = self.doc.as_mut().ok_or(AppError::NoProject("edit it"))?;
                let count = original.len();
                let words = original.map(Origin::Spoken).collect();
                let before = before.min(doc.words().len());
                doc.replace_origins(before..before, words, "Restore")?;
                self.after_edit(Some(Landing::Gap(before + count)));
            }
            EditorAction::Leave => ctx.memory_mut(|m| m.surrender_focus(TextEditor::id())),
        }
        Ok(())
    }

    /// The document changed: the editor re-reads the words (caret at `landing`).
    pub(super) fn after_edit(&mut self, landing: Option<Landing>) {
        if let Some(doc) = &self.doc {
            self.editor.after_change(doc.words(), landing);
        }
    }

    /// Cut edited words `range`: their text goes on the clipboard, the words wait for a
    /// paste (a move) and leave the text — one undo step.
    pub(super) fn cut_words(&mut self, range: Range<usize>) -> Result<(), AppError> {
        let doc = self.doc.as_mut().ok_or(AppError::NoProject("edit it"))?;
        let n = doc.words().len();
        let range = range.start.min(n)..range.end.min(n);
        if range.is_empty() {
            return Ok(());
        }
        let origins = doc.origins()[range.clone()].to_vec();
        let text = doc.words()[range.clone()]
            .iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" ");
        doc.replace_origins(range.clone(), Vec::new(), "Cut")?;
        self.ctx.copy_text(text.clone());
        self.editor.cut = Some(CutWords { text, origins });
        self.after_edit(Some(Landing::In {
            word: range.start,
            offset: 0,
        }));
        Ok(())
    }

    /// Paste the cut words before edited word `at` (a move of spoken words, one step).
    /// Spoken words already back in the text (undo, an earlier paste) come as new words.
    pub(super) fn paste_cut(&mut self, at: usize) -> Result<(), AppError> {
        let Some(cut) = self.editor.cut.clone() else {
            return Ok(());
        };
        let doc = self.doc.as_mut().ok_or(AppError::NoProject("edit it"))?;
        let used: std::collections::HashSet<usize> = doc
            .origins()
            .iter()
            .filter_map(|o| match o {
                Origin::Spoken(k) => Some(*k),
                Origin::New(_) => None,
            })
            .collect();
        let original = doc.original_words().to_vec();
        let words: Vec<Origin> = cut
            .origins
            .iter()
            .map(|o| match o {
                Origin::Spoken(k) if used.contains(k) => {
                    Origin::New(crate::timeline::Word::untimed(original[*k].text.clone()))
                }
                o => o.clone(),
            })
            .collect();
        let count = words.len();
        let at = at.min(doc.words().len());
        doc.replace_origins(at..at, words, "Paste")?;
        self.after_edit(Some(Landing::Gap(at + count)));
        Ok(())
    }
}

/// The deleted spoken words of the edit, as the text editor shows them.
fn deleted_text(origins: &[Origin], original: &[Word]) -> Vec<DeletedWords> {
    deleted_runs(origins, original.len())
        .into_iter()
        .map(|r| {
            let words: Vec<&str> = original
                .get(r.original.clone())
                .unwrap_or_default()
                .iter()
                .map(|w| w.text.as_str())
                .collect();
            DeletedWords {
                before: r.before,
                original: r.original,
                text: words.join(" "),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::align::{AlignedWord, Alignment, Timing};
    use crate::engine::project::{TranscriptDoc, TranscriptOrigin, FORMAT_VERSION};

    fn word(text: &str, aligned: bool, confidence: f32) -> AlignedWord {
        AlignedWord {
            text: text.into(),
            start: Some(0.0),
            end: Some(0.5),
            confidence: Some(confidence),
            pronunciation: None,
            aligned,
            timing: Some(if aligned {
                Timing::Aligned
            } else {
                Timing::Fallback
            }),
        }
    }

    #[test]
    fn a_word_the_aligner_could_not_place_is_marked_low_confidence() {
        let mut t = TranscriptDoc {
            format_version: FORMAT_VERSION,
            origin: TranscriptOrigin::None,
            text: "hello world".into(),
            words: crate::transcript::words_from_text("hello world"),
            alignment: Some(Alignment {
                words: vec![word("hello", true, 0.3), word("world", false, 0.05)],
                phones: Vec::new(),
                unaligned_words: vec![1],
            }),
            language: None,
            word_facts: Vec::new(),
        };
        let facts = word_facts_of(&t);
        assert_eq!(facts.len(), 2);
        assert!(facts[0].confidence >= 0.5, "aligned: not underlined");
        assert!(facts[1].confidence < 0.5, "fallback: underlined");
        // A draft transcript's own facts win.
        t.word_facts = vec![
            WordFacts {
                confidence: 0.2,
                filler: false,
            };
            2
        ];
        assert_eq!(word_facts_of(&t)[0].confidence, 0.2);
    }
}
