//! Detection of the invisible mark from pixels alone: per-frame evidence from any RGBA8 frame
//! of any size, and a [`Detector`] that accumulates it over time into synthesized ranges with
//! their payloads.
//!
//! Per frame: luma is area-averaged onto the mark's grid (the grid for the frame's aspect, so
//! any uniform rescale lands on the same cells), the host's low frequencies are removed (cell
//! minus its 3×3 mean), each residual `r` is weighted by the inverse of its 5×5 local energy
//! (maximal-ratio combining, so edges do not drown flat areas) into `v`. The pilot cells `p`
//! give a self-normalized correlation `z = Σ v·p / √Σ v²`; the payload cells give one soft
//! value per code bit.
//!
//! Why the threshold is principled: the pilot chips are independent ±1 signs, so for ANY
//! unmarked frame, Hoeffding's inequality bounds `P(z ≥ t) ≤ exp(-t²/2)`, whatever the
//! content. A range's score `Σ corr / Σ norm` is at most its largest frame `z`, so over `n`
//! frames `P(any range ≥ t) ≤ n·exp(-t²/2)`: [`THRESHOLD`] = 7.5 keeps that below 10⁻⁶ for
//! a million frames (9 h at 30 fps). A range scoring at least [`WEAK_THRESHOLD`] = 6 is also
//! accepted when its payload decodes with a valid CRC-16 (independent chips, chance 2⁻¹⁶):
//! 10⁶·exp(-18)·2⁻¹⁶ ≈ 2·10⁻⁷.
//!
//! Must not look at metadata, audio or anything but the pixels it is given, and must not
//! decide per frame: decisions are made in [`Detector::finish`].

use serde::{Deserialize, Serialize};

use super::ecc::{self, CODED_BITS};
use super::invisible::{Grid, Layout, PILOT};
use super::{check_size, DetectedRange, Detection, Payload, WatermarkError};

/// A range is accepted at this score without a payload.
pub const THRESHOLD: f32 = 7.5;
/// A range is accepted at this score when its payload passes the CRC.
pub const WEAK_THRESHOLD: f32 = 6.0;
/// Frames at or above this per-frame score seed candidate ranges.
const FRAME_THRESHOLD: f32 = 4.0;
/// Candidate frames this close (seconds) are joined into one range.
const MAX_GAP_S: f64 = 0.2;
/// A range ends where the score drops below this fraction of its recent level (see [`trim`]).
const TRIM_FRACTION: f32 = 0.6;
/// Frames that make up that recent level.
const TRIM_WINDOW: usize = 6;
/// A drop is only an end if the run never comes back to this fraction of that level (a dip
/// inside a segment recovers; a codec's fading copy after it does not).
const RECOVER_FRACTION: f32 = 0.85;
/// Window (frames) of the sliding payload decode that splits adjacent segments.
const SPLIT_WINDOW: usize = 9;
/// Floor of the local RMS (8-bit levels), so flat areas do not amplify quantization noise.
const RMS_FLOOR: f32 = 0.5;
/// Normalized residuals are clipped to ±this.
const CLIP: f32 = 3.0;
/// Smallest pilot norm per pilot cell: a weighted residual of 0.01 levels. A larger
/// denominator only makes `z` more conservative; this one keeps float rounding on flat frames
/// from being scaled up into a score.
const NORM_FLOOR_PER_CELL: f64 = 0.01 / (RMS_FLOOR as f64 * RMS_FLOOR as f64);

/// Evidence for the mark in one frame (about 600 bytes; only frames with a high pilot score
/// keep their soft payload bits inside a [`Detector`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameEvidence {
    /// Pilot correlation `Σ r·p`.
    corr: f32,
    /// `√Σ r²` over the pilot cells.
    norm: f32,
    /// Per code bit: `Σ r·chip` over its cells (empty when not kept).
    soft: Vec<f32>,
}

impl FrameEvidence {
    /// Evidence of a frame that cannot carry a mark (too small, blank).
    pub fn none() -> Self {
        Self {
            corr: 0.0,
            norm: 0.0,
            soft: Vec::new(),
        }
    }

    /// The per-frame pilot score `z` (about N(0,1) on unmarked frames).
    pub fn score(&self) -> f32 {
        if self.norm > 0.0 {
            self.corr / self.norm
        } else {
            0.0
        }
    }

