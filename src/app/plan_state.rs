//! The plan of the open document's edit: the kept planner (source audio decoded once, its
//! searcher's piece cache shared by every plan), the background plan job of the newest
//! revision, and the finished plan. The edit goes to the planner as the document's
//! transaction — never as text.
//!
//! Owns only planning state; the viewer and the audio read the finished plan.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::debounce::Debounce;
use super::document::Document;
use super::error::AppError;
use super::RetakeApp;
use crate::engine::blend::{FrameParams, PlanOptions, Planner, ProjectFaceParams};
use crate::engine::job::JobHandle;
use crate::engine::project::Project;
use crate::timeline::plan::Plan;

/// Changes closer together than this are one burst: planned once it pauses.
const PLAN_DEBOUNCE: Duration = Duration::from_millis(50);
/// A plan of an older revision that has run for less than this is left to finish (its
/// plan is shown, then the newest revision is planned) rather than cancelled: a keystroke
/// plan of a long video takes a large part of the gap between keystrokes, so cancelling
/// every plan a new letter overtakes would show nothing until the typing stops. One that
/// has run longer (a large paste's search) is cancelled for the newer revision.
const PLAN_FINISH_WITHIN: Duration = Duration::from_millis(400);

/// Whether a plan job of an older revision, running for `running`, gives way (is
/// cancelled) to the newest revision; otherwise the newest waits for it to finish.
fn supersedes(running: Duration) -> bool {
    running >= PLAN_FINISH_WITHIN
}

pub struct PlanState {
    /// The synthesis plan of the current edit, computed in a job after each change.
    pub plan: Option<Plan>,
    job: Option<JobHandle<Result<Plan, AppError>>>,
    /// When the running plan job started.
    job_started: Instant,
    /// Revision the plan (or the running plan job) is for.
    revision: Option<u64>,
    /// Revision the finished plan is for.
    pub done_for: Option<u64>,
    planner: Option<Arc<Planner<'static>>>,
    /// The planner being built (a job: a newly opened document drops, so cancels, it).
    planner_job: Option<JobHandle<Result<Planner<'static>, AppError>>>,
    debounce: Debounce,
    /// Words just typed (revision, word): the playhead goes to them when the plan of that
    /// revision arrives, so the viewer previews the new words.
    pub follow: Option<(u64, usize)>,
    /// Plans started and finished (each one a search of the new words).
    pub plans_started: u64,
    pub plans_finished: u64,
}

impl Default for PlanState {
    fn default() -> Self {
        Self {
            plan: None,
            job: None,
            job_started: Instant::now(),
            revision: None,
            done_for: None,
            planner: None,
            planner_job: None,
            debounce: Debounce::new(PLAN_DEBOUNCE, Instant::now()),
            follow: None,
            plans_started: 0,
            plans_finished: 0,
        }
    }
}

impl PlanState {
    /// Fresh state for `project`, its planner built in the background.
    pub fn for_project(project: &Project, repaint: egui::Context) -> Self {
        let project = project.clone();
        let job = crate::engine::job::spawn(
            move |_| {
                let planner = open_planner(&project);
                repaint.request_repaint();
                planner
            },
            || {},
        );
        Self {
            planner_job: Some(job),
            ..Self::default()
        }
    }
}

impl PlanState {
    /// The planner and its plan of revision `revision`, when that plan is done.
    pub fn current(&self, revision: u64) -> Option<(Arc<Planner<'static>>, Plan)> {
        let planner = self.planner.clone()?;
        let plan = self
            .plan
            .clone()
            .filter(|_| self.done_for == Some(revision))?;
        Some((planner, plan))
    }
}

/// The project's planner with its face parameters (when the project has a face model).
fn open_planner(project: &Project) -> Result<Planner<'static>, AppError> {
    let face = ProjectFaceParams::load(project.dir())
        .map_err(|e| AppError::Face {
            dir: project.dir().to_path_buf(),
            problem: e.to_string(),
        })?
        .map(|f| Arc::new(f) as Arc<dyn FrameParams + Send>);
    let planner =
        Planner::open_owned(project, face, editor_plan_options()).map_err(AppError::plan)?;
    planner.warm_pronouncer();
    Ok(planner)
}

impl RetakeApp {
    /// The plan of the current edit, when the document is edited and the plan is for the
    /// current revision: the viewer then shows the edited output, not the source.
    pub fn edit_plan(&self) -> Option<&Plan> {
        let doc = self.doc.as_ref()?;
        (doc.is_edited() && self.planning.done_for == Some(doc.revision()))
            .then_some(self.planning.plan.as_ref())
            .flatten()
    }

