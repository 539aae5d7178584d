//! The preview worker's state on its thread: the GPU composer, decoded backgrounds around
//! the playhead, donor crops (the palette, prefetched regions) and the policies that bound
//! them in memory. Owns every decoded pixel of the preview; egui sees its frames either as
//! images (a device of its own, read back) or in the [`Display`] ring on egui's device.

use std::collections::{BTreeSet, HashMap, VecDeque};
use std::time::Instant;

use super::display::Display;
use super::{Msg, PreviewRequest};
use crate::engine::compose::{
    crop_bytes, crop_frame, DonorCrop, DonorIndex, DonorPolicy, FaceRig, FrameComposer,
    RendererKind,
};
use crate::engine::media::{scaled_size, RgbaConverter, RgbaImage, VideoReader};
use crate::gpu::GpuContext;
use crate::timeline::plan::Expression;

const PROXY_MAX_SIDE: u32 = 960;
/// Decoded backgrounds kept besides the warm window.
const BACKGROUNDS_KEPT: usize = 8;
/// Seconds of source decoded before and after a paused playhead. More before: typing a new
/// word at the caret stretches the region's background over the source before it (the
/// background of the frame under the playhead moves back with every letter), and a backward
/// seek into long-GOP video costs about a second — a decode the worker cannot interrupt.
const WARM_BACK_S: f64 = 2.0;
const WARM_AHEAD_S: f64 = 0.6;
/// How close to the warm window's edge the playhead may come before it is re-centred.
const WARM_MARGIN_S: f64 = 0.3;
/// Memory the warm window may take (RGBA frames); bounds the window for large videos.
const WARM_BUDGET_BYTES: usize = 256 << 20;

