//! Donor frames for the transfer renderer: which source frame lends its lower face to a
//! planned expression (the nearest mouth shape, optionally far enough in time or among given
//! training frames, so a self-reenactment cannot copy the answer), and the decoded crops of
//! those frames (decoded once, in file order).

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use super::rig::{self, OUTER_LIPS};
use super::FaceRig;
use crate::engine::face::INNER_LIPS;
use crate::engine::job::JobContext;
use crate::engine::media::{MediaError, RgbaConverter, VideoReader};

/// Which frames may be donors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DonorPolicy {
    /// A donor must be at least this many frames away from the frame being rendered.
    pub min_gap_frames: u32,
    /// When set, only these source frames may be donors.
    pub allowed: Option<BTreeSet<u32>>,
    /// When set, donors come from at most this many frames before or after the frame being
    /// rendered, if any there has a usable face (else from anywhere).
    pub within: Option<u32>,
}

/// How far from an edit an export looks for donors: a minute either side. The speaker's
/// light, framing and look are most alike near the edit, and an export of a one-word edit
/// then decodes and searches the same few GOPs however long the video is.
pub const EXPORT_DONOR_WINDOW_S: f64 = 60.0;

impl DonorPolicy {
    /// Self-reenactment's no-leak rule (`reenact`, `eval`, the neural training set): donors
    /// at least a second (`fps` frames) away, and only from `allowed` when given.
    pub fn a_second_apart(fps: f64, allowed: Option<BTreeSet<u32>>) -> Self {
        Self {
            min_gap_frames: fps.round().max(1.0) as u32,
            allowed,
            within: None,
        }
    }

    /// An export's rule: any frame within [`EXPORT_DONOR_WINDOW_S`] of the edited frame.
    pub fn near_edit(fps: f64) -> Self {
        Self {
            within: Some((fps.max(1.0) * EXPORT_DONOR_WINDOW_S).round() as u32),
            ..Self::default()
        }
    }
}

/// A donor frame's pixels around its lower face.
#[derive(Debug, Clone, PartialEq)]
pub struct DonorCrop {
    pub index: u32,
    /// Top-left corner of the crop in the source frame, pixels.
    pub origin: [u32; 2],
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

/// Mouth-shape descriptors of every usable frame, for nearest-neighbour donor search.
pub struct DonorIndex {
    frames: Vec<(u32, Vec<f32>, [f32; 3])>,
}

fn mouth_points() -> impl Iterator<Item = usize> {
    OUTER_LIPS
        .into_iter()
        .chain(INNER_LIPS)
        .chain([152, 148, 377, 176, 400, 149, 378])
}

fn descriptor(rig: &FaceRig, expression: &[f32]) -> Vec<f32> {
    let s = rig.params.model.shape(expression);
    mouth_points()
        .flat_map(|i| s.get(i).copied().unwrap_or_default())
        .map(|x| x as f32)
        .collect()
}

impl DonorIndex {
    pub fn new(rig: &FaceRig) -> Self {
        Self::of(rig, |_| true)
    }

    /// The index of the frames a policy with `within = Some(window)` can pick for frames
    /// rendered at `centres` (all frames when none of those has a usable face, the
    /// policy's fallback).
    pub fn near(rig: &FaceRig, centres: &BTreeSet<u32>, window: u32) -> Self {
        let near = |i: u32| {
            centres
                .range(i.saturating_sub(window)..=i.saturating_add(window))
                .next()
                .is_some()
        };
        let index = Self::of(rig, near);
        if index.frames.is_empty() {
            Self::new(rig)
        } else {
            index
        }
    }

    fn of(rig: &FaceRig, keep: impl Fn(u32) -> bool) -> Self {
        let frames = rig
            .params
            .fits
            .iter()
            .filter(|f| f.usable && keep(f.index))
            .map(|f| (f.index, descriptor(rig, &f.expression), f.pose.rotation))
            .collect();
        Self { frames }
    }

