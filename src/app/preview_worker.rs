//! Live preview of an edit: a worker thread that renders the planned output frame under the
//! playhead on its own headless GPU device (`engine::compose`). An edited frame is shown
//! first as the `composite` (no donor needed: background decode + GPU, fast), then replaced
//! by the photoreal `transfer` frame once its donor is decoded. While idle the worker decodes
//! the donors of the whole edited region in file order, so scrubbing through it is quick.
//! When the project has a trained neural renderer (`retake train`), its frame then replaces
//! the transfer frame (marked `neural` in the viewer); consecutive frames keep its recurrent
//! history, a jump starts it afresh as at a region start.
//! While the playhead rests, the worker decodes the source frames around it (±0.6 s), so
//! the first preview of an edit made there needs no seek into the video. Preview frames are
//! a proxy at most `PROXY_MAX_SIDE` pixels on their longer side (exports render at full size).
//! The newest request wins; results come back over a channel; the UI thread never waits.
//!
//! Preview frames are shown in the editor only and never leave the program, so they carry no
//! watermark (every exported synthesized frame does).

use std::collections::{BTreeSet, HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender, TryRecvError};
use std::time::Instant;

use crate::engine::compose::{
    crop_frame, DonorCrop, DonorIndex, DonorPolicy, FaceRig, FrameComposer, FrameRequest,
    RendererKind,
};
use crate::engine::media::{scaled_size, RgbaConverter, RgbaImage, VideoReader};
use crate::gpu::GpuContext;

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
    pub expression: Vec<f32>,
    /// Whether the frame is in an edited region (re-rendered).
    pub edited: bool,
}

enum Msg {
    Frame(PreviewRequest),
    /// Edited frames of a new plan: (background, expression) — their donors are decoded
    /// while the worker is idle.
    Prefetch(Vec<(u32, Vec<f32>)>),
    /// The source frame under a paused playhead: decode the frames around it while idle
    /// ([`warm_window`]), so an edit made there previews without a cold seek into the video
    /// (the retimed background of an edit is a source frame near the playhead).
    Warm(u32),
}

pub struct PreviewFrame {
    pub revision: u64,
    pub frame: u32,
    pub image: egui::ColorImage,
    /// Which renderer made the lower face (`None`: the background as it is).
    pub renderer: Option<RendererKind>,
    /// From taking the request to this image, milliseconds.
    pub ms: f64,
}

pub struct PreviewWorker {
    requests: Option<Sender<Msg>>,
    frames: Receiver<Result<PreviewFrame, String>>,
    thread: Option<std::thread::JoinHandle<()>>,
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
const PROXY_MAX_SIDE: u32 = 960;
/// Decoded backgrounds kept besides the warm window.
const BACKGROUNDS_KEPT: usize = 8;
/// Seconds of source decoded on each side of a paused playhead.
const WARM_SPAN_S: f64 = 0.6;
/// Memory the warm window may take (RGBA frames); bounds the window for large videos.
const WARM_BUDGET_BYTES: usize = 256 << 20;

/// The source frames decoded around a paused playhead at `i`: `WARM_SPAN_S` on each side,
/// fewer when that many frames of `frame_bytes` would exceed `WARM_BUDGET_BYTES`.
fn warm_window(i: u32, fps: f64, frames: u32, frame_bytes: usize) -> std::ops::Range<u32> {
    let by_time = (WARM_SPAN_S * fps.max(1.0)).ceil() as usize;
    let by_memory = (WARM_BUDGET_BYTES / frame_bytes.max(1)).saturating_sub(1) / 2;
    let half = by_time.min(by_memory) as u32;
    i.saturating_sub(half)..i.saturating_add(half + 1).min(frames)
}
/// How long after a new plan the worker waits before decoding donors.
const PREFETCH_DELAY: std::time::Duration = std::time::Duration::from_millis(600);
const DONORS_KEPT: usize = 400;

struct State {
    rig: Option<FaceRig>,
    composite: Option<FrameComposer>,
    transfer: Option<FrameComposer>,
    neural: Option<FrameComposer>,
    /// (revision, output frame) of the last neural frame: the next one continues its history.
    neural_last: Option<(u64, u32)>,
    donors: Option<DonorIndex>,
    bg: VideoReader,
    donor_reader: VideoReader,
    /// Backgrounds, at the proxy size.
    conv: RgbaConverter,
    /// Donor crops, at the source size.
    donor_conv: RgbaConverter,
    backgrounds: VecDeque<(u32, RgbaImage)>,
    backgrounds_kept: usize,
    /// Source frames still to decode around the paused playhead, in file order.
    warm: VecDeque<u32>,
    crops: HashMap<u32, DonorCrop>,
    prefetch: BTreeSet<u32>,
    /// Donor decoding starts no earlier than this (see the loop).
    prefetch_after: Instant,
}

impl State {
    /// The worker's state, and why the neural renderer is off when the project has a model
    /// that cannot be used.
    fn open(
        project: &std::path::Path,
        video: &std::path::Path,
    ) -> Result<(Self, Option<String>), String> {
        let bg = VideoReader::open(video).map_err(|e| e.to_string())?;
        let donor_reader = VideoReader::open(video).map_err(|e| e.to_string())?;
        let (w, h) = (bg.info().width, bg.info().height);
        let (pw, ph) = scaled_size(w, h, PROXY_MAX_SIDE);
        let scale = [pw as f32 / w as f32, ph as f32 / h as f32];
        let rig = FaceRig::load(project).ok();
        let mut neural_note = None;
        let (composite, transfer, neural) = match &rig {
            Some(_) => {
                let gpu = GpuContext::headless().map_err(|e| e.to_string())?;
                let make = |k| {
                    FrameComposer::new(&gpu, k, pw, ph)
                        .map(|c| c.with_scale(scale))
                        .map_err(|e| e.to_string())
                };
                let neural = if crate::engine::neural::has_trained_model(project) {
                    let loaded = crate::engine::project::Project::open(project)
                        .map_err(|e| e.to_string())
                        .and_then(|p| {
                            crate::engine::neural::load_for_project(project, &p.meta.source.sha256)
                                .map_err(|e| e.to_string())
                        })
                        .and_then(|m| {
                            FrameComposer::with_neural(&gpu, m, pw, ph)
                                .map(|c| c.with_scale(scale))
                                .map_err(|e| e.to_string())
                        });
                    match loaded {
                        Ok(c) => Some(c),
                        Err(e) => {
                            neural_note = Some(format!("neural preview off: {e}"));
                            None
                        }
                    }
                } else {
                    None
                };
                (
                    Some(make(RendererKind::Composite)?),
                    Some(make(RendererKind::Transfer)?),
                    neural,
                )
            }
            None => (None, None, None),
        };
        let donors = rig.as_ref().map(DonorIndex::new);
        let state = Self {
            rig,
            composite,
            transfer,
            neural,
            neural_last: None,
            donors,
            bg,
            donor_reader,
            conv: RgbaConverter::default(),
            donor_conv: RgbaConverter::default(),
            backgrounds: VecDeque::new(),
            backgrounds_kept: BACKGROUNDS_KEPT,
            warm: VecDeque::new(),
            crops: HashMap::new(),
            prefetch: BTreeSet::new(),
            prefetch_after: Instant::now(),
        };
        Ok((state, neural_note))
    }