/// The source frames decoded around a paused playhead at `i`: `WARM_BACK_S` before and
/// `WARM_AHEAD_S` after, both shrunk alike when that many frames of `frame_bytes` would
/// exceed `WARM_BUDGET_BYTES`.
fn warm_window(i: u32, fps: f64, frames: u32, frame_bytes: usize) -> std::ops::Range<u32> {
    let fps = fps.max(1.0);
    let (back, ahead) = ((WARM_BACK_S * fps).ceil(), (WARM_AHEAD_S * fps).ceil());
    let by_memory = (WARM_BUDGET_BYTES / frame_bytes.max(1)).saturating_sub(1) as f64;
    let scale = (by_memory / (back + ahead)).min(1.0);
    let (back, ahead) = ((back * scale) as u32, (ahead * scale) as u32);
    i.saturating_sub(back)..i.saturating_add(ahead + 1).min(frames)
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

pub(super) struct State {
    pub(super) rig: Option<FaceRig>,
    pub(super) composite: Option<FrameComposer>,
    pub(super) transfer: Option<FrameComposer>,
    pub(super) neural: Option<FrameComposer>,
    /// (revision, output frame) of the last neural frame: the next one continues its history.
    pub(super) neural_last: Option<(u64, u32)>,
    pub(super) donors: Option<DonorIndex>,
    pub(super) bg: VideoReader,
    pub(super) donor_reader: VideoReader,
    /// Reads the palette's frames forward, in one pass.
    pub(super) palette_reader: VideoReader,
    /// Palette frames still to decode, in file order.
    pub(super) palette_todo: VecDeque<u32>,
    /// Decoded palette crops (never evicted).
    pub(super) palette: HashMap<u32, DonorCrop>,
    /// Backgrounds, at the proxy size.
    pub(super) conv: RgbaConverter,
    /// Donor crops, at the source size.
    pub(super) donor_conv: RgbaConverter,
    pub(super) backgrounds: VecDeque<(u32, RgbaImage)>,
    pub(super) backgrounds_kept: usize,
    /// Source frames still to decode around the paused playhead, in file order.
    pub(super) warm: VecDeque<u32>,
    /// The window last queued for warming (kept while the playhead stays well inside it).
    warm_range: std::ops::Range<u32>,
    pub(super) crops: HashMap<u32, DonorCrop>,
    /// Edited frames of the newest plan whose donors are still to be chosen (done when the
    /// prefetch is due, not on arrival: choosing them for a whole region takes tens of ms,
    /// and the first frame request of the edit comes right behind the plan).
    pub(super) prefetch_frames: Vec<(u32, Expression)>,
    pub(super) prefetch: BTreeSet<u32>,
    /// Donor decoding starts no earlier than this (see the loop).
    pub(super) prefetch_after: Instant,
    /// Textures on egui's device that frames are drawn into (`None`: read back instead).
    pub(super) display: Option<Display>,
}

impl State {
    /// The worker's state, and why the neural renderer is off when the project has a model
    /// that cannot be used.
    /// With `shared` (eframe's device), frames are rendered on it into a [`Display`] ring;
    /// without, on a headless device of the worker's own and read back.
    pub(super) fn open(
        project: &std::path::Path,
        video: &std::path::Path,
        shared: Option<eframe::egui_wgpu::RenderState>,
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
                let gpu = match &shared {
                    Some(rs) => GpuContext::shared(
                        rs.device.clone(),
                        rs.queue.clone(),
                        &rs.adapter.get_info().name,
                    ),
                    None => GpuContext::headless().map_err(|e| e.to_string())?,
                };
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
            warm_range: 0..0,
            crops: HashMap::new(),
            prefetch_frames: Vec::new(),
            prefetch: BTreeSet::new(),
            prefetch_after: Instant::now(),
            display: shared.map(|rs| Display::new(rs, pw, ph)),
        };
        trace(|| {
            let on = if state.display.is_some() {
                "the window's device"
            } else {
                "a device of its own (read back)"
            };
            format!("preview {pw}x{ph} on {on}")
        });
        Ok((state, neural_note))
    }

    pub(super) fn background(&mut self, i: u32) -> Result<usize, String> {
        let cached = |s: &Self| s.backgrounds.iter().position(|(j, _)| *j == i);
        if let Some(k) = cached(self) {
            return Ok(k);
        }
        // A frame the warm window has yet to decode: the window is decoded up to it, in
        // order (one seek), so the frames before it are kept too. They are the next
        // keystrokes' backgrounds (each letter moves the background a few frames back), and
        // in long-GOP video each of them alone is a seek back to its keyframe and a decode
        // of up to a GOP (clip-f: 10 s GOPs, 0.3–0.8 s per frame).
        if self.warm.contains(&i) {
            while let Some(j) = self.warm.front().copied().filter(|&j| j <= i) {
                self.warm.pop_front();
                self.decode_background(j)?;
            }
            if let Some(k) = cached(self) {
                return Ok(k);
            }
        }
        self.decode_background(i)
    }

    /// Decodes background `i` (not cached) and keeps it.
    fn decode_background(&mut self, i: u32) -> Result<usize, String> {
        if let Some(k) = self.backgrounds.iter().position(|(j, _)| *j == i) {
            return Ok(k);
        }
        let t = Instant::now();
        let frame = self.bg.frame_at(i).map_err(|e| e.to_string())?;
        trace(|| {
            format!(
                "decoded background {i} in {:.0} ms",
                t.elapsed().as_secs_f64() * 1e3
            )
        });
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
    /// A playhead still well inside the last window keeps it: re-centring on every small
    /// move (each letter typed shifts the background a few frames back) would seek back for
    /// those few frames each time.
    pub(super) fn warm_around(&mut self, i: u32) {
        let info = self.bg.info();
        let margin = (WARM_MARGIN_S * info.fps.max(1.0)) as u32;
        let (r, last) = (&self.warm_range, info.frames.saturating_sub(1));
        let inside_start = r.start == 0 || r.start + margin <= i;
        let inside_end = r.end > last || i + margin < r.end;
        if !r.is_empty() && r.contains(&i) && inside_start && inside_end {
            return;
        }
        let (pw, ph) = scaled_size(info.width, info.height, PROXY_MAX_SIDE);
        let bytes = (pw as usize) * (ph as usize) * 4;
        let window = warm_window(i, info.fps, info.frames, bytes);
        self.warm_range = window.clone();
        self.backgrounds_kept = BACKGROUNDS_KEPT + window.len();
        let cached: BTreeSet<u32> = self.backgrounds.iter().map(|(j, _)| *j).collect();
        self.warm = window.filter(|j| !cached.contains(j)).collect();
    }

    /// A message that arrived: a frame request goes to `frame` (the newest wins); the
    /// playhead resting somewhere new makes an older, not yet rendered request stale.
    pub(super) fn absorb(&mut self, m: Msg, frame: &mut Option<PreviewRequest>) {
        trace(|| match &m {
            Msg::Frame(r) => format!(
                "request rev {} frame {} bg {}",
                r.revision, r.frame, r.background
            ),
            Msg::Prefetch(f) => format!("prefetch {} frames", f.len()),
            Msg::Warm(i) => format!("warm {i}"),
        });
        match m {
            Msg::Frame(r) => *frame = Some(r),
            Msg::Prefetch(f) => self.prefetch(f),
            Msg::Warm(i) => {
                *frame = None;
                self.warm_around(i);
            }
        }
    }

    /// Which frames may lend a preview its lower face: the export's (near the edit), until
    /// the palette is complete; then only the palette's (decoded, so no seek).
    pub(super) fn policy(&self) -> DonorPolicy {
        DonorPolicy {
            allowed: self
                .palette_complete()
                .then(|| self.palette.keys().copied().collect()),
            ..DonorPolicy::near_edit(self.bg.info().fps)
        }
    }

    pub(super) fn palette_complete(&self) -> bool {
        self.palette_todo.is_empty() && !self.palette.is_empty()
    }

    pub(super) fn donor_of(&self, req: &PreviewRequest) -> Option<u32> {
        let (rig, index) = (self.rig.as_ref()?, self.donors.as_ref()?);
        index.choose(rig, &req.expression, req.background, &self.policy())
    }

    /// Decode the next palette frame (idle work).
    pub(super) fn extend_palette(&mut self) -> Result<(), String> {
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

    pub(super) fn decode_donor(&mut self, d: u32) -> Result<(), String> {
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

    /// A new plan's edited frames: their donors are decoded from `PREFETCH_DELAY` on.
    pub(super) fn prefetch(&mut self, frames: Vec<(u32, Expression)>) {
        self.prefetch_after = Instant::now() + PREFETCH_DELAY;
        self.prefetch.clear();
        self.prefetch_frames = frames;
    }

    /// Whether donor decoding has work and may start now.
    pub(super) fn prefetch_due(&self) -> bool {
        let waiting = !self.prefetch.is_empty() || !self.prefetch_frames.is_empty();
        waiting && Instant::now() >= self.prefetch_after
    }

    /// The next donor to decode, choosing the donors of the plan's frames first if that is
    /// still to do.
    pub(super) fn next_prefetch(&mut self) -> Option<u32> {
        if !self.prefetch_frames.is_empty() {
            let frames = std::mem::take(&mut self.prefetch_frames);
            self.choose_prefetch(&frames);
        }
        self.prefetch.pop_first()
    }

    pub(super) fn choose_prefetch(&mut self, frames: &[(u32, Expression)]) {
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

#[cfg(test)]
#[path = "state_tests.rs"]
mod tests;

/// `RETAKE_TRACE_PREVIEW=1`: what the worker does, with timings, on stderr.
pub(super) fn trace(line: impl FnOnce() -> String) {
    static ON: std::sync::OnceLock<Option<Instant>> = std::sync::OnceLock::new();
    let on = ON.get_or_init(|| std::env::var_os("RETAKE_TRACE_PREVIEW").map(|_| Instant::now()));
    if let Some(t0) = on {
        eprintln!(
            "preview {:8.1} ms: {}",
            t0.elapsed().as_secs_f64() * 1e3,
            line()
        );
    }
}
