//! "Train neural renderer": `engine::train::train` (the same function as `retake train`) as a
//! cancellable job with progress in the status bar. When it finishes, the preview worker is
//! restarted so neural frames replace the preview frames, and the export dialog offers the
//! neural renderer.

use std::path::PathBuf;

use crate::engine::job::JobHandle;
use crate::engine::train::{train, TrainOptions, TrainSummary};

#[derive(Default)]
pub struct TrainJob {
    job: Option<JobHandle<Result<TrainSummary, String>>>,
}

impl TrainJob {
    pub fn is_running(&self) -> bool {
        self.job.is_some()
    }

    /// Start training the project at `dir` with the `cpu-small` preset (15 minutes).
    pub fn start(&mut self, dir: PathBuf, repaint: egui::Context) -> Result<(), String> {
        if self.job.is_some() {
            return Err("a renderer is already being trained".into());
        }
        self.job = Some(crate::engine::job::spawn(
            move |ctx| train(&dir, &TrainOptions::default(), ctx).map_err(|e| e.to_string()),
            move || repaint.request_repaint(),
        ));
        Ok(())
    }

    /// A finished job's status line, and whether a model was installed.
    pub fn poll(&mut self) -> Option<(String, bool)> {
        if !self.job.as_ref().is_some_and(JobHandle::is_finished) {
            return None;
        }
        let job = self.job.take()?;
        Some(match job.join() {
            Some(Ok(s)) => (
                format!(
                    "neural renderer trained ({} steps, {} parameters, {:.0} s) — previews and exports now use it",
                    s.steps, s.parameters, s.seconds
                ),
                true,
            ),
            Some(Err(e)) => (format!("training: {e}"), false),
            None => ("training stopped unexpectedly".into(), false),
        })
    }

    pub fn progress_ui(&mut self, ui: &mut egui::Ui) {
        let Some(job) = &self.job else { return };
        let p = job.progress();
        ui.add(
            egui::ProgressBar::new(p.fraction)
                .desired_width(240.0)
                .text(format!("train: {}", p.stage)),
        );
        if ui.button("Cancel training").clicked() {
            job.cancel();
        }
    }
}