    fn background(&mut self, i: u32) -> Result<usize, String> {
        if let Some(k) = self.backgrounds.iter().position(|(j, _)| *j == i) {
            return Ok(k);
        }
        let frame = self.bg.frame_at(i).map_err(|e| e.to_string())?;
        let img = self
            .conv
            .convert(&frame, PROXY_MAX_SIDE)
            .map_err(|e| e.to_string())?;
        if self.backgrounds.len() >= self.backgrounds_kept {
            self.backgrounds.pop_front();
        }
        self.backgrounds.push_back((i, img));
        Ok(self.backgrounds.len() - 1)
    }

    /// Queue the frames around `i` that are not decoded yet (forward, so one seek serves all).
    fn warm_around(&mut self, i: u32) {
        let info = self.bg.info();
        let (pw, ph) = scaled_size(info.width, info.height, PROXY_MAX_SIDE);
        let bytes = (pw as usize) * (ph as usize) * 4;
        let window = warm_window(i, info.fps, info.frames, bytes);
        self.backgrounds_kept = BACKGROUNDS_KEPT + window.len();
        let cached: BTreeSet<u32> = self.backgrounds.iter().map(|(j, _)| *j).collect();
        self.warm = window.filter(|j| !cached.contains(j)).collect();
    }

    /// A message that arrived: a frame request goes to `frame` (the newest wins); the
    /// playhead resting somewhere new makes an older, not yet rendered request stale.
    fn absorb(&mut self, m: Msg, frame: &mut Option<PreviewRequest>) {
        match m {
            Msg::Frame(r) => *frame = Some(r),
            Msg::Prefetch(f) => self.prefetch(f),
            Msg::Warm(i) => {
                *frame = None;
                self.warm_around(i);
            }
        }
    }

    fn donor_of(&self, req: &PreviewRequest) -> Option<u32> {
        let (rig, index) = (self.rig.as_ref()?, self.donors.as_ref()?);
        index.choose(
            rig,
            &req.expression,
            req.background,
            &DonorPolicy::default(),
        )
    }

    fn decode_donor(&mut self, d: u32) -> Result<(), String> {
        if self.crops.contains_key(&d) {
            return Ok(());
        }
        let Some(rig) = self.rig.as_ref() else {
            return Ok(());
        };
        if let Some(c) = crop_frame(&mut self.donor_reader, &mut self.donor_conv, rig, d)
            .map_err(|e| e.to_string())?
        {
            if self.crops.len() >= DONORS_KEPT {
                let drop = self.crops.keys().next().copied();
                drop.and_then(|k| self.crops.remove(&k));
            }
            self.crops.insert(d, c);
        }
        Ok(())
    }

