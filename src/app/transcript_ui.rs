//! The transcript panel: the edited words as a flowing text. Click a word to select it and
//! seek to it, Shift+click to extend; the word under the playhead is highlighted; new words
//! (not yet spoken) are shown in italics; fillers are listed as suggestions.

use super::{Command, RetakeApp};
use crate::transcript::detect_fillers;

pub fn transcript_ui(app: &mut RetakeApp, ui: &mut egui::Ui) {
    let Some(doc) = app.doc.as_ref() else { return };
    let words = doc.words().to_vec();
    let edited = doc.words().len() != doc.original_words().len()
        || doc
            .words()
            .iter()
            .zip(doc.original_words())
            .any(|(a, b)| a != b);
    let t = app.transport.time_s;
    // Playing-word times: in the edited output when there is a plan of the edit.
    let out_times: Option<Vec<[f64; 2]>> = app.edit_plan().map(|p| p.word_times.clone());
    ui.heading("Transcript");
    ui.horizontal(|ui| {
        ui.label("Insert before selection:");
        let edit = ui.add(egui::TextEdit::singleline(&mut app.insert_text).hint_text("new words"));
        let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if enter && !app.insert_text.trim().is_empty() {
            let text = std::mem::take(&mut app.insert_text);
            let at = app.selection.start;
            match app.insert_words(at, &text) {
                Ok(n) => app.selection = at + n..at + n,
                Err(e) => app.status = e,
            }
        }
    });
    let mut clicked: Option<(usize, bool)> = None;
    egui::ScrollArea::vertical()
        .max_height(ui.available_height() - 140.0)
        .show(ui, |ui| {
            ui.horizontal_wrapped(|ui| {
                ui.spacing_mut().item_spacing.x = 4.0;
                for (i, w) in words.iter().enumerate() {
                    let playing = match out_times.as_ref().and_then(|o| o.get(i)) {
                        Some(o) => o[0] <= t && t < o[1],
                        None => {
                            matches!((w.start, w.end), (Some(s), Some(e)) if s.0 <= t && t < e.0)
                        }
                    };
                    let mut text = egui::RichText::new(&w.text);
                    if !w.is_timed() {
                        text = text.italics().color(egui::Color32::from_rgb(230, 160, 60));
                    }
                    if playing {
                        text = text.underline().strong();
                    }
                    let selected = app.selection.contains(&i);
                    let r = ui.selectable_label(selected, text);
                    if r.clicked() {
                        clicked = Some((i, ui.input(|inp| inp.modifiers.shift)));
                    }
                }
            });
        });
    if let Some((i, shift)) = clicked {
        if shift && !app.selection.is_empty() {
            app.selection = app.selection.start.min(i)..app.selection.end.max(i + 1);
        } else {
            app.selection = i..i + 1;
            app.seek_word(i);
        }
    }
    ui.separator();
    if edited {
        ui.colored_label(
            egui::Color32::from_rgb(230, 160, 60),
            "Edited. The viewer plays the edited output, with the lower face re-rendered \
             (transfer) in edited regions; Export (Ctrl+E) renders it with the watermark.",
        );
    }
    let revision = app.doc.as_ref().map_or(0, |d| d.revision());
    if app.fillers.as_ref().is_none_or(|(r, _)| *r != revision) {
        app.fillers = Some((revision, detect_fillers(&words)));
    }
    let fillers = app
        .fillers
        .as_ref()
        .map(|(_, f)| f.clone())
        .unwrap_or_default();
    ui.horizontal(|ui| {
        ui.label(format!("{} filler suggestions", fillers.len()));
        if !fillers.is_empty() && ui.button("Remove all fillers").clicked() {
            app.execute(Command::RemoveAllFillers);
        }
    });
    for f in fillers.iter().take(6) {
        ui.weak(format!("“{}” — {}", f.text, f.detail));
    }
}
