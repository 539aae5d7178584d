//! Opening things: the Open dialog — the system's file chooser (`rfd`: the XDG desktop
//! portal, or zenity where no portal runs), run as a job so the window keeps drawing, with a
//! path field as the fallback — and the annotate job for a video that has no project yet,
//! with progress and cancel. New projects go to the user's data folder, never next to the
//! source video.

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
    /// The system file chooser, while it is open.
    chooser: Option<JobHandle<Option<PathBuf>>>,
}

/// What the system file chooser picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    Video,
    Project,
}

/// Video containers the chooser offers (FFmpeg opens more; the path field takes any).
const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mov", "m4v", "mkv", "webm", "mpg", "mpeg", "avi"];

/// The system file chooser, on a job thread (it blocks until the user picks or cancels).
fn choose(pick: Pick, repaint: egui::Context) -> JobHandle<Option<PathBuf>> {
    job::spawn(
        move |_| {
            let dialog = rfd::FileDialog::new().set_title(match pick {
                Pick::Video => "Open a video",
                Pick::Project => "Open a retake project folder",
            });
            let chosen = match pick {
                Pick::Video => dialog.add_filter("video", VIDEO_EXTENSIONS).pick_file(),
                Pick::Project => dialog.pick_folder(),
            };
            repaint.request_repaint();
            chosen
        },
        || {},
    )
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

    /// Open the system file chooser for `pick` (the Open dialog's buttons).
    pub fn choose(&mut self, pick: Pick, ctx: &egui::Context) {
        if self.chooser.is_none() {
            self.chooser = Some(choose(pick, ctx.clone()));
        }
    }

    pub fn dialog_ui(&mut self, ui: &mut egui::Ui) {
        if let Some(chosen) = job::take_finished(&mut self.chooser) {
            if let Some(path) = chosen.flatten() {
                self.requested = Some(path);
                self.dialog_open = false;
            }
        }
        if !self.dialog_open {
            return;
        }
        let mut open = true;
        let mut pick = None;
        egui::Window::new("Open")
            .open(&mut open)
            .show(ui.ctx(), |ui| {
                ui.add_enabled_ui(self.chooser.is_none(), |ui| {
                    ui.horizontal(|ui| {
                        if ui.button("Choose a video…").clicked() {
                            pick = Some(Pick::Video);
                        }
                        if ui.button("Choose a project folder…").clicked() {
                            pick = Some(Pick::Project);
                        }
                    });
                });
                if self.chooser.is_some() {
                    ui.weak("the file chooser is open…");
                }
                ui.label("or type the path of a project folder (NAME.retake) or a video file:");
                let edit = ui.text_edit_singleline(&mut self.path_text);
                let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if ui.button("Open").clicked() || enter {
                    self.requested = Some(PathBuf::from(self.path_text.trim()));
                    self.dialog_open = false;
                }
            });
        if let Some(p) = pick {
            self.choose(p, ui.ctx());
        }
        if !open {
            self.dialog_open = false;
        }
    }

    pub fn take_requested(&mut self) -> Option<PathBuf> {
        self.requested.take()
    }
}
