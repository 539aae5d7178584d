//! The editor: an eframe application over the engine's public API — video viewer, the
//! transcript as an editable text, tracks (waveform, words, phones, visemes), jobs with
//! progress. Long work runs in engine jobs or worker threads; the UI thread never waits.
//!
//! This file owns the application struct and the per-frame order of work; each concern
//! lives in its own module: `playback` (transport, sound), `plan_state` (planner and plan
//! jobs), `viewer` (frames shown), `text_editor` + `transcript_ui` (editing), `execute`
//! (commands), `menus` (chrome), `project_open` (opening things), `error` (what went wrong).
//!
//! Must not compute anything the engine can (no decoding, no alignment here) and must not be
//! needed by the engine: the dependency points one way.

mod audio_out;
mod commands;
mod debounce;
mod document;
mod error;
mod execute;
mod export_ui;
mod frame_trace;
mod keymap;
mod media_worker;
mod menus;
mod open_ui;
mod plan_state;
mod playback;
mod preview_worker;
mod project_open;
pub mod recent;
mod shape_recorder;
mod text_editor;
mod tracks_ui;
mod train_ui;
mod transcript_ui;
mod verify_ui;
mod viewer;
mod viewer_ui;
mod xdg;

pub use commands::Command;
pub use document::Document;
pub use error::AppError;
pub use playback::Transport;
pub use text_editor::TextEditor;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use media_worker::Waveform;

/// Autosave unsaved edits this often (crash recovery).
const AUTOSAVE_EVERY: Duration = Duration::from_secs(3);

/// What is wrong with `path` as something to open (checked before the window starts, so a
/// typo is one line on the terminal and not an empty editor): it must exist, and a folder
/// must look like a project.
fn check_openable(path: &std::path::Path) -> Result<(), AppError> {
    let fail = |problem: String| AppError::Open {
        path: path.to_path_buf(),
        problem,
    };
    if !path.exists() {
        return Err(fail(
            "does not exist (expected a project folder NAME.retake or a video file)".into(),
        ));
    }
    // Only the shape here: opening a project hashes its source video, which the editor
    // does next (and reports in its status line).
    if path.is_dir() && !path.join("project.json").is_file() {
        return Err(fail(
            "is a folder but not a retake project (expected NAME.retake with a project.json)"
                .into(),
        ));
    }
    Ok(())
}

