//! Commands performed: from a shortcut, a menu, the palette or a test, each
//! [`Command`] does one thing here. Shortcuts are matched from the keymap — the
//! transcript's bindings while the caret is in it (plain keys type there), the others
//! elsewhere.
//!
//! Owns no state; edits go through the document, playback through the transport.

use super::error::AppError;
use super::text_editor::TextEditor;
use super::{Command, RetakeApp};

impl RetakeApp {
    pub(super) fn handle_shortcuts(&mut self, ui: &mut egui::Ui) {
        let in_text = TextEditor::has_focus(ui.ctx());
        // Another text field (the export dialog's consent) takes plain keys too.
        let typing = ui.ctx().egui_wants_keyboard_input();
        let shortcut = |app: &Self, c: Command| {
            if in_text {
                app.keymap.text_shortcut(c)
            } else {
                app.keymap.shortcut(c)
            }
        };
        // egui matches shortcuts ignoring extra Shift/Alt, so try the ones with more modifiers
        // first: Shift+→ must not be taken by →.
        let mut ordered: Vec<Command> = Command::ALL.to_vec();
        ordered.sort_by_key(|c| {
            std::cmp::Reverse(shortcut(self, *c).map_or(0, |s| {
                let m = s.modifiers;
                u8::from(m.shift) + u8::from(m.alt) + u8::from(m.command || m.ctrl)
            }))
        });
        for c in ordered {
            let Some(s) = shortcut(self, c) else {
                continue;
            };
            if typing && s.modifiers.is_none() {
                continue;
            }
            if ui.ctx().input_mut(|i| i.consume_shortcut(&s)) {
                self.execute(c);
            }
        }
        if !typing
            && ui
                .ctx()
                .input_mut(|i| i.consume_key(egui::Modifiers::NONE, egui::Key::Backspace))
        {
            self.execute(Command::DeleteSelection);
        }
    }

    /// Perform a command (from a shortcut, a menu, the palette or a test).
    /// Whether a toggle command is on (its menu item is shown selected).
    pub fn command_checked(&self, c: Command) -> bool {
        c == Command::ShowDeletions && self.editor.show_deletions
    }

    pub fn execute(&mut self, c: Command) {
        if let Err(e) = self.try_execute(c) {
            self.report(e);
        }
    }

    fn try_execute(&mut self, c: Command) -> Result<(), AppError> {
        let frame = 1.0 / self.fps();
        match c {
            Command::Open => self.open.dialog_open = true,
            Command::Save => self.doc_mut("save")?.save().map_err(AppError::project)?,
            Command::Export => {
                let d = self.doc.as_ref().ok_or(AppError::NoProject("export it"))?;
                self.export.show_for(d);
            }
            Command::Verify => self.verify.open = true,
            Command::TrainRenderer => {
                let d = self
                    .doc
                    .as_ref()
                    .ok_or(AppError::NoProject("train its renderer"))?;
                let dir = d.project.dir().to_path_buf();
                self.train
                    .start(dir, self.ctx.clone())
                    .map_err(AppError::Job)?;
                self.status = "training the neural renderer (cpu-small, 15 min)…".into();
            }
            Command::Undo | Command::Redo => {
                let doc = self.doc_mut("undo")?;
                let first = if c == Command::Undo {
                    doc.undo()?
                } else {
                    doc.redo()?
                };
                self.after_edit(None);
                if let Some(w) = first {
                    self.editor.select_words(w..w);
                }
            }
            Command::DeleteSelection => {
                let sel = self.editor.selected_words();
                self.doc_mut("edit it")?.delete(sel.clone())?;
                self.after_edit(None);
                self.editor.select_words(sel.start..sel.start);
            }
            Command::CutSelection => {
                let sel = self.editor.selected_words();
                self.cut_words(sel)?;
            }
            Command::PasteMove => {
                let at = self.editor.selected_words().start;
                self.paste_cut(at)?;
            }
            Command::RemoveAllFillers => self.remove_fillers()?,
            Command::PlayPause => {
                self.transport.rate = if self.transport.rate == 0.0 { 1.0 } else { 0.0 };
            }
            Command::ShuttleBack => {
                self.transport.rate = if self.transport.rate < 0.0 {
                    self.transport.rate * 2.0
                } else {
                    -1.0
                };
            }
            Command::ShuttleStop => self.transport.rate = 0.0,
            Command::ShuttleForward => {
                self.transport.rate = if self.transport.rate > 0.0 {
                    (self.transport.rate * 2.0).min(8.0)
                } else {
                    1.0
                };
            }
            Command::FrameBack => self.seek(self.transport.time_s - frame),
            Command::FrameForward => self.seek(self.transport.time_s + frame),
            Command::GoToStart => self.seek(0.0),
            Command::GoToEnd => self.seek(self.duration_s()),
            Command::SelectPrevWord | Command::SelectNextWord => {
                let n = self.doc.as_ref().map_or(0, |d| d.words().len());
                let sel = self.editor.selected_words();
                let sel = if c == Command::SelectPrevWord {
                    sel.start.saturating_sub(1)..sel.end.max(sel.start)
                } else {
                    sel.start..(sel.end + 1).min(n)
                };
                self.editor.select_words(sel);
            }
            Command::ShowDeletions => self.editor.show_deletions ^= true,
            Command::ZoomIn => self.tracks_zoom = (self.tracks_zoom * 1.5).min(50.0),
            Command::ZoomOut => self.tracks_zoom = (self.tracks_zoom / 1.5).max(1.0),
            Command::Palette => self.palette_open = !self.palette_open,
        }
        Ok(())
    }

    fn doc_mut(&mut self, what: &'static str) -> Result<&mut super::Document, AppError> {
        self.doc.as_mut().ok_or(AppError::NoProject(what))
    }

    fn remove_fillers(&mut self) -> Result<(), AppError> {
        let Some(doc) = self.doc.as_mut() else {
            return Ok(());
        };
        let fillers = crate::transcript::detect_fillers(doc.words());
        // Delete from the end so earlier ranges stay valid.
        for f in fillers.iter().rev() {
            doc.delete(f.delete.clone())?;
        }
        self.status = format!("Removed {} fillers", fillers.len());
        self.after_edit(None);
        Ok(())
    }
}