    /// The best donor for `expression` rendered at source frame `at` (its pose `rotation`).
    pub fn choose(
        &self,
        rig: &FaceRig,
        expression: &[f32],
        at: u32,
        policy: &DonorPolicy,
    ) -> Option<u32> {
        if let Some(w) = policy.within {
            let near = DonorPolicy {
                within: None,
                ..policy.clone()
            };
            let found = self.best(rig, expression, at, &near, |i| i.abs_diff(at) <= w);
            if found.is_some() {
                return found;
            }
        }
        self.best(rig, expression, at, policy, |_| true)
    }

    fn best(
        &self,
        rig: &FaceRig,
        expression: &[f32],
        at: u32,
        policy: &DonorPolicy,
        near: impl Fn(u32) -> bool,
    ) -> Option<u32> {
        let want = descriptor(rig, expression);
        let rot = rig.pose(at).map(|p| p.rotation).unwrap_or_default();
        self.frames
            .iter()
            .filter(|(i, _, _)| near(*i))
            .filter(|(i, _, _)| i.abs_diff(at) >= policy.min_gap_frames)
            .filter(|(i, _, _)| policy.allowed.as_ref().is_none_or(|a| a.contains(i)))
            .map(|(i, d, r)| {
                let shape: f32 = d.iter().zip(&want).map(|(a, b)| (a - b) * (a - b)).sum();
                let pose: f32 = r.iter().zip(&rot).map(|(a, b)| (a - b) * (a - b)).sum();
                (*i, shape + pose)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }
}

/// The crop rectangle of donor frame `i`: its observed lower face with the ring, with margin.
fn crop_rect(rig: &FaceRig, i: u32, w: u32, h: u32) -> Option<[u32; 4]> {
    let posed = rig.observed(i)?;
    let lower = posed.pixels.iter().map(|p| [p[0], p[1]]);
    rig::bounds(lower, 0.05, w, h)
}

/// Bytes of donor frame `i`'s crop in a `w`×`h` video (`None`: no usable face there).
pub fn crop_bytes(rig: &FaceRig, i: u32, w: u32, h: u32) -> Option<usize> {
    let [x0, y0, x1, y1] = crop_rect(rig, i, w, h)?;
    Some((x1 - x0) as usize * (y1 - y0) as usize * 4)
}

/// Donor frame `i` decoded with `reader` and cropped around its lower face; `None` when the
/// frame has no usable face.
pub fn crop_frame(
    reader: &mut VideoReader,
    conv: &mut RgbaConverter,
    rig: &FaceRig,
    i: u32,
) -> Result<Option<DonorCrop>, MediaError> {
    let (w, h) = (reader.info().width, reader.info().height);
    let Some([x0, y0, x1, y1]) = crop_rect(rig, i, w, h) else {
        return Ok(None);
    };
    let frame = reader.frame_at(i)?;
    let img = conv.convert(&frame, u32::MAX)?;
    let (cw, ch) = (x1 - x0, y1 - y0);
    let mut rgba = Vec::with_capacity((cw * ch * 4) as usize);
    for y in y0..y1 {
        let start = ((y * img.width + x0) * 4) as usize;
        rgba.extend_from_slice(&img.pixels[start..start + (cw * 4) as usize]);
    }
    Ok(Some(DonorCrop {
        index: i,
        origin: [x0, y0],
        width: cw,
        height: ch,
        rgba,
    }))
}

/// Decode the `needed` frames of `video` (in file order, one pass) and crop each.
pub fn collect_crops(
    video: &Path,
    rig: &FaceRig,
    needed: &BTreeSet<u32>,
    ctx: &JobContext,
) -> Result<HashMap<u32, DonorCrop>, MediaError> {
    let mut reader = VideoReader::open(video)?;
    let mut conv = RgbaConverter::default();
    let mut out = HashMap::new();
    let total = needed.len().max(1);
    for (k, &i) in needed.iter().enumerate() {
        if ctx.cancel_token().is_cancelled() {
            break;
        }
        if let Some(crop) = crop_frame(&mut reader, &mut conv, rig, i)? {
            out.insert(i, crop);
        }
        ctx.report(k as f32 / total as f32, "decoding donor frames");
    }
    Ok(out)
}