    /// The payload decoded from this frame alone, if its CRC matches.
    pub fn payload(&self) -> Option<Payload> {
        ecc::decode(&self.soft)
    }
}

/// The pixels one cell covers along an axis: whole pixels `full`, and the pixels cut by its
/// left/right edge with the fraction of each inside the cell.
#[derive(Debug, Clone)]
struct Span {
    full: std::ops::Range<usize>,
    edges: [Option<(usize, f32)>; 2],
}

/// Spans of `cells` equal cells over `pixels` pixels (needs `cells <= pixels`).
fn spans(pixels: usize, cells: usize) -> Vec<Span> {
    (0..cells)
        .map(|i| {
            // Cell i covers [a, b) in units of 1/cells pixel.
            let (a, b) = (i * pixels, (i + 1) * pixels);
            let (start, end) = (a.div_ceil(cells), b / cells);
            let left =
                (a % cells != 0).then(|| (a / cells, (start * cells - a) as f32 / cells as f32));
            let right = (b % cells != 0).then(|| (end, (b - end * cells) as f32 / cells as f32));
            Span {
                full: start..end,
                edges: [left, right],
            }
        })
        .collect()
}

/// Adds, per cell column, the luma sum of one RGBA row (`u8`) or of summed rows (`u16`).
fn reduce_row<T: Copy + Into<u32>>(row: &[T], cols: &[Span], weight: f32, out: &mut [f32]) {
    let luma = |px: &[T]| {
        0.299 * px[0].into() as f32 + 0.587 * px[1].into() as f32 + 0.114 * px[2].into() as f32
    };
    for (o, span) in out.iter_mut().zip(cols) {
        let mut acc = [0u32; 4];
        for px in row[span.full.start * 4..span.full.end * 4].chunks_exact(4) {
            for (a, &v) in acc.iter_mut().zip(px) {
                *a += v.into();
            }
        }
        let mut sum = 0.299 * acc[0] as f32 + 0.587 * acc[1] as f32 + 0.114 * acc[2] as f32;
        for (x, w) in span.edges.iter().flatten() {
            sum += w * luma(&row[x * 4..x * 4 + 4]);
        }
        *o += weight * sum;
    }
}

/// Mean luma (BT.601 weights) of every grid cell, row-major, by exact area averaging
/// (needs `grid.nx <= width` and `grid.ny <= height`). Whole rows of a cell row are first
/// summed into 16-bit lanes (vectorizes), then reduced per cell column.
pub(crate) fn cell_means(rgba: &[u8], width: usize, height: usize, grid: Grid) -> Vec<f32> {
    let (nx, ny) = (grid.nx, grid.ny);
    let cols = spans(width, nx);
    let rows = spans(height, ny);
    let stride = width * 4;
    let mut out = vec![0f32; nx * ny];
    let mut acc = vec![0u16; stride];
    for (j, span) in rows.iter().enumerate() {
        let cell_row = &mut out[j * nx..(j + 1) * nx];
        let mut y = span.full.start;
        while y < span.full.end {
            // 257 rows of 255 still fit in 16 bits.
            let stop = (y + 257).min(span.full.end);
            acc.fill(0);
            for row in rgba[y * stride..stop * stride].chunks_exact(stride) {
                for (a, &v) in acc.iter_mut().zip(row) {
                    *a += u16::from(v);
                }
            }
            reduce_row(&acc, &cols, 1.0, cell_row);
            y = stop;
        }
        for &(py, w) in span.edges.iter().flatten() {
            reduce_row(&rgba[py * stride..(py + 1) * stride], &cols, w, cell_row);
        }
    }
    let area = (width as f32 / nx as f32) * (height as f32 / ny as f32);
    for v in &mut out {
        *v /= area;
    }
    out
}

/// Mean over a (2k+1)² window clamped to the grid.
fn box_mean(values: &[f32], nx: usize, ny: usize, k: usize) -> Vec<f32> {
    let mut horiz = vec![0f32; nx * ny];
    for j in 0..ny {
        let row = &values[j * nx..(j + 1) * nx];
        for i in 0..nx {
            let (lo, hi) = (i.saturating_sub(k), (i + k).min(nx - 1));
            let s: f32 = row[lo..=hi].iter().sum();
            horiz[j * nx + i] = s / (hi - lo + 1) as f32;
        }
    }
    let mut out = vec![0f32; nx * ny];
    for j in 0..ny {
        let (lo, hi) = (j.saturating_sub(k), (j + k).min(ny - 1));
        let n = (hi - lo + 1) as f32;
        for i in 0..nx {
            let s: f32 = (lo..=hi).map(|jj| horiz[jj * nx + i]).sum();
            out[j * nx + i] = s / n;
        }
    }
    out
}

