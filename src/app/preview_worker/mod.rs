//! Live preview of an edit: a worker thread that renders the planned output frame under the
//! playhead (`engine::compose`). In the editor's window it renders on eframe's own wgpu
//! device into textures egui draws from ([`display`]: frames stay on the GPU); without one
//! (UI tests without a GPU renderer) on a headless device of its own, read back as images.
//! An edited frame is shown
//! first as the `composite` (no donor needed: background decode + GPU, fast), then replaced
//! by the photoreal `transfer` frame once its donor is decoded. While idle the worker decodes
//! the donors of the whole edited region in file order, so scrubbing through it is quick.
//! When the project has a trained neural renderer (`retake train`), its frame then replaces
//! the transfer frame (marked `neural` in the viewer); consecutive frames keep its recurrent
//! history, a jump starts it afresh as at a region start.
//! While the playhead rests, the worker decodes the source frames around it (±0.6 s), so
//! the first preview of an edit made there needs no seek into the video. After that, while
//! idle, it decodes a donor palette in one pass through the file: the crops of evenly spaced
//! usable frames (at most `PALETTE_MAX`, within `PALETTE_BUDGET_BYTES`). Once it is complete,
//! preview donors come from the palette only, so a transfer preview needs no random access
//! into the video (exports still choose among all frames). Preview frames are
//! a proxy at most `PROXY_MAX_SIDE` pixels on their longer side (exports render at full size).
//! The newest request wins; results come back over a channel; the UI thread never waits.
//!
//! Preview frames are shown in the editor only and never leave the program, so they carry no
//! watermark (every exported synthesized frame does).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender, TryRecvError};
use std::sync::Arc;
use std::time::Instant;

use crate::engine::compose::RendererKind;
use crate::timeline::plan::Expression;

/// One output frame to preview.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewRequest {
    /// Document revision of the plan this frame is from.
    pub revision: u64,
    /// Output frame index.
    pub frame: u32,
    /// Source frame shown as background.
    pub background: u32,
    /// Planned expression (empty: show the background as it is).
    pub expression: Expression,
    /// Whether the frame is in an edited region (re-rendered).
    pub edited: bool,
}

enum Msg {
    Frame(PreviewRequest),
    /// Edited frames of a new plan: (background, expression) — their donors are decoded
    /// while the worker is idle.
    Prefetch(Vec<(u32, Expression)>),
    /// The source frame under a paused playhead: decode the frames around it while idle
    /// ([`warm_window`]), so an edit made there previews without a cold seek into the video
    /// (the retimed background of an edit is a source frame near the playhead).
    Warm(u32),
}

/// A preview frame as the viewer gets it.
pub enum PreviewImage {
    /// Read back from the worker's own device: egui uploads it.
    Cpu(egui::ColorImage),
    /// Already in a texture on egui's device.
    Gpu {
        texture: egui::TextureId,
        size: [usize; 2],
    },
}

pub struct PreviewFrame {
    pub revision: u64,
    pub frame: u32,
    pub image: PreviewImage,
    /// Which renderer made the lower face (`None`: the background as it is).
    pub renderer: Option<RendererKind>,
    /// From taking the request to this image, milliseconds.
    pub ms: f64,
}

pub struct PreviewWorker {
    requests: Option<Sender<Msg>>,
    frames: Receiver<Result<PreviewFrame, String>>,
    thread: Option<std::thread::JoinHandle<()>>,
    palette_ready: Arc<AtomicBool>,
}