    /// The newest finished plan while the document is edited, even when a newer revision is
    /// being planned: the viewer keeps showing the edited output (a keystroke's plan takes
    /// tens of milliseconds) instead of falling back to the source between keystrokes.
    pub fn shown_plan(&self) -> Option<&Plan> {
        let doc = self.doc.as_ref()?;
        doc.is_edited()
            .then_some(self.planning.plan.as_ref())
            .flatten()
    }

    /// Plans started and finished since the document opened.
    pub fn plan_counts(&self) -> (u64, u64) {
        (self.planning.plans_started, self.planning.plans_finished)
    }

    /// DP cells the planner's searcher has computed so far (its cache makes a keystroke
    /// cost only the new pieces); `None` before the planner exists.
    pub fn search_cells(&self) -> Option<u64> {
        self.planning.planner.as_ref().map(|p| p.search_cells())
    }

    /// Re-plan the edit in a background job: at once for a change after a quiet spell (a
    /// keystroke), else once the changes pause for `PLAN_DEBOUNCE` (a burst: held Delete,
    /// repeated undo). A newer change waits for a plan job that started recently (it is
    /// shown, then the newest is planned: [`supersedes`]) and cancels an older one (and its
    /// search).
    pub(super) fn update_plan(&mut self, now: Instant) {
        let p = &mut self.planning;
        if p.planner_job.as_ref().is_some_and(JobHandle::is_finished) {
            match p.planner_job.take().and_then(JobHandle::join) {
                Some(Ok(planner)) => p.planner = Some(Arc::new(planner)),
                Some(Err(e)) => self.errors.report(e),
                None => self.errors.report(AppError::JobStopped("planner")),
            }
        }
        if p.job.as_ref().is_some_and(JobHandle::is_finished) {
            if let Some(job) = p.job.take() {
                match job.join() {
                    Some(Ok(plan)) => {
                        p.plans_finished += 1;
                        if let Some(worker) = &self.viewer.preview {
                            worker.prefetch(super::viewer::edited_frames(&plan));
                        }
                        p.plan = Some(plan);
                        p.done_for = p.revision;
                        // The plan of the typed word's revision or a later one, once it
                        // is the current revision's (a plan left to finish is older, and
                        // the newest may be a later revision than the word's).
                        let current = self.doc.as_ref().map(Document::revision);
                        if let Some((rev, word)) = p.follow {
                            if p.done_for.is_some_and(|d| d >= rev) && p.done_for == current {
                                p.follow = None;
                                self.seek_word(word);
                            }
                        }
                    }
                    Some(Err(AppError::Cancelled)) => {}
                    Some(Err(e)) => {
                        self.planning.plan = None;
                        self.errors.report(e);
                    }
                    None => self.errors.report(AppError::JobStopped("plan")),
                }
            }
        }
        let Some(doc) = &self.doc else { return };
        let rev = doc.revision();
        let p = &mut self.planning;
        p.debounce.observe(rev, now);
        let due = p.debounce.due(now);
        if p.revision == Some(rev) || !due {
            if !due {
                self.ctx.request_repaint_after(p.debounce.spell());
            }
            return;
        }
        // Without the planner (still loading) the plan waits for it: planning from nothing
        // would decode the source again for every keystroke.
        let Some(planner) = p.planner.clone() else {
            if p.planner_job.is_some() {
                self.ctx.request_repaint_after(Duration::from_millis(50));
            }
            return;
        };
        if let Some(old) = p.job.take() {
            if !supersedes(now.saturating_duration_since(p.job_started)) {
                // Left to finish; the newest revision is planned after it.
                p.job = Some(old);
                self.ctx.request_repaint_after(Duration::from_millis(30));
                return;
            }
            old.cancel();
        }
        p.revision = Some(rev);
        p.job_started = now;
        p.plans_started += 1;
        let (edit, words) = (doc.edit().clone(), doc.shared_words());
        let repaint = self.ctx.clone();
        p.job = Some(crate::engine::job::spawn(
            move |jc| {
                planner
                    .plan_transaction(&edit, &words, jc)
                    .map_err(AppError::plan)
            },
            move || repaint.request_repaint(),
        ));
    }
}

/// The editor's plan options: the defaults, with the user's installed mouth prior
/// (`retake mouth-prior --install`), as `--render` plans.
fn editor_plan_options() -> PlanOptions {
    PlanOptions {
        mouth_prior: crate::engine::blend::MouthPrior::installed(),
        ..PlanOptions::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recent_plan_finishes_and_a_long_one_gives_way() {
        assert!(!supersedes(Duration::ZERO));
        assert!(!supersedes(Duration::from_millis(150)));
        assert!(supersedes(PLAN_FINISH_WITHIN));
        assert!(supersedes(Duration::from_secs(5)));
    }
}