/// The detector's view of one frame's cells.
pub(crate) struct Residual {
    /// Per cell: the weighted residual `clip(r/σ)/σ` that is correlated with the chips.
    pub(crate) value: Vec<f32>,
    /// Per cell: `dvalue/dr` (`1/σ²`, 0 where clipped), for informed embedding.
    pub(crate) gain: Vec<f32>,
}

/// High-pass (cell minus its 3×3 mean), then weights `1/σ²` with σ the 5×5 local RMS of the
/// high-passed cells (maximal-ratio combining: flat areas, where the mark dominates, count
/// most; edges least), the normalized part clipped to ±[`CLIP`].
pub(crate) fn residual(cells: &[f32], grid: Grid) -> Residual {
    let (nx, ny) = (grid.nx, grid.ny);
    let mean = box_mean(cells, nx, ny, 1);
    let r: Vec<f32> = cells.iter().zip(&mean).map(|(c, m)| c - m).collect();
    let sq: Vec<f32> = r.iter().map(|v| v * v).collect();
    let energy = box_mean(&sq, nx, ny, 2);
    let mut value = Vec::with_capacity(r.len());
    let mut gain = Vec::with_capacity(r.len());
    for (v, e) in r.iter().zip(&energy) {
        let sigma = (e + RMS_FLOOR * RMS_FLOOR).sqrt();
        let n = v / sigma;
        value.push(n.clamp(-CLIP, CLIP) / sigma);
        gain.push(if n.abs() < CLIP {
            1.0 / (sigma * sigma)
        } else {
            0.0
        });
    }
    Residual { value, gain }
}

/// Per-frame evidence from any RGBA8 frame of any size (cheap to keep per frame).
/// `Err` only when the buffer does not match `width`×`height`.
pub fn frame_evidence(
    rgba: &[u8],
    width: u32,
    height: u32,
) -> Result<FrameEvidence, WatermarkError> {
    check_size(rgba.len(), width, height)?;
    let Some(grid) = Grid::for_frame(width, height) else {
        return Ok(FrameEvidence::none());
    };
    let (w, h) = (width as usize, height as usize);
    if w < grid.nx || h < grid.ny {
        return Ok(FrameEvidence::none());
    }
    let cells = cell_means(rgba, w, h, grid);
    let r = residual(&cells, grid);
    Ok(evidence_from_residual(&r.value, &Layout::get(grid)))
}

pub(crate) fn evidence_from_residual(r: &[f32], layout: &Layout) -> FrameEvidence {
    let mut corr = 0f64;
    let mut norm2 = 0f64;
    let mut pilots = 0usize;
    let mut soft = vec![0f32; CODED_BITS];
    for ((&v, &role), &chip) in r.iter().zip(&layout.role).zip(&layout.chip) {
        let c = v * f32::from(chip);
        if role == PILOT {
            corr += f64::from(c);
            norm2 += f64::from(v * v);
            pilots += 1;
        } else {
            soft[usize::from(role)] += c;
        }
    }
    let norm = norm2
        .sqrt()
        .max((pilots as f64).sqrt() * NORM_FLOOR_PER_CELL);
    FrameEvidence {
        corr: corr as f32,
        norm: norm as f32,
        soft,
    }
}

/// Accumulates per-frame evidence in time order and decides.
#[derive(Debug, Default)]
pub struct Detector {
    frames: Vec<(f64, FrameEvidence)>,
}

/// A candidate range over `frames[start..end]`.
struct Run {
    start: usize,
    end: usize,
}

impl Detector {
    /// An empty detector.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one frame's evidence (frames may come slightly out of order; they are sorted).
    /// Soft payload bits are only kept for frames that can seed a range.
    pub fn push(&mut self, time_s: f64, mut evidence: FrameEvidence) {
        if !time_s.is_finite() {
            return;
        }
        if evidence.score() < FRAME_THRESHOLD || evidence.soft.len() != CODED_BITS {
            evidence.soft = Vec::new();
        }
        self.frames.push((time_s, evidence));
    }