impl Drop for PreviewWorker {
    /// Close the channel and wait for the worker: its GPU device must be gone before the
    /// process exits (Mesa's exit handlers crash under a thread still using it).
    fn drop(&mut self) {
        self.requests = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Preview frames are rendered at most this tall or wide (a proxy: the viewer scales the
/// image to fit anyway; a quarter of the pixels of a 1080×1920 source to decode, upload,
/// render, read back and show).
mod display;
mod render;
mod state;

use state::State;

impl PreviewWorker {
    /// A worker for the project at `project` (its source `video`), rendering on `shared`
    /// (eframe's device) when given.
    pub fn spawn(
        project: PathBuf,
        video: PathBuf,
        repaint: egui::Context,
        shared: Option<eframe::egui_wgpu::RenderState>,
    ) -> Self {
        let (req_tx, req_rx) = channel::<Msg>();
        let (out_tx, out_rx) = channel();
        let palette_ready = Arc::new(AtomicBool::new(false));
        let ready = Arc::clone(&palette_ready);
        let thread = std::thread::spawn(move || {
            let palette_ready = ready;
            let mut state = match State::open(&project, &video, shared) {
                Ok((s, note)) => {
                    if let Some(n) = note {
                        let _ = out_tx.send(Err(n));
                    }
                    s
                }
                Err(e) => {
                    let _ = out_tx.send(Err(format!("preview: {e}")));
                    return;
                }
            };
            let send = |r: Result<PreviewFrame, String>| {
                let ok = out_tx.send(r).is_ok();
                repaint.request_repaint();
                ok
            };
            let mut pending: Option<PreviewRequest> = None;
            loop {
                // Take every waiting message; keep the newest frame request.
                let mut frame = pending.take();
                // Donor decoding waits a moment after a new plan: the first frame request of
                // the edit comes right after it and must not queue behind a donor decode.
                let prefetch_due = state.prefetch_due();
                let busy = prefetch_due || !state.warm.is_empty() || !state.palette_todo.is_empty();
                let first = if frame.is_some() || busy {
                    match req_rx.try_recv() {
                        Ok(m) => Some(m),
                        Err(TryRecvError::Empty) => None,
                        Err(TryRecvError::Disconnected) => return,
                    }
                } else if !state.prefetch.is_empty() || !state.prefetch_frames.is_empty() {
                    let wait = state
                        .prefetch_after
                        .saturating_duration_since(Instant::now());
                    match req_rx.recv_timeout(wait) {
                        Ok(m) => Some(m),
                        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => None,
                        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return,
                    }
                } else {
                    match req_rx.recv() {
                        Ok(m) => Some(m),
                        Err(_) => return,
                    }
                };
                for m in first.into_iter().chain(req_rx.try_iter()) {
                    state.absorb(m, &mut frame);
                }
                let Some(req) = frame else {
                    // Idle: the frames around the playhead first, then the region's donors,
                    // then the donor palette.
                    if let Some(i) = state.warm.pop_front() {
                        if let Err(e) = state.background(i) {
                            if !send(Err(format!("preview: {e}"))) {
                                return;
                            }
                        }
                    } else if let Some(d) = prefetch_due.then(|| state.next_prefetch()).flatten() {
                        if let Err(e) = state.decode_donor(d) {
                            if !send(Err(format!("preview: {e}"))) {
                                return;
                            }
                        }
                    } else if !state.palette_todo.is_empty() {
                        if let Err(e) = state.extend_palette() {
                            state.palette_todo.clear();
                            if !send(Err(format!("preview donor palette: {e}"))) {
                                return;
                            }
                        }
                        if state.palette_complete() {
                            palette_ready.store(true, Ordering::Release);
                        }
                    }
                    continue;
                };
                let t0 = Instant::now();
                if !req.edited || req.expression.is_empty() {
                    if !send(state.render(&req, None, t0)) {
                        return;
                    }
                    continue;
                }
                if !send(state.render(&req, Some(RendererKind::Composite), t0)) {
                    return;
                }
                // The photoreal frame replaces it, unless the user has moved on.
                for m in req_rx.try_iter() {
                    state.absorb(m, &mut pending);
                }
                if pending.is_some() {
                    continue;
                }
                if !send(state.render(&req, Some(RendererKind::Transfer), t0)) {
                    return;
                }
                if state.neural.is_none() {
                    continue;
                }
                for m in req_rx.try_iter() {
                    state.absorb(m, &mut pending);
                }
                if pending.is_some() {
                    continue;
                }
                if !send(state.render(&req, Some(RendererKind::Neural), t0)) {
                    return;
                }
            }
        });
        Self {
            requests: Some(req_tx),
            frames: out_rx,
            thread: Some(thread),
            palette_ready,
        }
    }

    fn send(&self, m: Msg) {
        if let Some(tx) = &self.requests {
            let _ = tx.send(m);
        }
    }

    pub fn request(&self, req: PreviewRequest) {
        self.send(Msg::Frame(req));
    }

    /// Decode source frame `i` while idle (the playhead rests there).
    pub fn warm(&self, i: u32) {
        self.send(Msg::Warm(i));
    }

    /// Decode the donors of these edited frames while idle.
    pub fn prefetch(&self, frames: Vec<(u32, Expression)>) {
        self.send(Msg::Prefetch(frames));
    }

    /// Whether the donor palette is decoded (transfer previews then need no seek).
    pub fn donor_palette_ready(&self) -> bool {
        self.palette_ready.load(Ordering::Acquire)
    }

    /// The newest finished preview since the last call, if any.
    pub fn latest(&self) -> Option<Result<PreviewFrame, String>> {
        self.frames.try_iter().last()
    }
}