/// Start the editor, optionally opening a project or video.
pub fn run(open: Option<PathBuf>) -> Result<(), AppError> {
    // A project's marker file (what a file manager hands over) opens its folder.
    let open = open.map(|p| crate::engine::project::project_folder_of(&p).to_path_buf());
    if let Some(path) = &open {
        check_openable(path)?;
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("retake")
            .with_inner_size([1400.0, 900.0]),
        ..Default::default()
    };
    eframe::run_native(
        "retake",
        options,
        Box::new(move |cc| {
            let mut app =
                RetakeApp::new(cc.egui_ctx.clone()).with_gpu(cc.wgpu_render_state.clone());
            let (keys, problems) = keymap::Keymap::load();
            app.keymap = keys;
            if !problems.is_empty() {
                app.status = problems.join("; ");
            }
            if let Some(path) = recent::Recent::default_path() {
                app.keep_recent_in(path);
            }
            if let Some(path) = open {
                app.open_path(&path);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| AppError::Window(e.to_string()))
}

pub struct RetakeApp {
    ctx: egui::Context,
    pub doc: Option<Document>,
    pub transport: Transport,
    /// The transcript's caret, selection and cut words.
    pub editor: TextEditor,
    viewer: viewer::Viewer,
    pub sound: playback::Sound,
    planning: plan_state::PlanState,
    waveform_job: Option<crate::engine::job::JobHandle<Result<Waveform, String>>>,
    pub waveform: Option<Waveform>,
    pub tracks_zoom: f64,
    /// Left edge of the tracks' window (seconds) and the playhead it last followed.
    pub tracks_view: (f64, f64),
    /// The tracks' words, phones and waveform as last drawn, and for what view and edit.
    tracks_cache: std::cell::RefCell<Option<(tracks_ui::TracksKey, Vec<egui::Shape>)>>,
    /// Filler suggestions and the document revision they were computed for.
    fillers: Option<(u64, Vec<crate::transcript::FillerCandidate>)>,
    /// The deleted words as shown with "show deletions", and the revision they are of.
    deletions: Option<(u64, Vec<text_editor::DeletedWords>)>,
    open: open_ui::OpenState,
    pub export: export_ui::ExportDialog,
    pub verify: verify_ui::VerifyDialog,
    /// Training of the neural renderer, when running.
    pub train: train_ui::TrainJob,
    pub keymap: keymap::Keymap,
    /// Recently opened projects (File ▸ Open recent, the empty window).
    pub recent: recent::Recent,
    /// Where `recent` is kept; `None`: not kept (an editor made for a test).
    recent_file: Option<PathBuf>,
    palette_open: bool,
    /// The window was asked to close with unsaved edits; the dialog is showing.
    confirm_close: bool,
    /// The user chose to close (saved or discarded).
    closing: bool,
    /// The status line: what happened last.
    pub status: String,
    /// Problems, listed behind the status line.
    pub errors: error::Notifications,
    last_tick: Instant,
    last_autosave: Instant,
    /// eframe's wgpu device, which the preview renders on (`None`: a device of its own).
    gpu: Option<eframe::egui_wgpu::RenderState>,
}

impl RetakeApp {
    pub fn new(ctx: egui::Context) -> Self {
        Self {
            ctx,
            doc: None,
            transport: Transport {
                time_s: 0.0,
                rate: 0.0,
            },
            editor: TextEditor::default(),
            viewer: viewer::Viewer::default(),
            sound: playback::Sound::open(),
            planning: plan_state::PlanState::default(),
            waveform_job: None,
            waveform: None,
            tracks_zoom: 1.0,
            tracks_view: (0.0, f64::NAN),
            tracks_cache: std::cell::RefCell::new(None),
            fillers: None,
            deletions: None,
            open: open_ui::OpenState::default(),
            export: export_ui::ExportDialog::default(),
            verify: verify_ui::VerifyDialog::default(),
            train: train_ui::TrainJob::default(),
            keymap: keymap::Keymap::default(),
            recent: recent::Recent::default(),
            recent_file: None,
            palette_open: false,
            confirm_close: false,
            closing: false,
            status: "Open a project (.retake) or a video to begin.".into(),
            errors: error::Notifications::default(),
            last_tick: Instant::now(),
            last_autosave: Instant::now(),
            gpu: None,
        }
    }

    /// Preview on `gpu` (the device egui draws with): frames stay on the GPU.
    pub fn with_gpu(mut self, gpu: Option<eframe::egui_wgpu::RenderState>) -> Self {
        self.gpu = gpu;
        self
    }

    /// Show `e` in the status line and keep it in the problems list.
    pub fn report(&mut self, e: AppError) {
        if e != AppError::Cancelled {
            self.status = e.to_string();
        }
        self.errors.report(e);
    }

    /// The selected words of the edited transcript (half-open; empty = a caret).
    pub fn selection(&self) -> std::ops::Range<usize> {
        self.editor.selected_words()
    }

    /// Everything per frame: time, background results, autosave, then the panels.
    pub fn ui_main(&mut self, ui: &mut egui::Ui) {
        let mut trace = frame_trace::FrameTrace::start();
        self.tick(&mut trace);
        self.open_dropped(&ui.ctx().clone());
        self.handle_shortcuts(ui);
        trace.mark("shortcuts");
        egui::Panel::top("menu").show(ui, |ui| self.menu_ui(ui));
        egui::Panel::bottom("status").show(ui, |ui| {
            ui.horizontal(|ui| {
                self.errors.ui(ui);
                ui.label(&self.status);
                self.open.progress_ui(ui);
                self.train.progress_ui(ui);
            });
        });
        if self.doc.is_none() {
            egui::CentralPanel::default().show(ui, |ui| self.empty_ui(ui));
        } else {
            egui::Panel::bottom("tracks")
                .resizable(true)
                .default_size(260.0)
                .show(ui, |ui| {
                    tracks_ui::tracks_ui(self, ui);
                });
            trace.mark("tracks");
            egui::Panel::right("transcript")
                .resizable(true)
                .default_size(520.0)
                .show(ui, |ui| {
                    transcript_ui::transcript_ui(self, ui);
                });
            trace.mark("transcript");
            egui::CentralPanel::default().show(ui, |ui| viewer_ui::viewer_ui(self, ui));
            trace.mark("viewer");
        }
        if self.palette_open {
            self.palette_ui(ui);
        }
        if let Some(doc) = &self.doc {
            let planning = &self.planning;
            self.export
                .ui(ui.ctx(), doc, || planning.current(doc.revision()));
        }
        if let Some(line) = self.export.poll() {
            self.status = line;
        }
        self.verify.ui(ui.ctx());
        self.close_guard_ui(ui);
    }

    fn tick(&mut self, trace: &mut frame_trace::FrameTrace) {
        let now = Instant::now();
        let dt = now.duration_since(self.last_tick).as_secs_f64().min(0.25);
        self.last_tick = now;
        self.tick_transport(dt);
        let mut status = String::new();
        if let Some(doc) = self.open.poll(&mut status) {
            self.set_document(doc);
        }
        if !status.is_empty() {
            self.report(AppError::Job(status));
        }
        if let Some((line, installed)) = self.train.poll() {
            self.status = line;
            if let (true, Some(d)) = (installed, &self.doc) {
                self.viewer.restart_preview(d, &self.ctx);
            }
        }
        match crate::engine::job::take_finished(&mut self.waveform_job) {
            Some(Some(Ok(w))) => self.waveform = Some(w),
            Some(Some(Err(problem))) => self.report(AppError::Media {
                what: "waveform",
                problem,
            }),
            Some(None) => self.report(AppError::JobStopped("waveform")),
            None => {}
        }
        self.tick_audio();
        trace.mark("jobs, audio");
        // The plan first: a plan that just arrived has its frame under the playhead
        // requested in this same UI frame.
        self.update_plan(now);
        trace.mark("plan");
        self.tick_viewer();
        trace.mark("viewer tick");
        if now.duration_since(self.last_autosave) > AUTOSAVE_EVERY {
            self.last_autosave = now;
            if let Some(Err(e)) = self.doc.as_ref().map(Document::autosave) {
                self.report(AppError::Project(format!("autosave failed: {e}")));
            }
        }
        // egui repaints only on events: wake up for the next autosave while edits are unsaved,
        // so an idle window still writes its crash-recovery copy.
        if self.doc.as_ref().is_some_and(Document::is_dirty) {
            self.ctx.request_repaint_after(AUTOSAVE_EVERY);
        }
    }
}

impl eframe::App for RetakeApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.ui_main(ui);
    }
}