    /// Frames pushed so far.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was pushed.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Decides: candidate runs of high-score frames, split where the sliding-window payload
    /// changes, each accepted by [`THRESHOLD`] or by [`WEAK_THRESHOLD`] plus a valid CRC.
    pub fn finish(mut self) -> Detection {
        self.frames.sort_by(|a, b| a.0.total_cmp(&b.0));
        let frames = &self.frames;
        let dt = frame_duration(frames);
        let max_score = frames
            .iter()
            .map(|(_, e)| e.score())
            .fold(f32::NEG_INFINITY, f32::max);
        let mut ranges = Vec::new();
        for run in candidate_runs(frames) {
            for piece in split_by_payload(frames, &run) {
                let Some(piece) = trim(frames, piece) else {
                    continue;
                };
                let slice = &frames[piece.start..piece.end];
                let corr: f64 = slice.iter().map(|(_, e)| f64::from(e.corr)).sum();
                let norm: f64 = slice.iter().map(|(_, e)| f64::from(e.norm)).sum();
                let score = if norm > 0.0 {
                    (corr / norm) as f32
                } else {
                    0.0
                };
                let payload = ecc::decode(&sum_soft(slice));
                let accepted = score >= THRESHOLD || (score >= WEAK_THRESHOLD && payload.is_some());
                if accepted {
                    ranges.push(DetectedRange {
                        start_s: slice[0].0,
                        end_s: slice[slice.len() - 1].0 + dt,
                        payload,
                        score,
                    });
                }
            }
        }
        Detection {
            watermarked: !ranges.is_empty(),
            ranges,
            max_score: if max_score.is_finite() {
                max_score
            } else {
                0.0
            },
            threshold: THRESHOLD,
        }
    }
}

