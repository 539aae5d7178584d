//! The editor: an eframe application over the engine's public API — video viewer,
//! transcript editing with undo, tracks (waveform, words, phones, visemes), jobs with
//! progress. Long work runs in engine jobs or worker threads; the UI thread never waits.
//!
//! Must not compute anything the engine can (no decoding, no alignment here) and must not be
//! needed by the engine: the dependency points one way.

mod audio_out;
mod commands;
mod debounce;
mod document;
mod export_ui;
mod keymap;
mod media_worker;
mod open_ui;
mod preview_worker;
pub mod recent;
mod tracks_ui;
mod train_ui;
mod transcript_ui;
mod viewer_ui;
mod xdg;

pub use commands::Command;
pub use document::Document;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::engine::project::Project;
use media_worker::{FrameSource, Waveform};

/// Autosave unsaved edits this often (crash recovery).
const AUTOSAVE_EVERY: Duration = Duration::from_secs(3);
/// Changes closer together than this are one burst: planned once it pauses.
const PLAN_DEBOUNCE: Duration = Duration::from_millis(50);

#[derive(Debug, thiserror::Error)]
pub enum AppError {
    #[error("cannot start the editor window: {0}")]
    Window(String),
    #[error("{}: {problem}", path.display())]
    Open { path: PathBuf, problem: String },
}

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
            let mut app = RetakeApp::new(cc.egui_ctx.clone());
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

/// Playback state of the viewer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transport {
    /// Playhead in seconds: of the source, or of the edited output when there is an edit.
    pub time_s: f64,
    /// 0 = paused; 1 = normal speed forward; negative = backward (J/K/L shuttle).
    pub rate: f64,
}

