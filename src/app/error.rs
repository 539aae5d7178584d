//! The editor's errors as one type, and the one place they are shown: the notification
//! list behind the status line (newest first, each with when it happened).
//!
//! Owns error wording for the window; the engine's errors keep their own (they name the
//! file and what was expected) and are carried as their message.

use std::path::PathBuf;
use std::time::Instant;

use crate::engine::blend::PlanError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AppError {
    #[error("cannot start the editor window: {0}")]
    Window(String),
    #[error("{}: {problem}", path.display())]
    Open { path: PathBuf, problem: String },
    #[error("{}: the face model cannot be read ({problem}); previews and exports of edits need it — re-run `retake annotate` or restore the folder", dir.display())]
    Face { dir: PathBuf, problem: String },
    #[error("plan: {0}")]
    Plan(String),
    #[error("edit: {0}")]
    Edit(#[from] crate::transcript::EditError),
    #[error("{0}")]
    Project(String),
    #[error("{what}: {problem}")]
    Media { what: &'static str, problem: String },
    #[error("the {0} job stopped unexpectedly")]
    JobStopped(&'static str),
    #[error("cancelled")]
    Cancelled,
    #[error("open a project to {0}")]
    NoProject(&'static str),
    #[error("{0}")]
    Job(String),
}

impl AppError {
    pub fn plan(e: PlanError) -> Self {
        match e {
            PlanError::Cancelled => AppError::Cancelled,
            e => AppError::Plan(e.to_string()),
        }
    }

    pub fn project(e: crate::engine::project::ProjectError) -> Self {
        AppError::Project(e.to_string())
    }
}

/// Errors shown to the user, newest last.
#[derive(Debug, Default)]
pub struct Notifications {
    pub list: Vec<(Instant, AppError)>,
    /// Whether the list window is open.
    pub open: bool,
}

/// Notifications kept (older ones are dropped).
const KEEP: usize = 50;

impl Notifications {
    pub fn report(&mut self, e: AppError) {
        if e == AppError::Cancelled {
            return;
        }
        self.list.push((Instant::now(), e));
        if self.list.len() > KEEP {
            self.list.remove(0);
        }
    }

    pub fn latest(&self) -> Option<&AppError> {
        self.list.last().map(|(_, e)| e)
    }

    /// The count button in the status line and, when open, the list.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        if self.list.is_empty() {
            return;
        }
        let label = format!("Problems ({})", self.list.len());
        if ui
            .button(label)
            .on_hover_text("What went wrong, newest first")
            .clicked()
        {
            self.open = !self.open;
        }
        let mut open = self.open;
        let mut clear = false;
        egui::Window::new("Problems")
            .open(&mut open)
            .show(ui.ctx(), |ui| {
                for (at, e) in self.list.iter().rev() {
                    ui.label(format!("{:>4.0} s ago  {e}", at.elapsed().as_secs_f64()));
                }
                clear = ui.button("Clear").clicked();
            });
        self.open = open && !clear;
        if clear {
            self.list.clear();
        }
    }
}
