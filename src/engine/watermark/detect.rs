//! Detection of the invisible mark from pixels alone: per-frame evidence from any RGBA8 frame
//! of any size, and a [`Detector`] that accumulates it over time into synthesized ranges with
//! their payloads. All mark versions are looked for: v3 (every export since issue 26's fourth
//! session: a synchronised periodic tile of 32 × 32 cells), v2 (the same with 16 × 16 cells and
//! its own key) and v1 (normalized-coordinate grid, older exports).
//!
//! **v2 and v3, per frame** ([`super::sync`]): luma is sampled at half-cell steps for each of
//! the [`N_SCALES`] cell sizes, high-passed, normalized by its local RMS and folded modulo the
//! v3 tile period (the v2 tile is the sum of its quadrants). **Over time**: the [`Detector`]
//! sums folded tiles over windows of frames (temporal integration: codec noise and motion
//! average out, the mark adds up), and for a window `W` and hypothesis `h` (version, scale,
//! cyclic half-cell shift; `H` = [`sync::HYPOTHESES`] of them) the pilot gives
//! `z(W, h) = Σ p·t / √Σ t²`.
//!
//! **Why the threshold is principled.** The pilot chips `p` are independent ±1 signs, and
//! for a fixed window and hypothesis the tile values `t` of an unmarked video do not depend
//! on them, so `z(W, h)` is a Rademacher sum with coefficients of unit norm, whatever the
//! content. Bentkus & Dzindzalieta (Bernoulli 21(2), 2015) bound its tail by the Gaussian's
//! times a constant: `P(z ≥ τ) ≤ c·Q(τ) ≤ c·φ(τ)/τ` with `c = 1/(4·Q(√2)) ≈ 3.18` (`Q` the
//! standard normal tail, `φ` its density). A reported range is made of windows that each
//! passed on their own, and the windows scored are of [`WINDOWS`] lengths starting at every
//! multiple of half their length (plus the trailing one of each length): fewer than `2n + 5`
//! for a video of `n` frames. With `H` = 30·(1024 + 4096) = 153,600 hypotheses (v2 and v3)
//! the union bound gives `P(any false range) ≤ (2n + 5) · H · c·φ(τ)/τ`. For `n = 10⁶` frames
//! (9 h at 30 fps), [`THRESHOLD`] = 8.8 keeps that below 10⁻⁶ (`≈ 6.8·10⁻⁷`; 8.6 with v2's
//! 30·1024 hypotheses alone). A window scoring at least [`WEAK_THRESHOLD`] = 7.5 is also
//! accepted when its payload decodes with a valid CRC-16 (the payload chips are independent
//! of the pilot's, chance 2⁻¹⁶): `≈ 4.8·10⁻⁷`. The unit test
//! `threshold_follows_from_the_stated_probability` checks these numbers.
//!
//! **v1** as before: a range's score `Σ corr / Σ norm` is at most its largest frame `z`, one
//! hypothesis, so `P ≤ n·exp(-τ₁²/2)` with `τ₁` = 7.5 (6.0 with a valid CRC): below 10⁻⁶ for
//! 10⁶ frames. v1 scores are reported multiplied by `THRESHOLD / 7.5`, so that one threshold
//! reads both. Both versions together: below 2·10⁻⁶ per 9 h of video.
//!
//! Must not look at metadata, audio or anything but the pixels it is given, and must not
//! decide per frame: decisions are made in [`Detector::finish`].

use serde::{Deserialize, Serialize};

use super::ecc::{self, CODED_BITS};
use super::fold;
use super::grid::{cell_means, residual, Grid, Layout, NORM_FLOOR_PER_CELL, PILOT};
use super::sync::{self, Hypothesis, FOLDED, FOLD_VALUES, N_SCALES};
use super::{check_size, DetectedRange, Detection, Payload, WatermarkError};

/// A range is accepted at this score without a payload (see the module doc).
pub const THRESHOLD: f32 = 8.8;
/// A range is accepted at this score when its payload passes the CRC.
pub const WEAK_THRESHOLD: f32 = 7.5;
/// The v1 mark's thresholds on its own scale.
const V1_THRESHOLD: f32 = 7.5;
const V1_WEAK_THRESHOLD: f32 = 6.0;
/// v1 scores are multiplied by this for reports.
const V1_SCALE: f32 = THRESHOLD / V1_THRESHOLD;
/// Bentkus & Dzindzalieta's constant: `P(Σ aᵢεᵢ ≥ τ) ≤ c·Q(τ)` for Rademacher `εᵢ` and
/// `Σ aᵢ² ≤ 1` (`c = 1/(4·Q(√2))`, `Q` the standard normal tail).
#[cfg(test)]
const RADEMACHER_C: f64 = 3.178_655_6;

