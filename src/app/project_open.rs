//! Opening things into the editor: a project folder, a video (annotated into a new
//! project as a job), a file dropped onto the window, the recent-projects list; and what a
//! newly opened document resets (viewer, sound, plan, caret).
//!
//! Owns the recent list's file; the open dialog and annotate job are `open_ui`'s.

use std::path::PathBuf;

use super::error::AppError;
use super::plan_state::PlanState;
use super::playback::Transport;
use super::viewer::Viewer;
use super::{media_worker, recent, Document, RetakeApp};
use crate::engine::project::Project;

impl RetakeApp {
    /// Open a project folder, or start annotating a video into a new project.
    pub fn open_path(&mut self, path: &std::path::Path) {
        if path.is_dir() {
            match Project::open(path).and_then(Document::open) {
                Ok(doc) => self.set_document(doc),
                Err(e) => self.report(AppError::project(e)),
            }
        } else {
            self.open.start_annotate(path, &self.ctx);
        }
    }

    /// Annotate `video` into the project folder `out` as a job (the progress bar shows
    /// it; the project opens when it finishes), instead of the user's projects folder.
    pub fn annotate_into(&mut self, video: &std::path::Path, out: std::path::PathBuf) {
        self.open.start_annotate_into(video, out, &self.ctx);
    }

    /// Whether an annotate job is running.
    pub fn annotating(&self) -> bool {
        self.open.is_annotating()
    }

    /// Keep the recent-projects list in `path` (loaded now, written after every open).
    pub fn keep_recent_in(&mut self, path: PathBuf) {
        let (list, problem) = recent::Recent::load(&path);
        self.recent = list;
        if let Some(problem) = problem {
            self.status = problem;
        }
        self.recent_file = Some(path);
    }

    /// `dir` becomes the most recent project (and is written down when the list is kept).
    fn remember_recent(&mut self, dir: &std::path::Path) {
        let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
        self.recent.push(dir);
        if let Some(path) = &self.recent_file {
            if let Err(e) = self.recent.save(path) {
                self.status = format!("{}: cannot save the recent projects: {e}", path.display());
            }
        }
    }

    pub fn set_document(&mut self, doc: Document) {
        // Its revisions count from 0 again: nothing drawn for the last one may be reused.
        self.tracks_cache.replace(None);
        let source = doc.project.source_path().to_path_buf();
        let dir = doc.project.dir().to_path_buf();
        self.status = if doc.recovered {
            "Recovered unsaved edits from the last session.".into()
        } else {
            format!("Opened {}", dir.display())
        };
        self.remember_recent(&dir);
        self.viewer = Viewer::for_document(&doc, &self.ctx, self.gpu.clone());
        self.waveform_job = Some(media_worker::spawn_waveform(
            source.clone(),
            self.ctx.clone(),
        ));
        self.waveform = None;
        self.sound.reset();
        self.sound.source_job = doc.project.meta.media.audio.as_ref().map(|a| {
            media_worker::spawn_source_audio(
                doc.project.clone(),
                a.sample_rate,
                a.channels.max(1),
                self.ctx.clone(),
            )
        });
        self.transport = Transport {
            time_s: 0.0,
            rate: 0.0,
        };
        self.planning = PlanState::for_project(&doc.project, self.ctx.clone());
        self.fillers = None;
        self.editor = Default::default();
        self.editor.after_change(doc.words(), None);
        self.doc = Some(doc);
    }

    /// Open what was dropped onto the window (the first file or folder).
    pub(super) fn open_dropped(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input(|i| i.raw.dropped_files.first().map(|f| f.path().to_path_buf()));
        if let Some(path) = dropped.filter(|p| !p.as_os_str().is_empty()) {
            match super::check_openable(&path) {
                Ok(()) => self.open_path(&path),
                Err(e) => self.report(e),
            }
        }
    }
}
