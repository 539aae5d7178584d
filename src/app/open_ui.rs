//! Opening things: the Open dialog (a path field: no native file dialog dependency), and
//! the annotate job for a video that has no project yet, with progress and cancel. New
//! projects go to the user's data folder, never next to the source video.

use std::path::{Path, PathBuf};

use super::Document;
use crate::engine::annotate::{annotate, AnnotateError, AnnotateRequest};
use crate::engine::job::{self, JobHandle};
use crate::engine::project::Project;

#[derive(Default)]
pub struct OpenState {
    pub dialog_open: bool,
    path_text: String,
    requested: Option<PathBuf>,
    job: Option<JobHandle<Result<Project, AnnotateError>>>,
}

/// `$XDG_DATA_HOME/retake/projects` (default `~/.local/share/retake/projects`).
pub fn projects_dir() -> PathBuf {
    let base = std::env::var_os("XDG_DATA_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("retake/projects")
}

impl OpenState {
    /// Annotate `video` into `projects_dir()/STEM.retake` (or open that project if it is
    /// already there).
    pub fn start_annotate(&mut self, video: &Path, ctx: &egui::Context) {
        let stem = video
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "video".into());
        self.start_annotate_into(video, projects_dir().join(format!("{stem}.retake")), ctx);
    }

    /// Annotate `video` into the project folder `out`, as a job.
    pub fn start_annotate_into(&mut self, video: &Path, out: PathBuf, ctx: &egui::Context) {
        let req = AnnotateRequest {
            video: video.to_path_buf(),
            transcript: None,
            out,
            language: None,
            replace: false,
        };
        let repaint = ctx.clone();
        self.job = Some(job::spawn(
            move |jc| {
                if let Some(parent) = req.out.parent() {
                    let _ = std::fs::create_dir_all(parent);
                }
                if req.out.join("project.json").is_file() {
                    return Project::open(&req.out).map_err(AnnotateError::from);
                }
                annotate(&req, jc)
            },
            move || repaint.request_repaint(),
        ));
    }

    /// Whether an annotate job is running.
    pub fn is_annotating(&self) -> bool {
        self.job.as_ref().is_some_and(|j| !j.is_finished())
    }

    /// A finished annotate job's project, opened as a document.
    pub fn poll(&mut self, status: &mut String) -> Option<Document> {
        if !self.job.as_ref().is_some_and(|j| j.is_finished()) {
            return None;
        }
        let result = self.job.take()?.join();
        match result {
            Some(Ok(project)) => match Document::open(project) {
                Ok(doc) => Some(doc),
                Err(e) => {
                    *status = e.to_string();
                    None
                }
            },
            Some(Err(e)) => {
                *status = e.to_string();
                None
            }
            None => {
                *status = "annotate stopped unexpectedly".into();
                None
            }
        }
    }

    pub fn progress_ui(&mut self, ui: &mut egui::Ui) {
        let Some(job) = &self.job else { return };
        let p = job.progress();
        ui.add(
            egui::ProgressBar::new(p.fraction)
                .desired_width(240.0)
                .text(format!("annotate: {}", p.stage)),
        );
        if ui.button("Cancel").clicked() {
            job.cancel();
        }
    }

    pub fn dialog_ui(&mut self, ui: &mut egui::Ui) {
        if !self.dialog_open {
            return;
        }
        let mut open = true;
        egui::Window::new("Open")
            .open(&mut open)
            .show(ui.ctx(), |ui| {
                ui.label("A project folder (NAME.retake) or a video file:");
                let edit = ui.text_edit_singleline(&mut self.path_text);
                let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if ui.button("Open").clicked() || enter {
                    self.requested = Some(PathBuf::from(self.path_text.trim()));
                    self.dialog_open = false;
                }
            });
        if !open {
            self.dialog_open = false;
        }
    }

    pub fn take_requested(&mut self) -> Option<PathBuf> {
        self.requested.take()
    }
}
