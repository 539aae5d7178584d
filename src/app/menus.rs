//! The window's chrome: menus (generated from [`Command::ALL`], grouped by
//! [`Command::menu`]), the command palette, the empty window with recent projects, and
//! the unsaved-edits guard when the window closes.
//!
//! Owns no state of its own beyond what `RetakeApp` keeps for these dialogs.

use std::path::PathBuf;

use super::{keymap, recent, Command, Document, RetakeApp};

impl RetakeApp {
    pub(super) fn menu_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            for title in Command::MENUS {
                ui.menu_button(title, |ui| {
                    for c in Command::ALL.into_iter().filter(|c| c.menu() == title) {
                        let shortcut = self
                            .keymap
                            .shortcut(c)
                            .map(|s| ui.ctx().format_shortcut(&s))
                            .unwrap_or_default();
                        if ui
                            .add(
                                egui::Button::new(c.label())
                                    .shortcut_text(shortcut)
                                    .selected(self.command_checked(c)),
                            )
                            .on_hover_text(c.doc())
                            .clicked()
                        {
                            self.execute(c);
                            ui.close();
                        }
                        if c == Command::Open {
                            let mut chosen = None;
                            ui.menu_button("Open recent", |ui| {
                                chosen = self.recent_buttons(ui);
                            });
                            if let Some(p) = chosen {
                                self.open_path(&p);
                                ui.close();
                            }
                        }
                    }
                });
            }
            if let Some(doc) = &self.doc {
                let name = doc
                    .project
                    .dir()
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                ui.separator();
                ui.label(if doc.is_dirty() {
                    format!("{name} •")
                } else {
                    name
                });
            }
        });
        self.open.dialog_ui(ui);
        if let Some(path) = self.open.take_requested() {
            self.open_path(&path);
        }
    }

    /// Buttons for the recent projects; the one clicked.
    fn recent_buttons(&self, ui: &mut egui::Ui) -> Option<PathBuf> {
        let mut chosen = None;
        if self.recent.projects.is_empty() {
            ui.weak("No recent projects");
        }
        for p in &self.recent.projects {
            let name = p.display().to_string();
            if recent::exists(p) {
                if ui.button(&name).clicked() {
                    chosen = Some(p.clone());
                }
            } else {
                ui.add_enabled(false, egui::Button::new(format!("{name} (missing)")));
            }
        }
        chosen
    }

    pub(super) fn empty_ui(&mut self, ui: &mut egui::Ui) {
        ui.vertical_centered(|ui| {
            ui.add_space(ui.available_height() / 3.0);
            ui.heading("retake");
            ui.label("Edit the transcript; the video follows.");
            if ui.button("Open…").clicked() {
                self.execute(Command::Open);
            }
            ui.add_space(12.0);
            ui.label("Recent projects");
            if let Some(p) = self.recent_buttons(ui) {
                self.open_path(&p);
            }
        });
    }

    pub(super) fn palette_ui(&mut self, ui: &mut egui::Ui) {
        let mut chosen = None;
        let mut open = self.palette_open;
        egui::Window::new("Commands")
            .open(&mut open)
            .show(ui.ctx(), |ui| {
                egui::Grid::new("palette").striped(true).show(ui, |ui| {
                    for c in Command::ALL {
                        if ui.button(c.label()).on_hover_text(c.doc()).clicked() {
                            chosen = Some(c);
                        }
                        ui.label(
                            self.keymap
                                .shortcut(c)
                                .map(|s| ui.ctx().format_shortcut(&s))
                                .unwrap_or_default(),
                        );
                        ui.label(c.doc());
                        ui.weak(keymap::command_id(c));
                        ui.end_row();
                    }
                });
            });
        self.palette_open = open && chosen.is_none();
        if let Some(c) = chosen {
            self.execute(c);
        }
    }

    /// Closing with unsaved edits asks first: save, discard, or keep editing.
    pub(super) fn close_guard_ui(&mut self, ui: &mut egui::Ui) {
        let dirty = self.doc.as_ref().is_some_and(Document::is_dirty);
        if ui.ctx().input(|i| i.viewport().close_requested()) && dirty && !self.closing {
            ui.ctx()
                .send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.confirm_close = true;
        }
        if !self.confirm_close {
            return;
        }
        egui::Window::new("Unsaved edits")
            .collapsible(false)
            .resizable(false)
            .show(ui.ctx(), |ui| {
                ui.label("The transcript has edits that are not saved.");
                ui.horizontal(|ui| {
                    if ui.button("Save and close").clicked() {
                        self.execute(Command::Save);
                        if !self.doc.as_ref().is_some_and(Document::is_dirty) {
                            self.close_now(ui);
                        }
                    }
                    if ui.button("Close without saving").clicked() {
                        if let Some(doc) = &self.doc {
                            if let Err(e) = doc.project.discard_autosave() {
                                self.status = e.to_string();
                            }
                        }
                        self.close_now(ui);
                    }
                    if ui.button("Keep editing").clicked() {
                        self.confirm_close = false;
                    }
                });
            });
    }

    fn close_now(&mut self, ui: &egui::Ui) {
        self.closing = true;
        self.confirm_close = false;
        ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
    }
}