/// Upper bound of the chance that one unmarked window scores at least `tau` at one hypothesis
/// (`tau > 0`): `c·φ(τ)/τ`, with `φ(τ)/τ ≥ Q(τ)` (Mills' ratio).
#[cfg(test)]
fn rademacher_tail_bound(tau: f64) -> f64 {
    let density = (-tau * tau / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt();
    RADEMACHER_C * density / tau
}
/// v1 frames at or above this per-frame score seed candidate ranges.
const FRAME_THRESHOLD: f32 = 4.0;
/// A v2 window whose best score reaches this keeps its frames' tiles for the edges of the
/// range in [`Detector::finish`].
const SEED: f32 = 5.5;
/// The decision family of v2 windows: these lengths (frames), each starting at every
/// multiple of half its length (every frame for length 1), plus the trailing window of each
/// length: fewer than `2n + 5` windows in `n` frames.
const WINDOWS: [usize; 5] = [1, 4, 16, 64, 256];
/// Frames whose v2 tiles stay in memory until no window can use them.
const RING: usize = 256;
/// Candidate frames this close (seconds) are joined into one range.
const MAX_GAP_S: f64 = 0.2;
/// A range ends where the score drops below this fraction of its recent level (see [`trim`]).
const TRIM_FRACTION: f32 = 0.6;
/// Frames that make up that recent level.
const TRIM_WINDOW: usize = 6;
/// A drop is only an end if the run never comes back to this fraction of that level (a dip
/// inside a segment recovers; a codec's fading copy after it does not).
const RECOVER_FRACTION: f32 = 0.85;
/// Window (frames) of the sliding payload decode that splits adjacent segments (v1).
const SPLIT_WINDOW: usize = 9;
/// Half-widths (frames) tried, in order, for the smoothing of v2 per-frame scores before
/// trimming, until the median smoothed score reaches [`CLEAR_LEVEL`].
const SMOOTHING: [usize; 6] = [0, 1, 2, 3, 5, 8];
const CLEAR_LEVEL: f32 = 4.0;

/// Evidence for the mark in one frame: the v1 pilot correlation and soft bits (about 600
/// bytes), and the folded tiles of every scale (480 KB; a [`Detector`] keeps them only for
/// frames that may belong to a range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameEvidence {
    /// v1 pilot correlation `Σ r·p`.
    corr: f32,
    /// v1 `√Σ r²` over the pilot cells.
    norm: f32,
    /// v1 per code bit: `Σ r·chip` over its cells (empty when not kept).
    soft: Vec<f32>,
    /// v2 folded tiles, scale-major (empty when the frame is too small).
    tiles: Vec<f32>,
    /// v2 best score over all hypotheses, and that hypothesis.
    best: f32,
    #[serde(skip)]
    hyp: Option<Hypothesis>,
}

impl FrameEvidence {
    /// Evidence of a frame that cannot carry a mark (too small, blank).
    pub fn none() -> Self {
        Self {
            corr: 0.0,
            norm: 0.0,
            soft: Vec::new(),
            tiles: Vec::new(),
            best: 0.0,
            hyp: None,
        }
    }

    fn v1_score(&self) -> f32 {
        if self.norm > 0.0 {
            self.corr / self.norm
        } else {
            0.0
        }
    }

    /// The per-frame score on [`THRESHOLD`]'s scale: the larger of the v2 best score over all
    /// hypotheses and the scaled v1 pilot score (unmarked frames: mostly below 5).
    pub fn score(&self) -> f32 {
        self.best.max(V1_SCALE * self.v1_score())
    }

    /// The payload decoded from this frame alone, if its CRC matches (v2 at the frame's best
    /// hypothesis, else v1).
    pub fn payload(&self) -> Option<Payload> {
        self.hyp
            .and_then(|h| ecc::decode(&sync::soft_at(&self.tiles, h)))
            .or_else(|| ecc::decode(&self.soft))
    }
}