pub struct RetakeApp {
    ctx: egui::Context,
    pub doc: Option<Document>,
    pub transport: Transport,
    /// Selected words of the edited transcript (half-open range; empty = a cursor).
    pub selection: std::ops::Range<usize>,
    /// Words cut with Ctrl+X, waiting for Ctrl+V (a move).
    clipboard: Option<std::ops::Range<usize>>,
    frames: Option<FrameSource>,
    preview: Option<preview_worker::PreviewWorker>,
    /// The source frame the preview worker was last asked to decode ahead.
    warmed: Option<u32>,
    /// The last preview request sent (revision, output frame).
    preview_requested: Option<(u64, u32)>,
    /// The preview shown: revision, output frame, the renderer of its lower face (`None`:
    /// background only), milliseconds from request to image.
    pub preview_shown: Option<(u64, u32, Option<crate::engine::compose::RendererKind>, f64)>,
    /// Preview frames with a re-rendered lower face shown so far, by renderer.
    pub preview_frames_rendered: u32,
    pub preview_transfer_frames: u32,
    /// Revision the finished plan is for.
    plan_done_for: Option<u64>,
    /// A planner kept for the open document (source audio decoded once), built in the
    /// background; plan jobs use it once it exists.
    planner: Option<std::sync::Arc<crate::engine::blend::Planner<'static>>>,
    planner_rx:
        Option<std::sync::mpsc::Receiver<Result<crate::engine::blend::Planner<'static>, String>>>,
    /// Whether the document differs from the original, by revision.
    edited_cache: (u64, bool),
    frame_texture: Option<egui::TextureHandle>,
    shown_frame: Option<u32>,
    waveform_rx: Option<std::sync::mpsc::Receiver<Result<Waveform, String>>>,
    /// Sound: the output device and what it plays.
    pub audio: audio_out::AudioOut,
    source_audio: Option<media_worker::SourceAudio>,
    source_audio_rx: Option<std::sync::mpsc::Receiver<Result<media_worker::SourceAudio, String>>>,
    /// The edited output's audio for the plan of this revision, once rendered.
    edit_audio_rx: Option<(u64, std::sync::mpsc::Receiver<Vec<f32>>)>,
    /// Which clip the player holds: `None` the source, `Some(rev)` the edit of `rev`.
    audio_clip: Option<Option<u64>>,
    pub waveform: Option<Waveform>,
    pub tracks_zoom: f64,
    /// Left edge of the tracks' window (seconds) and the playhead it last followed.
    pub tracks_view: (f64, f64),
    pub insert_text: String,
    /// Filler suggestions and the document revision they were computed for.
    fillers: Option<(u64, Vec<crate::transcript::FillerCandidate>)>,
    open: open_ui::OpenState,
    pub export: export_ui::ExportDialog,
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
    /// The synthesis plan of the current edit, computed in a job after each change.
    pub plan: Option<crate::timeline::plan::Plan>,
    plan_job: Option<crate::engine::job::JobHandle<Result<crate::timeline::plan::Plan, String>>>,
    /// Revision the plan (or the running plan job) is for, and when that revision appeared.
    plan_revision: Option<u64>,
    /// When the newest revision may be planned.
    plan_debounce: debounce::Debounce,
    /// Words just inserted (revision, first word): the playhead goes to them when the plan
    /// of that revision arrives, so the viewer previews the new words.
    follow_insert: Option<(u64, usize)>,
    /// The user chose to close (saved or discarded).
    closing: bool,
    pub status: String,
    last_tick: Instant,
    last_autosave: Instant,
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
            selection: 0..0,
            clipboard: None,
            frames: None,
            preview: None,
            warmed: None,
            preview_requested: None,
            preview_shown: None,
            preview_frames_rendered: 0,
            preview_transfer_frames: 0,
            plan_done_for: None,
            planner: None,
            planner_rx: None,
            edited_cache: (u64::MAX, false),
            frame_texture: None,
            shown_frame: None,
            waveform_rx: None,
            audio: audio_out::AudioOut::open(),
            source_audio: None,
            source_audio_rx: None,
            edit_audio_rx: None,
            audio_clip: None,
            waveform: None,
            tracks_zoom: 1.0,
            tracks_view: (0.0, f64::NAN),
            insert_text: String::new(),
            fillers: None,
            open: open_ui::OpenState::default(),
            export: export_ui::ExportDialog::default(),
            train: train_ui::TrainJob::default(),
            keymap: keymap::Keymap::default(),
            recent: recent::Recent::default(),
            recent_file: None,
            palette_open: false,
            confirm_close: false,
            plan: None,
            plan_job: None,
            plan_revision: None,
            plan_debounce: debounce::Debounce::new(PLAN_DEBOUNCE, Instant::now()),
            follow_insert: None,
            closing: false,
            status: "Open a project (.retake) or a video to begin.".into(),
            last_tick: Instant::now(),
            last_autosave: Instant::now(),
        }
    }

    /// Open a project folder, or start annotating a video into a new project.
    pub fn open_path(&mut self, path: &std::path::Path) {
        if path.is_dir() {
            match Project::open(path).and_then(Document::open) {
                Ok(doc) => self.set_document(doc),
                Err(e) => self.status = e.to_string(),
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

    pub fn set_document(&mut self, doc: Document) {
        let source = doc.project.source_path().to_path_buf();
        let dir = doc.project.dir().to_path_buf();
        self.status = if doc.recovered {
            "Recovered unsaved edits from the last session.".into()
        } else {
            format!("Opened {}", dir.display())
        };
        self.remember_recent(&dir);
        self.frames = Some(FrameSource::spawn(source.clone(), self.ctx.clone()));
        self.waveform_rx = Some(media_worker::spawn_waveform(
            source.clone(),
            self.ctx.clone(),
        ));
        self.source_audio = None;
        self.audio_clip = None;
        self.edit_audio_rx = None;
        self.audio.pause();
        self.source_audio_rx = doc.project.meta.media.audio.as_ref().map(|a| {
            media_worker::spawn_source_audio(source, a.sample_rate, a.channels, self.ctx.clone())
        });
        self.waveform = None;
        self.shown_frame = None;
        self.transport = Transport {
            time_s: 0.0,
            rate: 0.0,
        };
        self.selection = 0..0;
        self.plan = None;
        self.plan_job = None;
        self.plan_revision = None;
        self.plan_done_for = None;
        self.planner = None;
        self.planner_rx = Some({
            let (tx, rx) = std::sync::mpsc::channel();
            let project = doc.project.clone();
            let repaint = self.ctx.clone();
            std::thread::spawn(move || {
                let result = (|| {
                    let face = crate::engine::blend::ProjectFaceParams::load(project.dir())
                        .map_err(|e| e.to_string())?
                        .map(|f| {
                            std::sync::Arc::new(f)
                                as std::sync::Arc<dyn crate::engine::blend::FrameParams + Send>
                        });
                    crate::engine::blend::Planner::open_owned(
                        &project,
                        face,
                        crate::engine::blend::PlanOptions::default(),
                    )
                    .map_err(|e| e.to_string())
                })();
                let _ = tx.send(result);
                repaint.request_repaint();
            });
            rx
        });
        self.preview_requested = None;
        self.preview_shown = None;
        self.edited_cache = (u64::MAX, false);
        self.preview = Some(preview_worker::PreviewWorker::spawn(
            doc.project.dir().to_path_buf(),
            doc.project.source_path().to_path_buf(),
            self.ctx.clone(),
        ));
        self.fillers = None;
        self.doc = Some(doc);
    }

    pub fn fps(&self) -> f64 {
        self.doc.as_ref().map_or(30.0, |d| d.project.meta.media.fps)
    }

    pub fn duration_s(&self) -> f64 {
        if let Some(plan) = self.edit_plan() {
            return plan.duration_s;
        }
        self.doc
            .as_ref()
            .map_or(0.0, |d| d.project.meta.media.video_duration_s)
    }

    /// Whether the document differs from the project's original words.
    fn is_edited(&mut self) -> bool {
        let Some(doc) = &self.doc else { return false };
        if self.edited_cache.0 != doc.revision() {
            self.edited_cache = (doc.revision(), doc.is_edited());
        }
        self.edited_cache.1
    }

    /// The plan of the current edit, when the document is edited and the plan is for the
    /// current revision: the viewer then shows the edited output, not the source.
    pub fn edit_plan(&self) -> Option<&crate::timeline::plan::Plan> {
        let doc = self.doc.as_ref()?;
        let current = self.edited_cache.0 == doc.revision() && self.edited_cache.1;
        (current && self.plan_done_for == Some(doc.revision()))
            .then_some(self.plan.as_ref())
            .flatten()
    }

    /// Insert `text` as new words before word `at` (what Enter in the transcript panel's
    /// insert field does); the playhead goes to them once their plan arrives. Returns how
    /// many words were inserted.
    pub fn insert_words(&mut self, at: usize, text: &str) -> Result<usize, String> {
        let doc = self.doc.as_mut().ok_or("open a project to edit it")?;
        let n = doc.insert_text(at, text).map_err(|e| e.to_string())?;
        self.follow_insert = Some((doc.revision(), at));
        Ok(n)
    }

    /// Seek to word `i` of the edited transcript: its place in the edited output when there
    /// is a plan, else its source time.
    pub fn seek_word(&mut self, i: usize) {
        let Some(doc) = &self.doc else { return };
        let start = doc.words().get(i).and_then(|w| w.start).map(|s| s.0);
        if let Some(plan) = self.edit_plan() {
            // The plan knows when every word of the edit is said.
            if let Some(&[t, _]) = plan.word_times.get(i) {
                self.seek(t);
                return;
            }
            if let Some(r) = plan
                .regions
                .iter()
                .find(|r| r.words[0] <= i && i < r.words[1])
            {
                let t = match start {
                    Some(s) if r.kind != crate::timeline::plan::RegionKind::Synthesized => {
                        let span = (r.source_end_s - r.source_start_s).max(1e-6);
                        r.start_s + (s - r.source_start_s) / span * (r.end_s - r.start_s)
                    }
                    _ => {
                        let n = (r.words[1] - r.words[0]).max(1) as f64;
                        r.start_s + (i - r.words[0]) as f64 / n * (r.end_s - r.start_s)
                    }
                };
                self.seek(t.clamp(r.start_s, r.end_s));
                return;
            }
        }
        if let Some(s) = start {
            self.seek(s);
        }
    }

    pub fn seek(&mut self, t: f64) {
        self.transport.time_s = t.clamp(0.0, (self.duration_s() - 1e-6).max(0.0));
    }

    fn current_frame(&self) -> u32 {
        let f = (self.transport.time_s * self.fps()).floor() as i64;
        let last = self
            .doc
            .as_ref()
            .map_or(0, |d| d.project.meta.media.frames.saturating_sub(1));
        f.clamp(0, i64::from(last)) as u32
    }

    fn set_texture(&mut self, image: egui::ColorImage) {
        self.ctx.request_repaint();
        match &mut self.frame_texture {
            Some(t) => t.set(image, egui::TextureOptions::LINEAR),
            None => {
                self.frame_texture = Some(self.ctx.load_texture(
                    "video-frame",
                    image,
                    egui::TextureOptions::LINEAR,
                ))
            }
        }
    }

    /// Keep the player on the right clip (source, or the edit's audio once rendered) and in
    /// step with the transport; while playing at normal speed the audio is the clock.
    fn tick_audio(&mut self) {
        if let Some(rx) = &self.source_audio_rx {
            if let Ok(r) = rx.try_recv() {
                match r {
                    Ok(a) => self.source_audio = Some(a),
                    Err(e) => self.status = format!("audio: {e}"),
                }
                self.source_audio_rx = None;
            }
        }
        let Some(src) = &self.source_audio else {
            return;
        };
        let want: Option<u64> = self.edit_plan().and(self.plan_done_for);
        // Render the edit's audio off the UI thread when a new plan arrives.
        if let (Some(rev), Some(plan)) = (want, self.edit_plan()) {
            if self.edit_audio_rx.as_ref().is_none_or(|(r, _)| *r != rev)
                && self.audio_clip != Some(Some(rev))
            {
                let (tx, rx) = std::sync::mpsc::channel();
                let (plan, samples) = (plan.clone(), std::sync::Arc::clone(&src.samples));
                let repaint = self.ctx.clone();
                std::thread::spawn(move || {
                    let _ = tx.send(crate::engine::voice::render(&plan, &samples));
                    repaint.request_repaint();
                });
                self.edit_audio_rx = Some((rev, rx));
            }
        }
        if let Some((rev, rx)) = &self.edit_audio_rx {
            if let Ok(samples) = rx.try_recv() {
                if want == Some(*rev) {
                    self.audio
                        .set_clip(std::sync::Arc::new(samples), src.rate, src.channels);
                    self.audio_clip = Some(Some(*rev));
                }
                self.edit_audio_rx = None;
            }
        }
        if want.is_none() && self.audio_clip != Some(None) {
            self.audio
                .set_clip(std::sync::Arc::clone(&src.samples), src.rate, src.channels);
            self.audio_clip = Some(None);
        }
        let normal = self.transport.rate == 1.0;
        if normal && !self.audio.is_playing() {
            self.audio.play_from(self.transport.time_s);
        } else if !normal && self.audio.is_playing() {
            self.audio.pause();
        } else if let Some(t) = self.audio.position_s() {
            // Follow the audio clock; a seek moves the audio instead.
            if (t - self.transport.time_s).abs() > 0.15 {
                self.audio.play_from(self.transport.time_s);
            } else {
                self.transport.time_s = t;
            }
        }
    }

    /// The edited output under the playhead: ask the preview worker for it (re-rendered in
    /// edited regions), show what it finished.
    fn tick_preview(&mut self) {
        let (Some(plan), Some(worker), Some(rev)) =
            (self.edit_plan(), self.preview.as_ref(), self.plan_done_for)
        else {
            return;
        };
        let k = ((self.transport.time_s * plan.fps).floor().max(0.0) as usize)
            .min(plan.frames.len().saturating_sub(1));
        let (mut warmed, mut requested) = (self.warmed, self.preview_requested);
        if let Some(f) = plan.frames.get(k) {
            let bg = f.background.0;
            // Paused: decode the source around this frame's background, for the next edit
            // (sent before the frame request: a warm message drops older requests).
            if self.transport.rate == 0.0 && self.warmed != Some(bg) {
                worker.warm(bg);
                warmed = Some(bg);
                requested = None;
            }
            let want = (rev, k as u32);
            if requested != Some(want) {
                let edited = f
                    .region
                    .and_then(|r| plan.regions.iter().find(|x| x.id == r))
                    .is_some_and(|r| r.kind != crate::timeline::plan::RegionKind::Copy);
                worker.request(preview_worker::PreviewRequest {
                    revision: rev,
                    frame: k as u32,
                    background: f.background.0,
                    expression: f.expression.clone(),
                    edited,
                });
                requested = Some(want);
            }
        }
        self.warmed = warmed;
        self.preview_requested = requested;
        if let Some(result) = worker.latest() {
            match result {
                Ok(p) => {
                    self.shown_frame = Some(p.frame);
                    self.preview_shown = Some((p.revision, p.frame, p.renderer, p.ms));
                    match p.renderer {
                        Some(crate::engine::compose::RendererKind::Transfer) => {
                            self.preview_frames_rendered += 1;
                            self.preview_transfer_frames += 1;
                        }
                        Some(_) => self.preview_frames_rendered += 1,
                        None => {}
                    }
                    self.set_texture(p.image);
                }
                Err(e) => self.status = e,
            }
        }
    }

    /// Everything per frame: time, background results, autosave, then the panels.
    pub fn ui_main(&mut self, ui: &mut egui::Ui) {
        self.tick();
        self.handle_shortcuts(ui);
        egui::Panel::top("menu").show(ui, |ui| self.menu_ui(ui));
        egui::Panel::bottom("status").show(ui, |ui| {
            ui.horizontal(|ui| {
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
            egui::Panel::right("transcript")
                .resizable(true)
                .default_size(520.0)
                .show(ui, |ui| {
                    transcript_ui::transcript_ui(self, ui);
                });
            egui::CentralPanel::default().show(ui, |ui| viewer_ui::viewer_ui(self, ui));
        }
        if self.palette_open {
            self.palette_ui(ui);
        }
        if let Some(doc) = &self.doc {
            self.export.ui(ui.ctx(), doc);
        }
        if let Some(line) = self.export.poll() {
            self.status = line;
        }
        self.close_guard_ui(ui);
    }

    /// Closing with unsaved edits asks first: save, discard, or keep editing.
    fn close_guard_ui(&mut self, ui: &mut egui::Ui) {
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

    fn tick(&mut self) {
        let now = Instant::now();
        let dt = now.duration_since(self.last_tick).as_secs_f64().min(0.25);
        self.last_tick = now;
        if self.transport.rate != 0.0 {
            let t = self.transport.time_s + dt * self.transport.rate;
            if t <= 0.0 || t >= self.duration_s() {
                self.transport.rate = 0.0;
            }
            self.seek(t);
            self.ctx.request_repaint();
        }
        if let Some(doc) = self.open.poll(&mut self.status) {
            self.set_document(doc);
        }
        if let Some((line, installed)) = self.train.poll() {
            self.status = line;
            if let (true, Some(d)) = (installed, &self.doc) {
                // A new worker loads the model; the old one is joined on drop.
                self.preview = Some(preview_worker::PreviewWorker::spawn(
                    d.project.dir().to_path_buf(),
                    d.project.source_path().to_path_buf(),
                    self.ctx.clone(),
                ));
                self.preview_requested = None;
            }
        }
        if let Some(rx) = &self.waveform_rx {
            if let Ok(result) = rx.try_recv() {
                match result {
                    Ok(w) => self.waveform = Some(w),
                    Err(e) => self.status = format!("waveform: {e}"),
                }
                self.waveform_rx = None;
            }
        }
        self.is_edited();
        self.tick_audio();
        // The plan first: a plan that just arrived has its frame under the playhead
        // requested in this same UI frame.
        self.update_plan(now);
        if self.edit_plan().is_some() {
            self.tick_preview();
        } else if let Some(frames) = &self.frames {
            let wanted = self.current_frame();
            if self.shown_frame != Some(wanted) {
                frames.request(wanted);
            }
            if self.transport.rate == 0.0 && self.warmed != Some(wanted) {
                if let Some(worker) = &self.preview {
                    worker.warm(wanted);
                }
                self.warmed = Some(wanted);
            }
            if let Some(result) = frames.latest() {
                match result {
                    Ok(f) => {
                        self.shown_frame = Some(f.index);
                        self.preview_shown = None;
                        self.set_texture(f.image);
                    }
                    Err(e) => self.status = e,
                }
            }
        }
        if now.duration_since(self.last_autosave) > AUTOSAVE_EVERY {
            self.last_autosave = now;
            if let Some(doc) = &self.doc {
                if let Err(e) = doc.autosave() {
                    self.status = format!("autosave failed: {e}");
                }
            }
        }
        // egui repaints only on events: wake up for the next autosave while edits are unsaved,
        // so an idle window still writes its crash-recovery copy.
        if self.doc.as_ref().is_some_and(Document::is_dirty) {
            self.ctx.request_repaint_after(AUTOSAVE_EVERY);
        }
    }

    /// Re-plan the edit in a background job: at once for a change after a quiet spell (a
    /// single keystroke, an Enter that commits new words), else once the changes have paused
    /// for `PLAN_DEBOUNCE` (a burst: held Delete, repeated undo); a newer change drops (and
    /// so cancels) the older job.
    fn update_plan(&mut self, now: Instant) {
        if let Some(rx) = &self.planner_rx {
            if let Ok(r) = rx.try_recv() {
                match r {
                    Ok(p) => self.planner = Some(std::sync::Arc::new(p)),
                    Err(e) => self.status = format!("planner: {e}"),
                }
                self.planner_rx = None;
            }
        }
        if let Some(job) = &self.plan_job {
            if job.is_finished() {
                if let Some(job) = self.plan_job.take() {
                    match job.join() {
                        Some(Ok(plan)) => {
                            if let Some(worker) = &self.preview {
                                worker.prefetch(edited_frames(&plan));
                            }
                            self.plan = Some(plan);
                            self.plan_done_for = self.plan_revision;
                            if let Some((rev, word)) = self.follow_insert {
                                if Some(rev) == self.plan_done_for {
                                    self.follow_insert = None;
                                    self.seek_word(word);
                                }
                            }
                        }
                        Some(Err(e)) => {
                            self.plan = None;
                            self.status = format!("plan: {e}");
                        }
                        None => self.status = "plan job stopped unexpectedly".into(),
                    }
                }
            }
        }
        let Some(doc) = &self.doc else { return };
        let rev = doc.revision();
        self.plan_debounce.observe(rev, now);
        let due = self.plan_debounce.due(now);
        if self.plan_revision == Some(rev) || !due {
            if !due {
                self.ctx.request_repaint_after(self.plan_debounce.spell());
            }
            return;
        }
        self.plan_revision = Some(rev);
        let project = doc.project.clone();
        let text = doc.text();
        let repaint = self.ctx.clone();
        let planner = self.planner.clone();
        self.plan_job = Some(crate::engine::job::spawn(
            move |jc| {
                if let Some(planner) = planner {
                    return planner.plan(&text, jc).map_err(|e| e.to_string());
                }
                let face = crate::engine::blend::ProjectFaceParams::load(project.dir())
                    .map_err(|e| e.to_string())?;
                let params = face
                    .as_ref()
                    .map(|f| f as &dyn crate::engine::blend::FrameParams);
                crate::engine::blend::plan(&project, &text, params, jc).map_err(|e| e.to_string())
            },
            move || repaint.request_repaint(),
        ));
    }

    /// Whether the preview worker has its donor palette (photoreal previews without a seek).
    pub fn preview_donors_ready(&self) -> bool {
        self.preview
            .as_ref()
            .is_some_and(preview_worker::PreviewWorker::donor_palette_ready)
    }

    pub fn frame_texture(&self) -> Option<&egui::TextureHandle> {
        self.frame_texture.as_ref()
    }

    pub fn shown_frame(&self) -> Option<u32> {
        self.shown_frame
    }

    fn handle_shortcuts(&mut self, ui: &mut egui::Ui) {
        // Typing into a text field must not trigger single-key commands.
        let typing = ui.ctx().egui_wants_keyboard_input();
        // egui matches shortcuts ignoring extra Shift/Alt, so try the ones with more modifiers
        // first: Shift+→ must not be taken by →.
        let mut ordered: Vec<Command> = Command::ALL.to_vec();
        ordered.sort_by_key(|c| {
            std::cmp::Reverse(self.keymap.shortcut(*c).map_or(0, |s| {
                let m = s.modifiers;
                u8::from(m.shift) + u8::from(m.alt) + u8::from(m.command || m.ctrl)
            }))
        });
        for c in ordered {
            let Some(s) = self.keymap.shortcut(c) else {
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
    pub fn execute(&mut self, c: Command) {
        let frame = 1.0 / self.fps();
        let result: Result<(), String> = match c {
            Command::Open => {
                self.open.dialog_open = true;
                Ok(())
            }
            Command::Save => self.with_doc(|d| d.save().map_err(|e| e.to_string())),
            Command::Export => match &self.doc {
                Some(d) => {
                    self.export.show_for(d);
                    Ok(())
                }
                None => Err("open a project to export it".into()),
            },
            Command::TrainRenderer => match &self.doc {
                Some(d) => {
                    let dir = d.project.dir().to_path_buf();
                    self.train.start(dir, self.ctx.clone()).map(|_| {
                        self.status = "training the neural renderer (cpu-small, 15 min)…".into();
                    })
                }
                None => Err("open a project to train its renderer".into()),
            },
            Command::Undo => self.with_doc(|d| d.undo().map(|_| ()).map_err(|e| e.to_string())),
            Command::Redo => self.with_doc(|d| d.redo().map(|_| ()).map_err(|e| e.to_string())),
            Command::DeleteSelection => {
                let sel = self.selection.clone();
                let r = self.with_doc(|d| d.delete(sel).map_err(|e| e.to_string()));
                self.selection = self.selection.start..self.selection.start;
                r
            }
            Command::CutSelection => {
                self.clipboard = (!self.selection.is_empty()).then(|| self.selection.clone());
                Ok(())
            }
            Command::PasteMove => match self.clipboard.take() {
                Some(range) => {
                    let to = self.selection.start;
                    self.with_doc(|d| d.move_words(range, to).map_err(|e| e.to_string()))
                }
                None => Ok(()),
            },
            Command::RemoveAllFillers => self.remove_fillers(),
            Command::PlayPause => {
                self.transport.rate = if self.transport.rate == 0.0 { 1.0 } else { 0.0 };
                Ok(())
            }
            Command::ShuttleBack => {
                self.transport.rate = if self.transport.rate < 0.0 {
                    self.transport.rate * 2.0
                } else {
                    -1.0
                };
                Ok(())
            }
            Command::ShuttleStop => {
                self.transport.rate = 0.0;
                Ok(())
            }
            Command::ShuttleForward => {
                self.transport.rate = if self.transport.rate > 0.0 {
                    (self.transport.rate * 2.0).min(8.0)
                } else {
                    1.0
                };
                Ok(())
            }
            Command::FrameBack => {
                self.seek(self.transport.time_s - frame);
                Ok(())
            }
            Command::FrameForward => {
                self.seek(self.transport.time_s + frame);
                Ok(())
            }
            Command::GoToStart => {
                self.seek(0.0);
                Ok(())
            }
            Command::GoToEnd => {
                self.seek(self.duration_s());
                Ok(())
            }
            Command::SelectPrevWord => {
                self.selection.start = self.selection.start.saturating_sub(1);
                Ok(())
            }
            Command::SelectNextWord => {
                let n = self.doc.as_ref().map_or(0, |d| d.words().len());
                self.selection.end = (self.selection.end + 1).min(n);
                Ok(())
            }
            Command::ZoomIn => {
                self.tracks_zoom = (self.tracks_zoom * 1.5).min(50.0);
                Ok(())
            }
            Command::ZoomOut => {
                self.tracks_zoom = (self.tracks_zoom / 1.5).max(1.0);
                Ok(())
            }
            Command::Palette => {
                self.palette_open = !self.palette_open;
                Ok(())
            }
        };
        if let Err(e) = result {
            self.status = e;
        }
    }

    fn with_doc(
        &mut self,
        f: impl FnOnce(&mut Document) -> Result<(), String>,
    ) -> Result<(), String> {
        match self.doc.as_mut() {
            Some(d) => f(d),
            None => Err("no project is open".into()),
        }
    }

    fn remove_fillers(&mut self) -> Result<(), String> {
        let Some(doc) = self.doc.as_mut() else {
            return Ok(());
        };
        let fillers = crate::transcript::detect_fillers(doc.words());
        // Delete from the end so earlier ranges stay valid.
        for f in fillers.iter().rev() {
            doc.delete(f.delete.clone()).map_err(|e| e.to_string())?;
        }
        self.status = format!("Removed {} fillers", fillers.len());
        Ok(())
    }

    fn menu_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            for (title, cmds) in [
                ("File", &[Command::Open, Command::Save, Command::Export][..]),
                (
                    "Edit",
                    &[
                        Command::Undo,
                        Command::Redo,
                        Command::DeleteSelection,
                        Command::CutSelection,
                        Command::PasteMove,
                        Command::RemoveAllFillers,
                    ][..],
                ),
                (
                    "Play",
                    &[
                        Command::PlayPause,
                        Command::ShuttleBack,
                        Command::ShuttleStop,
                        Command::ShuttleForward,
                        Command::FrameBack,
                        Command::FrameForward,
                        Command::GoToStart,
                        Command::GoToEnd,
                    ][..],
                ),
                (
                    "View",
                    &[Command::ZoomIn, Command::ZoomOut, Command::Palette][..],
                ),
            ] {
                ui.menu_button(title, |ui| {
                    for &c in cmds {
                        let shortcut = self
                            .keymap
                            .shortcut(c)
                            .map(|s| ui.ctx().format_shortcut(&s))
                            .unwrap_or_default();
                        if ui
                            .add(egui::Button::new(c.label()).shortcut_text(shortcut))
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

    fn empty_ui(&mut self, ui: &mut egui::Ui) {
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

    fn palette_ui(&mut self, ui: &mut egui::Ui) {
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
}

impl eframe::App for RetakeApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.ui_main(ui);
    }
}

/// (background, expression) of every frame in an edited region of `plan`.
fn edited_frames(plan: &crate::timeline::plan::Plan) -> Vec<(u32, Vec<f32>)> {
    plan.frames
        .iter()
        .filter(|f| {
            f.region
                .and_then(|r| plan.regions.iter().find(|x| x.id == r))
                .is_some_and(|r| r.kind != crate::timeline::plan::RegionKind::Copy)
        })
        .map(|f| (f.background.0, f.expression.clone()))
        .collect()
}
