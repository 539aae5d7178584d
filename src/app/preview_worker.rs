//! Live preview of an edit: a worker thread that renders the planned output frame under the
//! playhead on its own headless GPU device (`engine::compose`). An edited frame is shown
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

use std::collections::{BTreeSet, HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender, TryRecvError};
use std::sync::Arc;
use std::time::Instant;

use crate::engine::compose::{
    crop_bytes, crop_frame, DonorCrop, DonorIndex, DonorPolicy, FaceRig, FrameComposer,
    FrameRequest, RendererKind,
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
/// Most frames in the preview's donor palette.
const PALETTE_MAX: usize = 240;
/// Memory the donor palette may take (its crops are at the source's resolution).
const PALETTE_BUDGET_BYTES: usize = 160 << 20;

/// The palette's frames: evenly spaced among the `usable` ones (in file order), as many as
/// `PALETTE_MAX` and the budget allow at `crop_bytes` each.
fn palette_frames(usable: &[u32], crop_bytes: usize) -> Vec<u32> {
    let k = PALETTE_MAX.min(PALETTE_BUDGET_BYTES / crop_bytes.max(1));
    if k == 0 || usable.is_empty() {
        return Vec::new();
    }
    let stride = usable.len().div_ceil(k);
    usable.iter().step_by(stride).copied().collect()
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
    /// Reads the palette's frames forward, in one pass.
    palette_reader: VideoReader,
    /// Palette frames still to decode, in file order.
    palette_todo: VecDeque<u32>,
    /// Decoded palette crops (never evicted).
    palette: HashMap<u32, DonorCrop>,
    /// Backgrounds, at the proxy size.
    conv: RgbaConverter,
    /// Donor crops, at the source size.
    donor_conv: RgbaConverter,
    backgrounds: VecDeque<(u32, RgbaImage)>,
    backgrounds_kept: usize,
    /// Source frames still to decode around the paused playhead, in file order.
    warm: VecDeque<u32>,
    crops: HashMap<u32, DonorCrop>,
    /// Edited frames of the newest plan whose donors are still to be chosen (done when the
    /// prefetch is due, not on arrival: choosing them for a whole region takes tens of ms,
    /// and the first frame request of the edit comes right behind the plan).
    prefetch_frames: Vec<(u32, Vec<f32>)>,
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
        let palette_reader = VideoReader::open(video).map_err(|e| e.to_string())?;
        let (w, h) = (bg.info().width, bg.info().height);
        let (pw, ph) = scaled_size(w, h, PROXY_MAX_SIDE);
        let scale = [pw as f32 / w as f32, ph as f32 / h as f32];
        let rig = FaceRig::load(project).ok();
        let mut neural_note = None;
        let (composite, transfer, neural) = match &rig {
            Some(_) => {
                let gpu = GpuContext::headless().map_err(|e| e.to_string())?;
                // Primed: the first preview of an edit must not wait for shader compilation.
                let make = |k| {
                    let mut c = FrameComposer::new(&gpu, k, pw, ph)
                        .map(|c| c.with_scale(scale))
                        .map_err(|e| e.to_string())?;
                    c.prime().map_err(|e| e.to_string())?;
                    Ok::<_, String>(c)
                };
                let neural = if crate::engine::neural::has_trained_model(project) {
                    let loaded = crate::engine::project::Project::open(project)
                        .map_err(|e| e.to_string())
                        .and_then(|p| {
                            crate::engine::neural::load_for_project(project, &p.meta.source.sha256)
                                .map_err(|e| e.to_string())
                        })
                        .and_then(|m| {
                            let mut c = FrameComposer::with_neural(&gpu, m, pw, ph)
                                .map(|c| c.with_scale(scale))
                                .map_err(|e| e.to_string())?;
                            c.prime().map_err(|e| e.to_string())?;
                            Ok(c)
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
        let palette_todo = rig
            .as_ref()
            .map(|rig| {
                let usable: Vec<u32> = rig
                    .params
                    .fits
                    .iter()
                    .filter(|f| f.usable)
                    .map(|f| f.index)
                    .collect();
                let bytes = usable
                    .iter()
                    .filter_map(|&i| crop_bytes(rig, i, w, h))
                    .max()
                    .unwrap_or(0);
                palette_frames(&usable, bytes)
            })
            .unwrap_or_default();
        let state = Self {
            rig,
            composite,
            transfer,
            neural,
            neural_last: None,
            donors,
            bg,
            donor_reader,
            palette_reader,
            palette_todo: palette_todo.into(),
            palette: HashMap::new(),
            conv: RgbaConverter::default(),
            donor_conv: RgbaConverter::default(),
            backgrounds: VecDeque::new(),
            backgrounds_kept: BACKGROUNDS_KEPT,
            warm: VecDeque::new(),
            crops: HashMap::new(),
            prefetch_frames: Vec::new(),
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

    /// Which frames may lend a preview its lower face: any, until the palette is complete;
    /// then only the palette's (decoded, so no seek).
    fn policy(&self) -> DonorPolicy {
        DonorPolicy {
            allowed: self
                .palette_complete()
                .then(|| self.palette.keys().copied().collect()),
            ..DonorPolicy::default()
        }
    }

    fn palette_complete(&self) -> bool {
        self.palette_todo.is_empty() && !self.palette.is_empty()
    }

    fn donor_of(&self, req: &PreviewRequest) -> Option<u32> {
        let (rig, index) = (self.rig.as_ref()?, self.donors.as_ref()?);
        index.choose(rig, &req.expression, req.background, &self.policy())
    }

    /// Decode the next palette frame (idle work).
    fn extend_palette(&mut self) -> Result<(), String> {
        let (Some(rig), Some(i)) = (self.rig.as_ref(), self.palette_todo.pop_front()) else {
            return Ok(());
        };
        if let Some(c) = crop_frame(&mut self.palette_reader, &mut self.donor_conv, rig, i)
            .map_err(|e| e.to_string())?
        {
            self.palette.insert(i, c);
        }
        Ok(())
    }

    fn decode_donor(&mut self, d: u32) -> Result<(), String> {
        if self.crops.contains_key(&d) || self.palette.contains_key(&d) {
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
                    self.palette.get(&d).or_else(|| self.crops.get(&d))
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
        // Video frames are opaque (alpha 255), so premultiplied is the same image, without
        // a per-pixel conversion (~8 ms at the proxy size).
        let image = egui::ColorImage::from_rgba_premultiplied(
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

    /// A new plan's edited frames: their donors are decoded from `PREFETCH_DELAY` on.
    fn prefetch(&mut self, frames: Vec<(u32, Vec<f32>)>) {
        self.prefetch_after = Instant::now() + PREFETCH_DELAY;
        self.prefetch.clear();
        self.prefetch_frames = frames;
    }

    /// Whether donor decoding has work and may start now.
    fn prefetch_due(&self) -> bool {
        let waiting = !self.prefetch.is_empty() || !self.prefetch_frames.is_empty();
        waiting && Instant::now() >= self.prefetch_after
    }

    /// The next donor to decode, choosing the donors of the plan's frames first if that is
    /// still to do.
    fn next_prefetch(&mut self) -> Option<u32> {
        if !self.prefetch_frames.is_empty() {
            let frames = std::mem::take(&mut self.prefetch_frames);
            self.choose_prefetch(&frames);
        }
        self.prefetch.pop_first()
    }

    fn choose_prefetch(&mut self, frames: &[(u32, Vec<f32>)]) {
        let (Some(rig), Some(index)) = (self.rig.as_ref(), self.donors.as_ref()) else {
            return;
        };
        let policy = self.policy();
        self.prefetch = frames
            .iter()
            .filter(|(_, e)| !e.is_empty())
            .filter_map(|(bg, e)| index.choose(rig, e, *bg, &policy))
            .filter(|d| !self.crops.contains_key(d) && !self.palette.contains_key(d))
            .collect();
    }
}

impl PreviewWorker {
    /// A worker for the project at `project` (its source `video`).
    pub fn spawn(project: PathBuf, video: PathBuf, repaint: egui::Context) -> Self {
        let (req_tx, req_rx) = channel::<Msg>();
        let (out_tx, out_rx) = channel();
        let palette_ready = Arc::new(AtomicBool::new(false));
        let ready = Arc::clone(&palette_ready);
        let thread = std::thread::spawn(move || {
            let palette_ready = ready;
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
    pub fn prefetch(&self, frames: Vec<(u32, Vec<f32>)>) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palette_spreads_over_the_usable_frames_within_its_bounds() {
        let usable: Vec<u32> = (0..600).filter(|i| i % 7 != 0).collect();
        // Small crops: at most PALETTE_MAX frames, every other usable one.
        let p = palette_frames(&usable, 1000);
        assert!(
            p.len() <= PALETTE_MAX && p.len() >= PALETTE_MAX / 2,
            "{}",
            p.len()
        );
        assert!(p.windows(2).all(|w| w[0] < w[1]));
        assert!(p.iter().all(|i| usable.contains(i)));
        assert!(p[0] < 5 && *p.last().unwrap() > 590);
        // Large crops: the memory budget bounds it.
        let big = 4 << 20;
        let p = palette_frames(&usable, big);
        assert!(
            p.len() * big <= PALETTE_BUDGET_BYTES && p.len() >= 20,
            "{}",
            p.len()
        );
        assert!(palette_frames(&[], 1000).is_empty());
        assert!(palette_frames(&usable, usize::MAX).is_empty());
    }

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