/// Per-frame evidence from any RGBA8 frame of any size (about 5 ms for 576×1024).
/// `Err` only when the buffer does not match `width`×`height`.
pub fn frame_evidence(
    rgba: &[u8],
    width: u32,
    height: u32,
) -> Result<FrameEvidence, WatermarkError> {
    check_size(rgba.len(), width, height)?;
    let mut ev = FrameEvidence::none();
    if let Some(grid) = Grid::for_frame(width, height) {
        let (w, h) = (width as usize, height as usize);
        if w >= grid.nx && h >= grid.ny {
            let cells = cell_means(rgba, w, h, grid);
            let r = residual(&cells, grid);
            let (corr, norm, soft) = v1_evidence(&r.value, &Layout::get(grid));
            ev.corr = corr;
            ev.norm = norm;
            ev.soft = soft;
        }
    }
    if let Some(tiles) = fold::fold_frame(rgba, width, height) {
        let (h, z) = sync::search(&tiles);
        ev.best = z;
        ev.hyp = Some(h);
        ev.tiles = tiles;
    }
    Ok(ev)
}

/// v1 pilot correlation, norm and soft bits of a weighted residual.
fn v1_evidence(r: &[f32], layout: &Layout) -> (f32, f32, Vec<f32>) {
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
    (corr as f32, norm as f32, soft)
}

/// Folded tiles stored at 8 bits (per scale: a factor and 4096 values), dequantized when
/// summed; the rounding is far below the tiles' own noise.
#[derive(Debug)]
struct Packed {
    factor: [f32; N_SCALES],
    q: Box<[i8]>,
}

impl Packed {
    fn new(tiles: &[f32]) -> Self {
        let mut factor = [0f32; N_SCALES];
        let mut q = vec![0i8; FOLDED];
        for ((f, t), out) in factor
            .iter_mut()
            .zip(tiles.chunks_exact(FOLD_VALUES))
            .zip(q.chunks_exact_mut(FOLD_VALUES))
        {
            let max = t.iter().fold(0f32, |m, v| m.max(v.abs()));
            *f = if max > 0.0 { max / 127.0 } else { 0.0 };
            if *f > 0.0 {
                for (o, v) in out.iter_mut().zip(t) {
                    *o = (v / *f).round().clamp(-127.0, 127.0) as i8;
                }
            }
        }
        Self {
            factor,
            q: q.into_boxed_slice(),
        }
    }

    fn add_to(&self, sum: &mut [f32]) {
        for ((s, q), f) in sum
            .chunks_exact_mut(FOLD_VALUES)
            .zip(self.q.chunks_exact(FOLD_VALUES))
            .zip(self.factor)
        {
            for (a, &b) in s.iter_mut().zip(q) {
                *a += f * f32::from(b);
            }
        }
    }

    fn tiles(&self) -> Vec<f32> {
        let mut t = vec![0f32; FOLDED];
        self.add_to(&mut t);
        t
    }
}

/// A v2 frame inside the detector: its time, its tiles while they may be needed.
#[derive(Debug)]
struct V2Frame {
    time_s: f64,
    tiles: Option<Packed>,
    keep: bool,
}

/// A window of the decision family that reached [`WEAK_THRESHOLD`].
#[derive(Debug, Clone, Copy)]
struct Hit {
    start: usize,
    end: usize,
    h: Hypothesis,
    z: f32,
    payload: Option<Payload>,
}

/// Accumulates per-frame evidence in time order and decides.
#[derive(Debug, Default)]
pub struct Detector {
    /// v1 evidence per frame (v2 tiles stripped).
    frames: Vec<(f64, FrameEvidence)>,
    v2: Vec<V2Frame>,
    hits: Vec<Hit>,
    /// Highest v2 score computed (frames and windows).
    v2_max: f32,
}

/// A candidate range over `frames[start..end]`.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: usize,
    end: usize,
}

impl Detector {
    /// An empty detector.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one frame's evidence. Frames must come in time order for the v2 windows (as
    /// `retake verify` pushes them); v1 frames may come slightly out of order.
    pub fn push(&mut self, time_s: f64, mut evidence: FrameEvidence) {
        if !time_s.is_finite() {
            return;
        }
        let tiles = std::mem::take(&mut evidence.tiles);
        let own = evidence.hyp.map(|h| (h, evidence.best));
        if evidence.v1_score() < FRAME_THRESHOLD || evidence.soft.len() != CODED_BITS {
            evidence.soft = Vec::new();
        }
        self.frames.push((time_s, evidence));
        let idx = self.v2.len();
        self.v2.push(V2Frame {
            time_s,
            tiles: (tiles.len() == FOLDED).then(|| Packed::new(&tiles)),
            keep: false,
        });
        for len in WINDOWS {
            let step = (len / 2).max(1);
            if (idx + 1).is_multiple_of(step) && idx + 1 >= len {
                self.window(idx + 1 - len, idx + 1, if len == 1 { own } else { None });
            }
        }
        if idx >= RING {
            let old = &mut self.v2[idx - RING];
            if !old.keep {
                old.tiles = None;
            }
        }
    }