/// Median spacing of the frame times (1/30 s when it cannot be measured).
fn frame_duration(frames: &[(f64, FrameEvidence)]) -> f64 {
    let mut d: Vec<f64> = frames
        .windows(2)
        .map(|w| w[1].0 - w[0].0)
        .filter(|d| *d > 0.0)
        .collect();
    if d.is_empty() {
        return 1.0 / 30.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Runs of frames scoring at least [`FRAME_THRESHOLD`], joined across gaps up to [`MAX_GAP_S`].
fn candidate_runs(frames: &[(f64, FrameEvidence)]) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (i, (t, e)) in frames.iter().enumerate() {
        if e.score() < FRAME_THRESHOLD {
            continue;
        }
        match runs.last_mut() {
            Some(run) if t - frames[run.end - 1].0 <= MAX_GAP_S + 1e-6 => run.end = i + 1,
            _ => runs.push(Run {
                start: i,
                end: i + 1,
            }),
        }
    }
    runs
}

fn median(values: &[f32]) -> f32 {
    let mut v = values.to_vec();
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Finds where a run really starts and ends. After a marked stretch a codec keeps copying the
/// marked reference in static areas (and B-frames borrow it just before), so the score falls
/// to about half rather than to zero. From the run's strongest point (5-frame median), the
/// range grows outwards while the next frames stay above [`TRIM_FRACTION`] of the level of the
/// last [`TRIM_WINDOW`] frames already inside; it stops at a sustained drop (3 frames) after
/// which the run never recovers to [`RECOVER_FRACTION`] of that level.
fn trim(frames: &[(f64, FrameEvidence)], run: Run) -> Option<Run> {
    let z: Vec<f32> = frames[run.start..run.end]
        .iter()
        .map(|(_, e)| e.score())
        .collect();
    let n = z.len();
    if n < 3 {
        return Some(run);
    }
    let level: Vec<f32> = (0..n)
        .map(|i| median(&z[i.saturating_sub(2)..(i + 3).min(n)]))
        .collect();
    let seed = (0..n).max_by(|&a, &b| level[a].total_cmp(&level[b]))?;
    let mut ahead = level.clone(); // max level from i to the end
    for i in (0..n.saturating_sub(1)).rev() {
        ahead[i] = ahead[i].max(ahead[i + 1]);
    }
    let mut behind = level.clone(); // max level from the start to i
    for i in 1..n {
        behind[i] = behind[i].max(behind[i - 1]);
    }
    let dropped = |range: std::ops::Range<usize>, floor: f32| z[range].iter().all(|&v| v < floor);
    let mut end = seed + 1;
    while end < n {
        let local = median(&z[end.saturating_sub(TRIM_WINDOW).max(seed)..end]);
        if dropped(end..(end + 3).min(n), TRIM_FRACTION * local)
            && ahead[end] < RECOVER_FRACTION * local
        {
            break;
        }
        end += 1;
    }
    let mut start = seed;
    while start > 0 {
        let local = median(&z[start..(start + TRIM_WINDOW).min(end)]);
        if dropped(start.saturating_sub(3)..start, TRIM_FRACTION * local)
            && behind[start - 1] < RECOVER_FRACTION * local
        {
            break;
        }
        start -= 1;
    }
    Some(Run {
        start: run.start + start,
        end: run.start + end,
    })
}

fn sum_soft(frames: &[(f64, FrameEvidence)]) -> Vec<f32> {
    let mut sum = vec![0f32; CODED_BITS];
    for (_, e) in frames {
        for (s, v) in sum.iter_mut().zip(&e.soft) {
            *s += v;
        }
    }
    sum
}

/// Splits a run where consecutive sliding windows decode to different valid payloads (two
/// synthesized segments back to back).
fn split_by_payload(frames: &[(f64, FrameEvidence)], run: &Run) -> Vec<Run> {
    let len = run.end - run.start;
    if len < 2 * SPLIT_WINDOW {
        return vec![Run {
            start: run.start,
            end: run.end,
        }];
    }
    let stride = (SPLIT_WINDOW / 3).max(1);
    // (window centre, payload) for windows whose payload decodes.
    let mut marks: Vec<(usize, Payload)> = Vec::new();
    let mut s = run.start;
    while s + SPLIT_WINDOW <= run.end {
        if let Some(p) = ecc::decode(&sum_soft(&frames[s..s + SPLIT_WINDOW])) {
            marks.push((s + SPLIT_WINDOW / 2, p));
        }
        s += stride;
    }
    let mut pieces = Vec::new();
    let mut start = run.start;
    for pair in marks.windows(2) {
        let ((c0, p0), (c1, p1)) = (pair[0], pair[1]);
        if p0 != p1 {
            let cut = (c0 + c1).div_ceil(2);
            if cut > start && cut < run.end {
                pieces.push(Run { start, end: cut });
                start = cut;
            }
        }
    }
    pieces.push(Run {
        start,
        end: run.end,
    });
    pieces
}

#[cfg(test)]
mod tests {
    use super::super::testutil::{clip_frames, h264_round_trip, psnr_rgb, synthetic_frame};
    use super::super::{InvisibleMark, Payload};
    use super::*;

    const P: Payload = Payload {
        project_id: 0xC0FF_EE00,
        segment: 3,
    };

    /// 2×2 box downscale of an RGBA frame with even dimensions.
    fn half(rgba: &[u8], w: u32, h: u32) -> Vec<u8> {
        let (w, h) = (w as usize, h as usize);
        let mut out = Vec::with_capacity(w * h);
        for y in (0..h).step_by(2) {
            for x in (0..w).step_by(2) {
                for c in 0..4 {
                    let at = |xx: usize, yy: usize| u32::from(rgba[(yy * w + xx) * 4 + c]);
                    let s = at(x, y) + at(x + 1, y) + at(x, y + 1) + at(x + 1, y + 1);
                    out.push(((s + 2) / 4) as u8);
                }
            }
        }
        out
    }

    fn marked(w: u32, h: u32, seed: u64, p: Payload) -> Vec<u8> {
        let mut f = synthetic_frame(w, h, seed);
        InvisibleMark::new(w, h, p).apply(&mut f).unwrap();
        f
    }

    #[test]
    fn embed_then_detect_at_several_sizes() {
        for (w, h) in [(640, 360), (360, 640), (512, 512), (960, 540)] {
            let host = synthetic_frame(w, h, 7);
            let f = marked(w, h, 7, P);
            assert!(
                psnr_rgb(&host, &f) >= 40.0,
                "{w}x{h} PSNR {}",
                psnr_rgb(&host, &f)
            );
            let ev = frame_evidence(&f, w, h).unwrap();
            assert!(ev.score() > 15.0, "{w}x{h}: score {}", ev.score());
            assert_eq!(ev.payload(), Some(P), "{w}x{h}");
            let null = frame_evidence(&host, w, h).unwrap();
            assert!(
                null.score().abs() < 4.0,
                "{w}x{h}: null score {}",
                null.score()
            );
        }
    }

    #[test]
    fn survives_half_downscale() {
        let (w, h) = (1280, 720);
        let f = half(&marked(w, h, 11, P), w, h);
        let ev = frame_evidence(&f, w / 2, h / 2).unwrap();
        assert!(ev.score() > 12.0, "score {}", ev.score());
        assert_eq!(ev.payload(), Some(P));
    }

    #[test]
    fn null_frames_are_never_detected() {
        let mut det = Detector::new();
        for i in 0..40u64 {
            let (w, h) = if i % 2 == 0 { (320, 180) } else { (256, 256) };
            let ev = frame_evidence(&synthetic_frame(w, h, 1000 + i), w, h).unwrap();
            assert!(ev.score() < 4.5, "frame {i}: {}", ev.score());
            det.push(f64::from(i as u32) / 25.0, ev);
        }
        let d = det.finish();
        assert!(!d.watermarked && d.ranges.is_empty(), "{d:?}");
        assert!(d.max_score < d.threshold);
        assert_eq!(d.threshold, THRESHOLD);
    }

    #[test]
    fn detector_finds_ranges_and_splits_adjacent_segments() {
        let (w, h) = (320, 180);
        let host = synthetic_frame(w, h, 3);
        let seg = |s: u16| Payload {
            project_id: 42,
            segment: s,
        };
        let marks = [
            InvisibleMark::new(w, h, seg(1)),
            InvisibleMark::new(w, h, seg(2)),
            InvisibleMark::new(w, h, seg(3)),
        ];
        let truth = [(20usize, 45usize, 0usize), (45, 70, 1), (85, 94, 2)];
        let mut det = Detector::new();
        for i in 0..110usize {
            let mut f = host.clone();
            // A little frame-to-frame change, like sensor noise.
            for (k, v) in f.iter_mut().enumerate().skip(i % 7).step_by(97) {
                *v = v.saturating_add((k % 3) as u8);
            }
            if let Some(&(_, _, m)) = truth.iter().find(|t| (t.0..t.1).contains(&i)) {
                marks[m].apply(&mut f).unwrap();
            }
            det.push(i as f64 / 25.0, frame_evidence(&f, w, h).unwrap());
        }
        let d = det.finish();
        assert!(d.watermarked);
        assert_eq!(d.ranges.len(), 3, "{:?}", d.ranges);
        for (r, &(s, e, m)) in d.ranges.iter().zip(&truth) {
            assert!((r.start_s - s as f64 / 25.0).abs() <= 0.2, "{r:?}");
            assert!((r.end_s - e as f64 / 25.0).abs() <= 0.2, "{r:?}");
            assert_eq!(r.payload, Some(seg(m as u16 + 1)), "{r:?}");
            assert!(r.score >= WEAK_THRESHOLD);
        }
        assert!((d.ranges[2].start_s - 85.0 / 25.0).abs() < 1e-9);
        assert!((d.ranges[2].end_s - 94.0 / 25.0).abs() < 1e-9);
    }

    #[test]
    fn a_short_dip_inside_a_segment_does_not_cut_it() {
        let (w, h) = (320, 180);
        let host = synthetic_frame(w, h, 5);
        let mark = InvisibleMark::new(w, h, P);
        let mut det = Detector::new();
        for i in 0..60usize {
            let mut f = host.clone();
            // Marked 10..50 except a 4-frame dip at 28..32.
            if (10..50).contains(&i) && !(28..32).contains(&i) {
                mark.apply(&mut f).unwrap();
            }
            det.push(i as f64 / 25.0, frame_evidence(&f, w, h).unwrap());
        }
        let d = det.finish();
        assert_eq!(d.ranges.len(), 1, "{:?}", d.ranges);
        assert!((d.ranges[0].start_s - 0.4).abs() < 1e-9 && (d.ranges[0].end_s - 2.0).abs() < 1e-9);
        assert_eq!(d.ranges[0].payload, Some(P));
    }

    #[test]
    fn a_fading_copy_after_the_end_is_trimmed() {
        // Synthetic scores like a codec's: 12 inside, then a long copy at half strength.
        let ev = |z: f32| FrameEvidence {
            corr: z * 10.0,
            norm: 10.0,
            soft: Vec::new(),
        };
        let mut det = Detector::new();
        for i in 0..90usize {
            let z = match i {
                0..=9 => 0.3,
                10..=27 => 12.0 + (i % 3) as f32 * 0.5,
                28..=29 => 6.5, // B-frames and skips
                30..=79 => 5.5,
                _ => 1.0,
            };
            det.push(i as f64 / 30.0, ev(z));
        }
        let d = det.finish();
        assert_eq!(d.ranges.len(), 1, "{:?}", d.ranges);
        let r = &d.ranges[0];
        assert!((r.start_s - 10.0 / 30.0).abs() < 1e-9, "{r:?}");
        assert!((r.end_s - 28.0 / 30.0).abs() < 1e-9, "{r:?}");
        assert_eq!(r.payload, None);
    }

    #[test]
    fn bad_sizes() {
        assert!(matches!(
            frame_evidence(&[0u8; 10], 2, 2),
            Err(WatermarkError::SizeMismatch {
                got: 10,
                expected: 16,
                ..
            })
        ));
        let msg = frame_evidence(&[0u8; 10], 2, 2).unwrap_err().to_string();
        assert_eq!(msg, "frame is 10 bytes, expected 16 for 2x2 RGBA");
        assert_eq!(frame_evidence(&[0u8; 400], 10, 10).unwrap().score(), 0.0);
        assert_eq!(frame_evidence(&[], 0, 0).unwrap().score(), 0.0);
        let flat = vec![77u8; 320 * 180 * 4];
        assert!(frame_evidence(&flat, 320, 180).unwrap().score().abs() < 0.01);
        let mut det = Detector::new();
        det.push(f64::NAN, FrameEvidence::none());
        assert!(det.is_empty());
        assert!(!det.finish().watermarked);
    }

    #[test]
    fn area_spans_cover_every_pixel_once() {
        for (pixels, cells) in [(540, 64), (1920, 114), (100, 64), (64, 64), (257, 3)] {
            let mut cover = vec![0f32; pixels];
            for s in spans(pixels, cells) {
                for p in s.full.clone() {
                    cover[p] += 1.0;
                }
                for (p, w) in s.edges.iter().flatten() {
                    cover[*p] += w;
                }
            }
            assert!(
                cover.iter().all(|c| (c - 1.0).abs() < 1e-5),
                "{pixels}/{cells}"
            );
        }
    }

    /// Real footage: marked frames of clip-c survive half-scale + H.264 CRF 28; unmarked real
    /// frames of every clip stay far below the threshold.
    #[test]
    fn real_frames_marked_and_null() {
        let (w, h) = (512, 512);
        let Some(frames) = clip_frames("clip-c.mp4", 2.0, 10, w, h) else {
            return;
        };
        let mark = InvisibleMark::new(w, h, P);
        let mut marked = frames.clone();
        for f in &mut marked {
            mark.apply(f).unwrap();
        }
        for (a, b) in frames.iter().zip(&marked) {
            assert!(psnr_rgb(a, b) >= 40.0, "PSNR {}", psnr_rgb(a, b));
        }
        let Some(attacked) = h264_round_trip(&marked, w, h, 28, w / 2, h / 2) else {
            eprintln!("skipping: ffmpeg/libx264 round trip failed");
            return;
        };
        let mut det = Detector::new();
        for (i, f) in attacked.iter().enumerate() {
            let ev = frame_evidence(f, w / 2, h / 2).unwrap();
            assert!(ev.score() > FRAME_THRESHOLD, "frame {i}: {}", ev.score());
            det.push(i as f64 / 25.0, ev);
        }
        let d = det.finish();
        assert_eq!(d.ranges.len(), 1, "{d:?}");
        assert_eq!(d.ranges[0].payload, Some(P));
        for (clip, cw, ch) in [
            ("clip-a.mp4", 540, 960),
            ("clip-b.mp4", 256, 256),
            ("clip-c.mp4", 512, 512),
            ("clip-d.mp4", 160, 160),
            ("clip-e.mpg", 360, 288),
        ] {
            let Some(frames) = clip_frames(clip, 1.0, 3, cw, ch) else {
                continue;
            };
            for f in &frames {
                let z = frame_evidence(f, cw, ch).unwrap().score();
                assert!(z < 4.5, "{clip}: null score {z}");
            }
        }
    }
}