    /// The frame with `kind` (`None`: background only).
    fn render(
        &mut self,
        req: &PreviewRequest,
        kind: Option<RendererKind>,
        t0: Instant,
    ) -> Result<PreviewFrame, String> {
        let slot = self.background(req.background)?;
        let donor = match kind {
            Some(RendererKind::Transfer | RendererKind::Neural) => match self.donor_of(req) {
                Some(d) => {
                    self.decode_donor(d)?;
                    self.crops.get(&d)
                }
                None => None,
            },
            _ => None,
        };
        let (_, bg) = &self.backgrounds[slot];
        if kind == Some(RendererKind::Neural) {
            let follows = self.neural_last == Some((req.revision, req.frame.wrapping_sub(1)));
            if let (false, Some(n)) = (follows, self.neural.as_mut()) {
                n.reset_history();
            }
            self.neural_last = Some((req.revision, req.frame));
        }
        let composer = match kind {
            Some(RendererKind::Composite) => self.composite.as_mut(),
            Some(RendererKind::Transfer) => self.transfer.as_mut(),
            Some(RendererKind::Neural) => self.neural.as_mut(),
            None => None,
        };
        let mut out = None;
        if let (Some(rig), Some(composer)) = (self.rig.as_ref(), composer) {
            let r = FrameRequest {
                background: req.background,
                background_rgba: &bg.pixels,
                expression: &req.expression,
                donor,
            };
            out = composer
                .render(rig, &r)
                .map_err(|e| e.to_string())?
                .map(<[u8]>::to_vec);
        }
        let renderer = out.is_some().then_some(kind).flatten();
        let image = egui::ColorImage::from_rgba_unmultiplied(
            [bg.width as usize, bg.height as usize],
            out.as_deref().unwrap_or(&bg.pixels),
        );
        Ok(PreviewFrame {
            revision: req.revision,
            frame: req.frame,
            image,
            renderer,
            ms: t0.elapsed().as_secs_f64() * 1000.0,
        })
    }

    fn prefetch(&mut self, frames: Vec<(u32, Vec<f32>)>) {
        let (Some(rig), Some(index)) = (self.rig.as_ref(), self.donors.as_ref()) else {
            return;
        };
        self.prefetch_after = Instant::now() + PREFETCH_DELAY;
        self.prefetch = frames
            .iter()
            .filter(|(_, e)| !e.is_empty())
            .filter_map(|(bg, e)| index.choose(rig, e, *bg, &DonorPolicy::default()))
            .filter(|d| !self.crops.contains_key(d))
            .collect();
    }
}

impl PreviewWorker {
    /// A worker for the project at `project` (its source `video`).
    pub fn spawn(project: PathBuf, video: PathBuf, repaint: egui::Context) -> Self {
        let (req_tx, req_rx) = channel::<Msg>();
        let (out_tx, out_rx) = channel();
        let thread = std::thread::spawn(move || {
            let mut state = match State::open(&project, &video) {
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
                let prefetch_due =
                    !state.prefetch.is_empty() && Instant::now() >= state.prefetch_after;
                let busy = prefetch_due || !state.warm.is_empty();
                let first = if frame.is_some() || busy {
                    match req_rx.try_recv() {
                        Ok(m) => Some(m),
                        Err(TryRecvError::Empty) => None,
                        Err(TryRecvError::Disconnected) => return,
                    }
                } else if !state.prefetch.is_empty() {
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
                    // Idle: the frames around the playhead first, then the region's donors.
                    if let Some(i) = state.warm.pop_front() {
                        if let Err(e) = state.background(i) {
                            if !send(Err(format!("preview: {e}"))) {
                                return;
                            }
                        }
                    } else if let Some(d) =
                        prefetch_due.then(|| state.prefetch.pop_first()).flatten()
                    {
                        if let Err(e) = state.decode_donor(d) {
                            if !send(Err(format!("preview: {e}"))) {
                                return;
                            }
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
    pub fn prefetch(&self, frames: Vec<(u32, Vec<f32>)>) {
        self.send(Msg::Prefetch(frames));
    }

    /// The newest finished preview since the last call, if any.
    pub fn latest(&self) -> Option<Result<PreviewFrame, String>> {
        self.frames.try_iter().last()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_warm_window_spans_the_playhead_within_the_clip_and_the_memory_budget() {
        // 0.6 s at 30 fps on each side.
        assert_eq!(warm_window(100, 30.0, 600, 1000), 82..119);
        // Clamped at the clip's ends.
        assert_eq!(warm_window(3, 30.0, 600, 1000), 0..22);
        assert_eq!(warm_window(595, 30.0, 600, 1000), 577..600);
        // A 4K RGBA frame is 33 MB: at most 256 MB, so 3 on each side.
        let w = warm_window(100, 30.0, 600, 3840 * 2160 * 4);
        assert_eq!(w, 97..104);
        assert!(w.len() * 3840 * 2160 * 4 <= WARM_BUDGET_BYTES);
    }
}