    /// Scores the window `v2[start..end]` at its best hypothesis; records it when it reaches
    /// [`WEAK_THRESHOLD`] and keeps its frames' tiles when it reaches [`SEED`].
    fn window(&mut self, start: usize, end: usize, known: Option<(Hypothesis, f32)>) {
        let mut sum = vec![0f32; FOLDED];
        for f in &self.v2[start..end] {
            match &f.tiles {
                Some(t) => t.add_to(&mut sum),
                None => return,
            }
        }
        let (h, z) = known.unwrap_or_else(|| sync::search(&sum));
        self.v2_max = self.v2_max.max(z);
        if z >= SEED {
            for f in &mut self.v2[start..end] {
                f.keep = true;
            }
        }
        if z >= WEAK_THRESHOLD {
            let payload = ecc::decode(&sync::soft_at(&sum, h));
            self.hits.push(Hit {
                start,
                end,
                h,
                z,
                payload,
            });
        }
    }

    /// Frames pushed so far.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was pushed.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Decides: v2 ranges from the accepted windows, then v1 ranges (those not overlapping a
    /// v2 range), each accepted by [`THRESHOLD`] or by [`WEAK_THRESHOLD`] plus a valid CRC.
    pub fn finish(mut self) -> Detection {
        // The trailing window of each length that did not complete (at most one per length).
        let n = self.v2.len();
        for len in WINDOWS {
            let step = (len / 2).max(1);
            if n > 0 && !n.is_multiple_of(step) {
                self.window(n.saturating_sub(len), n, None);
            }
        }
        self.frames.sort_by(|a, b| a.0.total_cmp(&b.0));
        let dt = frame_duration(&self.frames);
        let mut ranges = v2_ranges(&self.v2, &self.hits, dt);
        let (v1, v1_max) = v1_ranges(&self.frames, dt);
        for r in v1 {
            if !ranges
                .iter()
                .any(|o| r.start_s < o.end_s && o.start_s < r.end_s)
            {
                ranges.push(r);
            }
        }
        ranges.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
        let max_score = self.v2_max.max(V1_SCALE * v1_max);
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

/// v2 ranges: the accepted windows (score ≥ [`THRESHOLD`], or ≥ [`WEAK_THRESHOLD`] with a
/// valid payload) merged where they overlap or nearly touch, then trimmed to where the
/// smoothed per-frame pilot at the range's hypothesis stays up.
fn v2_ranges(frames: &[V2Frame], hits: &[Hit], dt: f64) -> Vec<DetectedRange> {
    let mut accepted: Vec<Hit> = hits
        .iter()
        .filter(|h| h.z >= THRESHOLD || h.payload.is_some())
        .copied()
        .collect();
    accepted.sort_by_key(|h| (h.start, h.end));
    let mut groups: Vec<(Run, Vec<Hit>)> = Vec::new();
    for hit in accepted {
        match groups.last_mut() {
            Some((run, members))
                if hit.start <= run.end
                    || frames[hit.start].time_s - frames[run.end - 1].time_s
                        <= MAX_GAP_S + 1e-6 =>
            {
                run.end = run.end.max(hit.end);
                members.push(hit);
            }
            _ => groups.push((
                Run {
                    start: hit.start,
                    end: hit.end,
                },
                vec![hit],
            )),
        }
    }
    let mut ranges = Vec::new();
    for (run, members) in groups {
        let Some(best) = members.iter().max_by(|a, b| a.z.total_cmp(&b.z)) else {
            continue;
        };
        let h = best.h;
        // Per-frame pilot at the range's hypothesis (frames whose tiles were kept).
        let per: Vec<Option<(f64, f64)>> = frames[run.start..run.end]
            .iter()
            .map(|f| f.tiles.as_ref().map(|t| sync::pilot_of(&t.tiles(), h)))
            .collect();
        let n = per.len();
        // The least smoothing (half-width in frames) at which the per-frame level is clear of
        // the unmarked spread (about ±1): sharp edges on strong marks, steady ones on weak.
        let smoothed = |k: usize| -> Vec<f32> {
            (0..n)
                .map(|i| {
                    let (a, b) = (i.saturating_sub(k), (i + k + 1).min(n));
                    let (c, q) = per[a..b]
                        .iter()
                        .flatten()
                        .fold((0.0, 0.0), |acc, p| (acc.0 + p.0, acc.1 + p.1.sqrt()));
                    if q > 0.0 {
                        (c / q) as f32
                    } else {
                        0.0
                    }
                })
                .collect()
        };
        let mut smooth = smoothed(0);
        for k in SMOOTHING {
            smooth = smoothed(k);
            if median(&smooth) >= CLEAR_LEVEL {
                break;
            }
        }
        let piece = trim(&smooth, Run { start: 0, end: n }).unwrap_or(Run { start: 0, end: n });
        let (start, end) = (run.start + piece.start, run.start + piece.end);
        let mut soft = vec![0f32; CODED_BITS];
        for f in &frames[start..end] {
            if let Some(t) = &f.tiles {
                for (s, v) in soft.iter_mut().zip(sync::soft_at(&t.tiles(), h)) {
                    *s += v;
                }
            }
        }
        let payload = ecc::decode(&soft).or_else(|| {
            members
                .iter()
                .filter(|m| m.payload.is_some())
                .max_by(|a, b| a.z.total_cmp(&b.z))
                .and_then(|m| m.payload)
        });
        ranges.push(DetectedRange {
            start_s: frames[start].time_s,
            end_s: frames[end - 1].time_s + dt,
            payload,
            score: best.z,
        });
    }
    ranges
}

/// Pieces of `start..end` cut halfway between windows whose payloads differ.
fn cut_at_changes(marks: &[(usize, Payload)], start: usize, end: usize) -> Vec<Run> {
    let mut pieces = Vec::new();
    let mut from = start;
    for pair in marks.windows(2) {
        let ((c0, p0), (c1, p1)) = (pair[0], pair[1]);
        if p0 != p1 {
            let cut = (c0 + c1).div_ceil(2);
            if cut > from && cut < end {
                pieces.push(Run {
                    start: from,
                    end: cut,
                });
                from = cut;
            }
        }
    }
    pieces.push(Run { start: from, end });
    pieces
}

/// v1 ranges and the highest v1 frame score (v1 scale).
fn v1_ranges(frames: &[(f64, FrameEvidence)], dt: f64) -> (Vec<DetectedRange>, f32) {
    let max_score = frames
        .iter()
        .map(|(_, e)| e.v1_score())
        .fold(f32::NEG_INFINITY, f32::max);
    let mut ranges = Vec::new();
    for run in candidate_runs(frames) {
        for piece in split_by_payload(frames, &run) {
            let z: Vec<f32> = frames[piece.start..piece.end]
                .iter()
                .map(|(_, e)| e.v1_score())
                .collect();
            let Some(local) = trim(
                &z,
                Run {
                    start: 0,
                    end: z.len(),
                },
            ) else {
                continue;
            };
            let piece = Run {
                start: piece.start + local.start,
                end: piece.start + local.end,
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
            let accepted =
                score >= V1_THRESHOLD || (score >= V1_WEAK_THRESHOLD && payload.is_some());
            if accepted {
                ranges.push(DetectedRange {
                    start_s: slice[0].0,
                    end_s: slice[slice.len() - 1].0 + dt,
                    payload,
                    score: V1_SCALE * score,
                });
            }
        }
    }
    (ranges, max_score)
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

/// Runs of v1 frames scoring at least [`FRAME_THRESHOLD`], joined across gaps up to
/// [`MAX_GAP_S`].
fn candidate_runs(frames: &[(f64, FrameEvidence)]) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (i, (t, e)) in frames.iter().enumerate() {
        if e.v1_score() < FRAME_THRESHOLD {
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

/// Finds where a run of per-frame scores `z[run]` really starts and ends. After a marked
/// stretch a codec keeps copying the marked reference in static areas (and B-frames borrow it
/// just before), so the score falls to about half rather than to zero. From the run's
/// strongest point (5-frame median), the range grows outwards while the next frames stay
/// above [`TRIM_FRACTION`] of the level of the last [`TRIM_WINDOW`] frames already inside; it
/// stops at a sustained drop (3 frames) after which the run never recovers to
/// [`RECOVER_FRACTION`] of that level.
fn trim(all: &[f32], run: Run) -> Option<Run> {
    let z = all.get(run.start..run.end)?;
    let n = z.len();
    if n < 3 {
        return (n > 0).then_some(run);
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

/// Splits a v1 run where consecutive sliding windows decode to different valid payloads (two
/// synthesized segments back to back).
fn split_by_payload(frames: &[(f64, FrameEvidence)], run: &Run) -> Vec<Run> {
    let len = run.end - run.start;
    if len < 2 * SPLIT_WINDOW {
        return vec![*run];
    }
    let stride = (SPLIT_WINDOW / 3).max(1);
    let mut marks: Vec<(usize, Payload)> = Vec::new();
    let mut s = run.start;
    while s + SPLIT_WINDOW <= run.end {
        if let Some(p) = ecc::decode(&sum_soft(&frames[s..s + SPLIT_WINDOW])) {
            marks.push((s + SPLIT_WINDOW / 2, p));
        }
        s += stride;
    }
    cut_at_changes(&marks, run.start, run.end)
}

const _: () = assert!(N_SCALES > 0);
// [`THRESHOLD`] and [`WEAK_THRESHOLD`] are derived for this many hypotheses (module doc):
// a change of the search must derive them again.
const _: () = assert!(sync::HYPOTHESES == 153_600);

#[cfg(test)]
mod tests {
    use super::super::testutil::{
        blur3, clip_frames, crop, h264_round_trip, half, jitter, levels, psnr_rgb, synthetic_frame,
    };
    use super::super::v1::MarkV1;
    use super::super::{InvisibleMark, Payload};
    use super::*;

    const P: Payload = Payload {
        project_id: 0xC0FF_EE00,
        segment: 3,
    };

    /// `n` frames of a static host with a little per-frame noise, frames `marked` marked.
    fn clip(w: u32, h: u32, n: usize, marked: std::ops::Range<usize>) -> Vec<Vec<u8>> {
        let host = synthetic_frame(w, h, 7);
        let mark = InvisibleMark::new(w, h, P);
        (0..n)
            .map(|i| {
                let mut f = host.clone();
                jitter(&mut f, i as u64, 2);
                if marked.contains(&i) {
                    mark.apply(&mut f).unwrap();
                }
                f
            })
            .collect()
    }

    /// Detection over `frames` (each `w`×`h`) at 25 fps.
    fn detect(frames: &[Vec<u8>], w: u32, h: u32) -> Detection {
        let mut det = Detector::new();
        for (i, f) in frames.iter().enumerate() {
            det.push(i as f64 / 25.0, frame_evidence(f, w, h).unwrap());
        }
        det.finish()
    }

    /// Share of `[a, b)` (seconds) covered by the detected ranges.
    fn covered(d: &Detection, a: f64, b: f64) -> f64 {
        let hit: f64 = d
            .ranges
            .iter()
            .map(|r| (r.end_s.min(b) - r.start_s.max(a)).max(0.0))
            .sum();
        hit / (b - a)
    }

    #[test]
    fn threshold_follows_from_the_stated_probability() {
        // (2n + 5) windows × H hypotheses × c·φ(τ)/τ ≤ 10⁻⁶ for n = 10⁶ frames.
        let windows = 2.0 * 1e6 + 5.0;
        let h = sync::HYPOTHESES as f64;
        let tail = |t: f32| rademacher_tail_bound(f64::from(t));
        assert!(windows * h * tail(THRESHOLD) <= 1e-6);
        assert!(windows * h * tail(WEAK_THRESHOLD) / 65536.0 <= 0.5e-6);
        // The v2 budget is no larger than the Hoeffding thresholds' (8.8, 7.5) was.
        let hoeffding = |t: f64| (-t * t / 2.0).exp();
        assert!(
            windows * h * (tail(THRESHOLD) + tail(WEAK_THRESHOLD) / 65536.0)
                <= windows * h * (hoeffding(8.8) + hoeffding(7.5) / 65536.0)
        );
        let v1_tail = |t: f32| hoeffding(f64::from(t));
        assert!(1e6 * v1_tail(V1_THRESHOLD) <= 1e-6);
        assert!(1e6 * v1_tail(V1_WEAK_THRESHOLD) / 65536.0 <= 1e-6);
        // And not needlessly high: 0.1 lower would break the bound.
        assert!(windows * h * tail(THRESHOLD - 0.1) > 1e-6);
        // The bound is a bound: above the Gaussian tail itself (Q(8.6) ≈ 3.99·10⁻¹⁸ by the
        // asymptotic series), and c is 1/(4·Q(√2)) with Q(√2) ≈ 0.0786496.
        assert!(tail(8.6) >= 3.178 * 3.99e-18 && tail(8.6) < 3.2 * 4.1e-18);
        assert!((1.0 / (4.0 * 0.078_649_6) - RADEMACHER_C).abs() < 1e-4);
    }

    #[test]
    fn embed_then_detect_at_several_sizes() {
        for (w, h) in [(512, 512), (640, 360), (360, 640), (256, 256)] {
            let frames = clip(w, h, 14, 3..11);
            let d = detect(&frames, w, h);
            assert_eq!(d.ranges.len(), 1, "{w}x{h}: {d:?}");
            let r = &d.ranges[0];
            assert!(r.score >= THRESHOLD, "{w}x{h}: {r:?}");
            assert!(
                covered(&d, 3.0 / 25.0, 11.0 / 25.0) >= 0.99,
                "{w}x{h}: {r:?}"
            );
            assert!(
                r.start_s >= 2.0 / 25.0 - 1e-9 && r.end_s <= 12.0 / 25.0 + 1e-9,
                "{r:?}"
            );
            let host = synthetic_frame(w, h, 7);
            let null = frame_evidence(&host, w, h).unwrap();
            assert!(null.score() < 6.5, "{w}x{h}: null score {}", null.score());
        }
    }

    /// v2 exports verify: those with the first v2 amplitudes (before the pilot got more of
    /// the energy) and those with the last v2 weights (16-cell tile, v2 key), next to v3.
    #[test]
    fn first_v2_exports_still_verify() {
        let v2 = [sync::Weights::FIRST, sync::Weights::NOW];
        for ((w, h), weights) in [(256u32, 256u32), (512, 512)]
            .into_iter()
            .flat_map(|s| v2.into_iter().map(move |w| (s, w)))
        {
            let host = synthetic_frame(w, h, 7);
            let mark = InvisibleMark::with_weights(w, h, P, weights, sync::Version::V2);
            let frames: Vec<Vec<u8>> = (0..14usize)
                .map(|i| {
                    let mut f = host.clone();
                    jitter(&mut f, i as u64, 2);
                    if (3..11).contains(&i) {
                        mark.apply(&mut f).unwrap();
                    }
                    f
                })
                .collect();
            let d = detect(&frames, w, h);
            assert_eq!(d.ranges.len(), 1, "{w}x{h}: {d:?}");
            assert!(d.ranges[0].score >= THRESHOLD, "{w}x{h}: {d:?}");
            assert!(
                covered(&d, 3.0 / 25.0, 11.0 / 25.0) >= 0.99,
                "{w}x{h}: {d:?}"
            );
        }
    }

    /// A 10 % crop of a 256² export at half scale is 102 px: still sampled (2-px cells), and
    /// the marked frames are found.
    #[test]
    fn small_crops_at_half_scale_are_sampled() {
        let (w, h) = (256u32, 256u32);
        let frames = clip(w, h, 14, 2..12);
        let attacked: Vec<Vec<u8>> = frames
            .iter()
            .map(|f| half(&crop(f, w, 26, 26, 204, 204), 204, 204))
            .collect();
        let d = detect(&attacked, 102, 102);
        eprintln!("crop + half at 102²: {d:?}");
        assert!(covered(&d, 2.0 / 25.0, 12.0 / 25.0) >= 0.99, "{d:?}");
        assert!(fold::fold_frame(&vec![0u8; 95 * 95 * 4], 95, 95).is_none());
    }

    /// Each attack simulated on the buffers: the marked frames are still found.
    #[test]
    fn survives_crop_scale_levels_and_blur() {
        let (w, h) = (512u32, 512u32);
        let frames = clip(w, h, 14, 2..12);
        type Attack = Box<dyn Fn(&[u8]) -> (Vec<u8>, u32, u32)>;
        let attacks: Vec<(&str, Attack)> = vec![
            (
                "crop 10 % per side",
                Box::new(move |f| (crop(f, w, 51, 51, 410, 410), 410, 410)),
            ),
            (
                "asymmetric crop",
                Box::new(move |f| (crop(f, w, 10, 51, 435, 461), 435, 461)),
            ),
            (
                "half scale",
                Box::new(move |f| (half(f, w, h), w / 2, h / 2)),
            ),
            (
                "brightness +20 %",
                Box::new(move |f| (levels(f, 1.0, 51.0), w, h)),
            ),
            (
                "brightness -20 %",
                Box::new(move |f| (levels(f, 1.0, -51.0), w, h)),
            ),
            (
                "contrast 0.8",
                Box::new(move |f| (levels(f, 0.8, 0.0), w, h)),
            ),
            (
                "contrast 1.2",
                Box::new(move |f| (levels(f, 1.2, 0.0), w, h)),
            ),
            ("3x3 blur", Box::new(move |f| (blur3(f, w, h), w, h))),
        ];
        for (name, attack) in &attacks {
            let mut det = Detector::new();
            for (i, f) in frames.iter().enumerate() {
                let (g, gw, gh) = attack(f);
                det.push(i as f64 / 25.0, frame_evidence(&g, gw, gh).unwrap());
            }
            let d = det.finish();
            let share = covered(&d, 2.0 / 25.0, 12.0 / 25.0);
            assert!(share >= 0.99, "{name}: {share:.2} found, {d:?}");
        }
    }

    #[test]
    fn v1_files_still_verify() {
        let (w, h) = (320u32, 180u32);
        let host = synthetic_frame(w, h, 3);
        let mark = MarkV1::new(w, h, P);
        let mut det = Detector::new();
        for i in 0..30usize {
            let mut f = host.clone();
            jitter(&mut f, i as u64, 1);
            if (8..24).contains(&i) {
                mark.apply(&mut f).unwrap();
            }
            det.push(i as f64 / 25.0, frame_evidence(&f, w, h).unwrap());
        }
        let d = det.finish();
        assert_eq!(d.ranges.len(), 1, "{d:?}");
        let r = &d.ranges[0];
        assert_eq!(r.payload, Some(P));
        assert!(r.score >= THRESHOLD, "{r:?}");
        assert!((r.start_s - 8.0 / 25.0).abs() < 0.1 && (r.end_s - 24.0 / 25.0).abs() < 0.1);
    }

    #[test]
    fn null_frames_are_never_detected() {
        let mut det = Detector::new();
        let mut rng = super::super::prng::SplitMix64::new(77);
        for i in 0..48u64 {
            let (w, h) = match i % 3 {
                0 => (320, 180),
                1 => (256, 256),
                _ => (512, 512),
            };
            let f: Vec<u8> = match i % 4 {
                0 => (0..w * h * 4).map(|_| rng.next_u64() as u8).collect(),
                1 => vec![(i * 5) as u8; (w * h * 4) as usize],
                _ => synthetic_frame(w, h, 1000 + i),
            };
            let ev = frame_evidence(&f, w, h).unwrap();
            assert!(ev.score() < 6.5, "frame {i}: {}", ev.score());
            det.push(i as f64 / 25.0, ev);
        }
        let d = det.finish();
        assert!(!d.watermarked && d.ranges.is_empty(), "{d:?}");
        assert!(d.max_score < d.threshold);
        assert_eq!(d.threshold, THRESHOLD);
    }

    #[test]
    fn v1_detector_finds_ranges_and_splits_adjacent_segments() {
        let (w, h) = (320, 180);
        let host = synthetic_frame(w, h, 3);
        let seg = |s: u16| Payload {
            project_id: 42,
            segment: s,
        };
        let marks = [
            MarkV1::new(w, h, seg(1)),
            MarkV1::new(w, h, seg(2)),
            MarkV1::new(w, h, seg(3)),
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
    fn v1_a_short_dip_inside_a_segment_does_not_cut_it() {
        let (w, h) = (320, 180);
        let host = synthetic_frame(w, h, 5);
        let mark = MarkV1::new(w, h, P);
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
            tiles: Vec::new(),
            best: 0.0,
            hyp: None,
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

    /// Real footage: marked frames of clip-c survive half-scale + H.264 CRF 28; unmarked real
    /// frames of every clip stay far below the threshold.
    #[test]
    fn real_frames_marked_and_null() {
        let (w, h) = (512, 512);
        let Some(frames) = clip_frames("clip-c.mp4", 2.0, 12, w, h) else {
            return;
        };
        let mark = InvisibleMark::new(w, h, P);
        let mut marked = frames.clone();
        for f in &mut marked {
            mark.apply(f).unwrap();
        }
        for (a, b) in frames.iter().zip(&marked) {
            assert!(psnr_rgb(a, b) >= 42.0, "PSNR {}", psnr_rgb(a, b));
        }
        let Some(attacked) = h264_round_trip(&marked, w, h, 28, w / 2, h / 2) else {
            eprintln!("skipping: ffmpeg/libx264 round trip failed");
            return;
        };
        let d = detect(&attacked, w / 2, h / 2);
        assert_eq!(d.ranges.len(), 1, "{d:?}");
        assert!(covered(&d, 0.0, 12.0 / 25.0) >= 0.99, "{d:?}");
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
                assert!(z < 6.5, "{clip}: null score {z}");
            }
        }
    }
}
