//! The speaker's mouth model: a ridge regression from the phones sounding around an instant
//! to the expression δ shown then, fitted on the aligned recording when the planner opens.
//!
//! Why: sec. 3.4 takes δ of new words from the matched corpus frames alone. With a short
//! recording (the 20–30 s test clips), most matches are one or two phones long, so each phone's
//! mouth is one random occurrence with someone else's neighbours. The model averages every
//! occurrence in context (phoneme and Table 1 viseme, each at offsets from −80 to +160 ms,
//! which also learns how far the mouth leads the sound; each read over an 80 ms wide
//! triangular window, so the predicted mouth moves continuously), and the planner blends its
//! prediction with the matched frames ([`super::PlanOptions::mouth_model`]). Measured by the
//! leave-one-out test in `tests/plan.rs`.
//!
//! The ridge penalty is chosen per recording by cross-validation ([`LAMBDAS`], [`FOLDS`]
//! contiguous stretches, squared δ error on the held-out stretch): a 20 s clip has about as
//! many features (≈ 370) as seconds × 20 frames, and wants a much stronger penalty (100 on
//! clip-a) than an hour does. Measured by `retake eval --leave-one-out` (with the blend
//! weight raised from 0.5 to 0.7 at the same time): r 0.619 → 0.644 on clip-a, 0.513 →
//! 0.529 on clip-b, 0.576 → 0.586 on clip-f. Richer features (offsets −160..+240 ms, a
//! phone-duration interaction per viseme, wider windows) were tried and did not help on
//! these clips (r within ±0.01, clip-b worse), so they are not in.
//!
//! With a [`Prior`] (other speakers' mouths, `mouth_prior.rs`) the penalty pulls the weights
//! towards the prior's, mapped into this speaker's δ and scaled per δ dimension by its
//! least-squares gain on this speaker's frames, instead of towards zero. Measured by
//! `retake eval --leave-one-out --prior-from …` (the other clips as the prior): r 0.644 →
//! 0.690 on clip-a (20 s), 0.529 → 0.545 on clip-b (30 s), 0.585 → 0.585 on clip-f (71 s;
//! its first quarter alone 0.477 → 0.449: this speaker's mouth is not the pool's). One
//! gain for all dimensions gave 0.683 / 0.542 / 0.582; no gain 0.670 / 0.538 / 0.571.
//!
//! Pure computation; no I/O.

use rayon::prelude::*;

use super::FrameParams;
use crate::engine::search::CorpusPhone;
use crate::transcript::viseme::{phoneme_identity, viseme_of, Viseme};

/// Offsets of the phone features from the predicted instant, seconds (negative: earlier).
const OFFSETS: [f64; 7] = [-0.08, -0.04, 0.0, 0.04, 0.08, 0.12, 0.16];
/// Ridge penalty, in frames (each feature is at most 1 — the share of a window a phone
/// fills —, so this is how many frames of evidence a feature needs to move half-way from
/// the mean).
pub(super) const LAMBDA: f64 = 10.0;
/// Half-width of the triangular window each offset's phone is read over, seconds.
const WINDOW_S: f64 = 0.04;
/// How far from the instant it predicts the model reads phones, seconds: the farthest
/// offset plus its window.
pub(super) const REACH_S: f64 = {
    let mut reach = 0.0;
    let mut i = 0;
    while i < OFFSETS.len() {
        let d = OFFSETS[i].abs();
        if d > reach {
            reach = d;
        }
        i += 1;
    }
    reach + WINDOW_S
};

/// Active features of one instant: `(index, weight)`, weights in 0..=1.
type Features = Vec<(usize, f32)>;

/// Ridge penalties the planner's fit chooses from by cross-validation.
pub(super) const LAMBDAS: [f64; 6] = [3.0, 10.0, 30.0, 100.0, 300.0, 1000.0];
/// Folds of that cross-validation (contiguous stretches of the recording).
const FOLDS: usize = 4;
/// Most frames of each fold the cross-validation predicts (a stride over longer folds).
const CV_FRAMES: usize = 3000;
/// Recordings longer than this many frames (10 min at 30 fps) skip the cross-validation and
/// take [`LAMBDA`]: with tens of thousands of frames the evidence for every common feature
/// outweighs any penalty of the grid, while the validation fits (20-odd solves of the
/// ≈ 400-feature system) would add about a second to every planner open (an hour: 1.6 s
/// instead of 0.5 s, measured by `mouth_model_on_an_hour`).
const CV_MAX_FRAMES: u32 = 18_000;

/// Largest scale [`Sums::prior_gain`] gives a prior (a speaker who articulates twice as
/// much as the pooled speakers is already far out).
const MAX_PRIOR_GAIN: f64 = 2.0;

/// Fewest usable frames to fit on (below that the model is not built).
const MIN_FRAMES: usize = 60;

/// Phones in time order, in whatever timeline they sound (source or output).
#[derive(Debug, Clone, Default)]
pub(super) struct PhoneTimeline {
    /// `(start_s, end_s, phoneme identity)`, sorted by start, not overlapping.
    phones: Vec<(f64, f64, String)>,
}

impl PhoneTimeline {
    pub fn push(&mut self, start: f64, end: f64, label: &str) {
        if end > start {
            self.phones
                .push((start, end, phoneme_identity(label).to_string()));
        }
    }

    pub fn sort(&mut self) {
        self.phones.sort_by(|a, b| a.0.total_cmp(&b.0));
    }

    /// Phones listed.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.phones.len()
    }

    fn from_corpus(phones: &[CorpusPhone]) -> Self {
        let mut t = Self::default();
        for p in phones {
            t.push(p.start, p.end, &p.label);
        }
        t.sort();
        t
    }

    /// The phone sounding at `t` (`None`: silence, or outside every phone).
    #[cfg(test)]
    fn at(&self, t: f64) -> Option<&str> {
        let i = self.phones.partition_point(|p| p.0 <= t);
        let p = self.phones.get(i.checked_sub(1)?)?;
        (t < p.1).then_some(p.2.as_str())
    }

    /// The share of a triangular window (centre `c`, half-width `h`) each phone fills,
    /// calls `f(label, share)`; what no phone fills goes to `"sp"`. The shares sum to 1 and
    /// change continuously with `c`.
    fn shares(&self, c: f64, h: f64, mut f: impl FnMut(&str, f32, f64)) {
        // Cumulative weight of the window up to `x` seconds from its centre.
        let cdf = |x: f64| {
            let x = x.clamp(-h, h) / h;
            if x <= 0.0 {
                0.5 * (x + 1.0).powi(2)
            } else {
                1.0 - 0.5 * (1.0 - x).powi(2)
            }
        };
        let first = self.phones.partition_point(|p| p.1 <= c - h);
        let mut filled = 0.0;
        for p in self.phones[first..].iter().take_while(|p| p.0 < c + h) {
            let w = cdf(p.1 - c) - cdf(p.0 - c);
            if w > 0.0 {
                filled += w;
                f(&p.2, w as f32, p.1 - p.0);
            }
        }
        if filled < 1.0 {
            f("sp", (1.0 - filled) as f32, 0.0);
        }
    }
}

/// Ridge regression weights: `features × dims`, plus the mean δ it is relative to.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct MouthModel {
    /// Phoneme identities with a feature of their own (those the recording has, and with a
    /// prior those the prior has too).
    labels: Vec<String>,
    dims: usize,
    mean: Vec<f32>,
    /// Row-major `features × dims`.
    weights: Vec<f32>,
    /// The ridge penalty it was fitted with.
    lambda: f64,
}

/// One recording of a pooled fit ([`MouthModel::fit_pooled`]).
pub(super) struct Recording<'a> {
    pub phones: &'a [CorpusPhone],
    pub params: &'a dyn FrameParams,
    pub fps: f64,
    pub frames: u32,
}

/// What a speaker's fit is pulled towards: a pooled model of other speakers whose δ is a
/// common deformation space, and the orthonormal basis taking this speaker's δ to it
/// (`dims` vectors of the pooled model's length).
pub(super) struct Prior<'a> {
    pub model: &'a MouthModel,
    pub basis: &'a [Vec<f32>],
}

impl Prior<'_> {
    /// Whether the basis takes `dims`-long δ to the prior's space.
    fn maps(&self, dims: usize) -> bool {
        self.basis.len() == dims && self.basis.iter().all(|b| b.len() == self.model.dims)
    }
}

/// Viseme classes, silence included.
const VISEMES: usize = Viseme::ALL.len();

/// The normal equations of the fit, summed over some frames.
struct Sums {
    /// `Σ xᵢ·xⱼ` (`features × features`).
    a: Vec<f64>,
    /// `Σ xᵢ·δ` (`features × dims`), δ not centred.
    wd: Vec<f64>,
    /// `Σ xᵢ` per feature.
    w: Vec<f64>,
    /// `Σ δ`.
    delta: Vec<f64>,
    rows: usize,
}

impl Sums {
    fn new(nf: usize, dims: usize) -> Self {
        Self {
            a: vec![0.0; nf * nf],
            wd: vec![0.0; nf * dims],
            w: vec![0.0; nf],
            delta: vec![0.0; dims],
            rows: 0,
        }
    }

    fn add(&mut self, x: &Features, e: &[f32]) {
        let (nf, dims) = (self.w.len(), self.delta.len());
        for &(i, wi) in x {
            for &(j, wj) in x {
                self.a[i * nf + j] += f64::from(wi * wj);
            }
            for (d, &v) in e.iter().enumerate() {
                self.wd[i * dims + d] += f64::from(wi) * f64::from(v);
            }
            self.w[i] += f64::from(wi);
        }
        for (m, &v) in self.delta.iter_mut().zip(e) {
            *m += f64::from(v);
        }
        self.rows += 1;
    }

    fn merge_ref(mut self, other: &Self) -> Self {
        let add = |x: &mut [f64], y: &[f64]| x.iter_mut().zip(y).for_each(|(a, b)| *a += b);
        add(&mut self.a, &other.a);
        add(&mut self.wd, &other.wd);
        add(&mut self.w, &other.w);
        add(&mut self.delta, &other.delta);
        self.rows += other.rows;
        self
    }

    /// These sums without `other`'s (a subset of them).
    fn minus(&self, other: &Self) -> Self {
        let sub = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a - b).collect();
        Self {
            a: sub(&self.a, &other.a),
            wd: sub(&self.wd, &other.wd),
            w: sub(&self.w, &other.w),
            delta: sub(&self.delta, &other.delta),
            rows: self.rows - other.rows.min(self.rows),
        }
    }

    /// The ridge solution with penalty `lambda`: the mean δ and the `features × dims`
    /// weights; `None` without rows or when the system is singular.
    ///
    /// With `prior` (`features × dims` weights), the penalty pulls the weights towards it
    /// instead of towards zero: `(A + λI)·W = b + λ·W₀·diag(g)`, `g` the prior's gain on these
    /// frames ([`Self::prior_gain`]: people open their mouths by different amounts).
    fn solve(&self, lambda: f64, prior: Option<&[f64]>) -> Option<(Vec<f32>, Vec<f32>)> {
        let (nf, dims) = (self.w.len(), self.delta.len());
        if self.rows == 0 {
            return None;
        }
        let n = self.rows as f64;
        let mean: Vec<f64> = self.delta.iter().map(|v| v / n).collect();
        let mut a = self.a.clone();
        let mut b = self.wd.clone();
        for i in 0..nf {
            for d in 0..dims {
                b[i * dims + d] -= mean[d] * self.w[i];
            }
            a[i * nf + i] += lambda.max(1e-6);
        }
        if let Some(w0) = prior.filter(|w0| w0.len() == b.len()) {
            let g = self.prior_gain(w0, &b);
            for (k, (v, p)) in b.iter_mut().zip(w0).enumerate() {
                *v += lambda * g[k % dims] * p;
            }
        }
        solve_spd(&mut a, &mut b, nf, dims)?;
        Some((
            mean.iter().map(|&m| m as f32).collect(),
            b.iter().map(|&v| v as f32).collect(),
        ))
    }

    /// The least-squares scale of the prior's prediction of each δ dimension on these
    /// frames, in 0..=[`MAX_PRIOR_GAIN`]: `g_d = Σ (x·W₀)_d·(δ − m)_d / Σ ((x·W₀)_d − mean)²`,
    /// from the sums alone (`centred` = Σ x·(δ − m)). Per dimension, because a pooled
    /// component that this speaker's face does not move alike should not be imposed.
    fn prior_gain(&self, w0: &[f64], centred: &[f64]) -> Vec<f64> {
        let (nf, dims) = (self.w.len(), self.delta.len());
        let n = self.rows.max(1) as f64;
        (0..dims)
            .map(|d| {
                let col = |i: usize| w0[i * dims + d];
                let along: f64 = (0..nf).map(|i| col(i) * centred[i * dims + d]).sum();
                // Σ (x·W₀[:,d] − mean)² = W₀[:,d]ᵀ (A − w wᵀ / n) W₀[:,d].
                let mut power = 0.0;
                for i in 0..nf {
                    let ci = col(i);
                    if ci != 0.0 {
                        let row = &self.a[i * nf..(i + 1) * nf];
                        power += ci * row.iter().enumerate().map(|(j, a)| a * col(j)).sum::<f64>();
                    }
                }
                let wsum: f64 = (0..nf).map(|i| self.w[i] * col(i)).sum();
                power -= wsum * wsum / n;
                if power <= 1e-12 {
                    0.0
                } else {
                    (along / power).clamp(0.0, MAX_PRIOR_GAIN)
                }
            })
            .collect()
    }

    fn merge(self, other: Self) -> Self {
        self.merge_ref(&other)
    }
}

impl MouthModel {
    /// Fits on every usable frame of the recording outside `exclude` (source seconds), with
    /// the ridge penalty among `lambdas` that predicts held-out footage best ([`FOLDS`]-fold
    /// cross-validation over contiguous stretches of the recording; one candidate, or more
    /// than [`CV_MAX_FRAMES`] frames: no cross-validation, the first candidate or [`LAMBDA`]
    /// respectively); `None` when fewer than [`MIN_FRAMES`] frames qualify or the
    /// system is singular.
    #[cfg(test)]
    pub fn fit(
        phones: &[CorpusPhone],
        params: &dyn FrameParams,
        fps: f64,
        frames: u32,
        exclude: &[[f64; 2]],
        lambdas: &[f64],
    ) -> Option<Self> {
        Self::fit_with_prior(phones, params, fps, frames, exclude, lambdas, None)
    }

    /// [`Self::fit`], the weights pulled towards `prior`'s (other speakers' mouths, see
    /// `mouth_prior.rs`) instead of towards zero where this recording's evidence is thin.
    pub fn fit_with_prior(
        phones: &[CorpusPhone],
        params: &dyn FrameParams,
        fps: f64,
        frames: u32,
        exclude: &[[f64; 2]],
        lambdas: &[f64],
        prior: Option<&Prior<'_>>,
    ) -> Option<Self> {
        let timeline = PhoneTimeline::from_corpus(phones);
        let dims = params.dims();
        let mut model = Self::unfitted([&timeline], dims, lambdas)?;
        let prior = prior.filter(|p| p.maps(dims));
        if let Some(p) = prior {
            // A phoneme this recording lacks still gets the prior's mouth for it: the pooled
            // fit splits a phone's effect between its phoneme and its viseme features.
            model.labels.extend(p.model.labels.iter().cloned());
            model.labels.sort();
            model.labels.dedup();
        }
        let nf = model.feature_count();
        let prior = prior.and_then(|p| model.prior_weights(p));
        let usable = |i: u32| {
            let t = i as f64 / fps;
            if exclude.iter().any(|r| t >= r[0] && t < r[1]) {
                return None;
            }
            params.expression(i).filter(|e| e.len() == dims)
        };
        // One pass over the frames per fold, in parallel (an hour is 90 000 of them): each
        // thread sums its frames' normal equations, with δ uncentred (Σ wᵢ·δ and Σ wᵢ), so
        // the mean is taken out afterwards: Σ wᵢ·(δ − m) = Σ wᵢ·δ − m·Σ wᵢ.
        let cross_validate = lambdas.len() > 1 && frames <= CV_MAX_FRAMES;
        if lambdas.len() > 1 && !cross_validate {
            model.lambda = LAMBDA;
        }
        let folds = if cross_validate { FOLDS } else { 1 };
        let range = |k: usize| {
            let f = u64::from(frames);
            ((f * k as u64 / folds as u64) as u32)..((f * (k as u64 + 1) / folds as u64) as u32)
        };
        let fold_sums: Vec<Sums> = (0..folds)
            .map(|k| model.sums(&timeline, params, fps, exclude, range(k)))
            .collect();
        let total = fold_sums
            .iter()
            .fold(Sums::new(nf, dims), |acc, s| acc.merge_ref(s));
        if total.rows < MIN_FRAMES {
            return None;
        }
        if folds > 1 {
            // Held-out squared error of penalty `l` summed over the folds: fit on the other
            // folds, predict (at most CV_FRAMES frames of) this one; `None` when a system is
            // singular.
            let held_out_error = |l: f64| -> Option<f64> {
                let errors: Vec<Option<f64>> = (0..folds)
                    .into_par_iter()
                    .map(|k| {
                        let train = total.minus(&fold_sums[k]);
                        if train.rows < MIN_FRAMES || fold_sums[k].rows == 0 {
                            return Some(0.0);
                        }
                        let (mean, weights) = train.solve(l, prior.as_deref())?;
                        let m = Self {
                            mean,
                            weights,
                            ..model.clone()
                        };
                        let r = range(k);
                        let stride = ((r.end - r.start) as usize / CV_FRAMES).max(1);
                        let mut out = vec![0f32; dims];
                        let mut err = 0.0;
                        for i in r.step_by(stride) {
                            if let Some(e) = usable(i) {
                                m.predict(&timeline, i as f64 / fps, &mut out);
                                err += out
                                    .iter()
                                    .zip(e)
                                    .map(|(p, v)| f64::from(p - v).powi(2))
                                    .sum::<f64>();
                            }
                        }
                        Some(err * stride as f64)
                    })
                    .collect();
                errors.into_iter().sum()
            };
            model.lambda = lambdas[best_candidate(lambdas.len(), |i| held_out_error(lambdas[i]))?];
        }
        let (mean, weights) = total.solve(model.lambda, prior.as_deref())?;
        model.mean = mean;
        model.weights = weights;
        Some(model)
    }

    /// The phonemes, dimensions, mean and weights (to save the model).
    pub(super) fn parts(&self) -> (&[String], usize, &[f32], &[f32]) {
        (&self.labels, self.dims, &self.mean, &self.weights)
    }

    /// A model from its [`Self::parts`]; `None` when the lengths do not agree or the
    /// phonemes are not sorted and unique.
    pub(super) fn from_parts(
        labels: Vec<String>,
        dims: usize,
        mean: Vec<f32>,
        weights: Vec<f32>,
        lambda: f64,
    ) -> Option<Self> {
        let sorted = labels.windows(2).all(|w| w[0] < w[1]);
        let m = Self {
            labels,
            dims,
            mean,
            weights,
            lambda,
        };
        let values = m.feature_count().checked_mul(dims);
        (sorted && dims > 0 && m.mean.len() == dims && values == Some(m.weights.len())).then_some(m)
    }

    /// A model over `labels` with made-up weights (tests of what holds models).
    #[cfg(test)]
    pub(super) fn made_up(labels: &[&str], dims: usize) -> Self {
        let labels: Vec<String> = labels.iter().map(|l| l.to_string()).collect();
        let n = OFFSETS.len() * (labels.len() + VISEMES) * dims;
        let weights = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
        Self::from_parts(labels, dims, vec![0.5; dims], weights, 30.0).unwrap_or_else(|| {
            panic!("made-up model of {n} weights");
        })
    }

    /// A model with features for every phoneme of `timelines`, no weights yet, its penalty
    /// the first of `lambdas`; `None` for 0 dims.
    fn unfitted<'t>(
        timelines: impl IntoIterator<Item = &'t PhoneTimeline>,
        dims: usize,
        lambdas: &[f64],
    ) -> Option<Self> {
        let mut labels: Vec<String> = timelines
            .into_iter()
            .flat_map(|t| t.phones.iter().map(|p| p.2.clone()))
            .collect();
        labels.sort();
        labels.dedup();
        (dims > 0).then(|| Self {
            labels,
            dims,
            mean: vec![0.0; dims],
            weights: Vec::new(),
            lambda: lambdas.first().copied().unwrap_or(LAMBDA),
        })
    }

    /// The normal equations of `params`' usable frames in `frames` outside `exclude`, for
    /// this model's features, summed in parallel (an hour is 90 000 frames): each thread sums
    /// its frames with δ uncentred (Σ wᵢ·δ and Σ wᵢ), so the mean is taken out afterwards:
    /// Σ wᵢ·(δ − m) = Σ wᵢ·δ − m·Σ wᵢ.
    fn sums(
        &self,
        timeline: &PhoneTimeline,
        params: &dyn FrameParams,
        fps: f64,
        exclude: &[[f64; 2]],
        frames: std::ops::Range<u32>,
    ) -> Sums {
        let (nf, dims) = (self.feature_count(), self.dims);
        frames
            .into_par_iter()
            .with_min_len(1024)
            .fold(
                || Sums::new(nf, dims),
                |mut sums, i| {
                    let t = i as f64 / fps;
                    if exclude.iter().any(|r| t >= r[0] && t < r[1]) {
                        return sums;
                    }
                    if let Some(e) = params.expression(i).filter(|e| e.len() == dims) {
                        sums.add(&self.features(timeline, t), e);
                    }
                    sums
                },
            )
            .reduce(|| Sums::new(nf, dims), Sums::merge)
    }

    /// One model over several recordings (other speakers, their δ mapped to a common
    /// space by the caller: `dims` long vectors), features for every phoneme any of them
    /// has; the penalty among `lambdas` that best predicts a recording left out of the fit
    /// (one candidate or one recording: the first). `None` with fewer than [`MIN_FRAMES`]
    /// frames in all or a singular system.
    pub fn fit_pooled(recordings: &[Recording<'_>], dims: usize, lambdas: &[f64]) -> Option<Self> {
        let timelines: Vec<PhoneTimeline> = recordings
            .iter()
            .map(|r| PhoneTimeline::from_corpus(r.phones))
            .collect();
        let mut model = Self::unfitted(&timelines, dims, lambdas)?;
        let nf = model.feature_count();
        let each: Vec<Sums> = recordings
            .iter()
            .zip(&timelines)
            .map(|(r, t)| model.sums(t, r.params, r.fps, &[], 0..r.frames))
            .collect();
        let total = each
            .iter()
            .fold(Sums::new(nf, dims), |acc, s| acc.merge_ref(s));
        if total.rows < MIN_FRAMES {
            return None;
        }
        if lambdas.len() > 1 && recordings.len() > 1 {
            let held_out_error = |l: f64| -> Option<f64> {
                let mut err = 0.0;
                for (k, r) in recordings.iter().enumerate() {
                    let (mean, weights) = total.minus(&each[k]).solve(l, None)?;
                    let m = Self {
                        mean,
                        weights,
                        ..model.clone()
                    };
                    let mut out = vec![0f32; dims];
                    for i in 0..r.frames {
                        if let Some(e) = r.params.expression(i).filter(|e| e.len() == dims) {
                            m.predict(&timelines[k], i as f64 / r.fps, &mut out);
                            err += out
                                .iter()
                                .zip(e)
                                .map(|(p, v)| f64::from(p - v).powi(2))
                                .sum::<f64>();
                        }
                    }
                }
                Some(err)
            };
            model.lambda = lambdas[best_candidate(lambdas.len(), |i| held_out_error(lambdas[i]))?];
        }
        let (mean, weights) = total.solve(model.lambda, None)?;
        model.mean = mean;
        model.weights = weights;
        Some(model)
    }

    /// `prior`'s weights in this model's feature layout and δ space (`features × dims`):
    /// each feature takes the prior's feature of the same phoneme (or viseme) and offset,
    /// zero where the prior lacks the phoneme, its deformation projected on `prior.basis`.
    /// `None` when the prior's space is not the basis's.
    fn prior_weights(&self, prior: &Prior<'_>) -> Option<Vec<f64>> {
        let pm = prior.model;
        if !prior.maps(self.dims) {
            return None;
        }
        let (nl, pnl, n_off) = (self.labels.len(), pm.labels.len(), OFFSETS.len());
        let source = |f: usize| -> Option<usize> {
            if f < n_off * nl {
                let (k, i) = (f / nl, f % nl);
                let pi = pm.labels.binary_search(&self.labels[i]).ok()?;
                Some(k * pnl + pi)
            } else {
                Some(f - n_off * nl + n_off * pnl)
            }
        };
        let mut out = vec![0.0; self.feature_count() * self.dims];
        for f in 0..self.feature_count() {
            let Some(pf) = source(f) else { continue };
            let row = &pm.weights[pf * pm.dims..(pf + 1) * pm.dims];
            for (d, b) in prior.basis.iter().enumerate() {
                out[f * self.dims + d] = b
                    .iter()
                    .zip(row)
                    .map(|(x, y)| f64::from(*x) * f64::from(*y))
                    .sum();
            }
        }
        Some(out)
    }

    /// The ridge penalty the fit chose.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    pub fn dims(&self) -> usize {
        self.dims
    }

    fn feature_count(&self) -> usize {
        OFFSETS.len() * (self.labels.len() + VISEMES)
    }

    /// Active features at `t` with their weights: per offset, the phoneme (when the
    /// recording has it) and the viseme sounding around that instant, each weighted by how
    /// much of a triangular window (half-width [`WINDOW_S`]) it fills, so the features — and
    /// the predicted mouth — move continuously as phones come and go.
    fn features(&self, timeline: &PhoneTimeline, t: f64) -> Features {
        let nl = self.labels.len();
        let mut out: Features = Vec::with_capacity(4 * OFFSETS.len());
        let mut add = |i: usize, w: f32| match out.iter_mut().find(|x| x.0 == i) {
            Some(x) => x.1 += w,
            None => out.push((i, w)),
        };
        for (k, d) in OFFSETS.iter().enumerate() {
            timeline.shares(t + d, WINDOW_S, |label, w, _| {
                if let Ok(i) = self.labels.binary_search_by(|l| l.as_str().cmp(label)) {
                    add(k * nl + i, w);
                }
                // `Viseme::ALL` is in declaration order, so the discriminant is the index.
                let vi = viseme_of(label).unwrap_or(Viseme::SILENCE) as usize;
                add(OFFSETS.len() * nl + k * VISEMES + vi, w);
            });
        }
        out
    }

    /// The predicted δ at `t` of `timeline`, written to `out` (`dims` long).
    pub fn predict(&self, timeline: &PhoneTimeline, t: f64, out: &mut [f32]) {
        out.copy_from_slice(&self.mean);
        for (i, a) in self.features(timeline, t) {
            let row = &self.weights[i * self.dims..(i + 1) * self.dims];
            for (o, w) in out.iter_mut().zip(row) {
                *o += a * w;
            }
        }
    }
}

/// The index in `0..n` with the least `error`, searched from the middle outwards: the
/// neighbour that is better gives the direction, which is followed while the error falls
/// (the held-out error of a ridge penalty is close to unimodal over a log-spaced grid, so
/// this evaluates about half the grid). Candidates whose error is `None` are skipped;
/// `None` when none has one.
fn best_candidate(n: usize, mut error: impl FnMut(usize) -> Option<f64>) -> Option<usize> {
    if n == 0 {
        return None;
    }
    let mut known: Vec<Option<Option<f64>>> = vec![None; n];
    let mut err = |i: usize| *known[i].get_or_insert_with(|| error(i));
    let mid = (n - 1) / 2;
    let mut best: Option<(usize, f64)> = None;
    // Tries `i`; true when it is the best so far.
    let mut consider = |i: usize, best: &mut Option<(usize, f64)>| match err(i) {
        Some(e) if best.is_none_or(|b| e < b.1) => {
            *best = Some((i, e));
            true
        }
        _ => false,
    };
    consider(mid, &mut best);
    if mid + 1 < n && consider(mid + 1, &mut best) {
        let mut i = mid + 2;
        while i < n && consider(i, &mut best) {
            i += 1;
        }
    } else {
        let mut i = mid;
        while i > 0 && consider(i - 1, &mut best) {
            i -= 1;
        }
    }
    if best.is_none() {
        // Every candidate tried so far failed: try the rest.
        for i in 0..n {
            consider(i, &mut best);
        }
    }
    best.map(|b| b.0)
}

/// Solves `A X = B` in place for symmetric positive definite `A` (`n × n`, row-major) by
/// Cholesky: `A` is overwritten by its factor, `B` (`n × m`) by `X`. `None` if `A` is not
/// positive definite.
fn solve_spd(a: &mut [f64], b: &mut [f64], n: usize, m: usize) -> Option<()> {
    // A = L Lᵀ, L stored in the lower triangle of `a`.
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    // Row `i` of `b` minus `l` times row `k`, then divided by L's diagonal.
    let eliminate = |b: &mut [f64], i: usize, k: usize, l: f64| {
        if l != 0.0 {
            for c in 0..m {
                b[i * m + c] -= l * b[k * m + c];
            }
        }
    };
    let divide =
        |b: &mut [f64], i: usize, d: f64| b[i * m..(i + 1) * m].iter_mut().for_each(|v| *v /= d);
    // L Y = B, then Lᵀ X = Y.
    for i in 0..n {
        for k in 0..i {
            eliminate(b, i, k, a[i * n + k]);
        }
        divide(b, i, a[i * n + i]);
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            eliminate(b, i, k, a[k * n + i]);
        }
        divide(b, i, a[i * n + i]);
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::blend::ExpressionTrack;

    fn phone(label: &str, start: f64, end: f64) -> CorpusPhone {
        CorpusPhone {
            label: label.into(),
            start,
            end,
        }
    }

    /// A recording where the mouth is open (δ₀ = 1) exactly 60 ms after an "AA" starts
    /// until 60 ms after it ends, and closed otherwise: the model must learn both the
    /// shape and the lead.
    fn recording() -> (Vec<CorpusPhone>, ExpressionTrack) {
        let fps = 50.0;
        let mut phones = Vec::new();
        let mut t = 0.0;
        for k in 0..40 {
            let label = ["AA", "M", "sp", "IY", "AA", "B"][k % 6];
            let len = 0.1 + 0.02 * (k % 3) as f64;
            phones.push(phone(label, t, t + len));
            t += len;
        }
        let frames = (t * fps) as usize;
        let timeline = PhoneTimeline::from_corpus(&phones);
        let track = ExpressionTrack {
            dims: 2,
            frames: (0..frames)
                .map(|i| {
                    let s = i as f64 / fps;
                    let open = f32::from(timeline.at(s + 0.06) == Some("AA"));
                    Some(vec![open, 0.5])
                })
                .collect(),
        };
        (phones, track)
    }

    #[test]
    fn learns_which_phones_open_the_mouth_and_how_early() {
        let (phones, track) = recording();
        let frames = track.frames.len() as u32;
        let m = MouthModel::fit(&phones, &track, 50.0, frames, &[], &[1.0]).unwrap();
        // A new timeline: silence, IY, then AA from 1.0 to 1.12 s, then M.
        let mut tl = PhoneTimeline::default();
        tl.push(0.5, 0.88, "sp");
        tl.push(0.88, 1.0, "IY");
        tl.push(1.0, 1.12, "AA1");
        tl.push(1.12, 1.24, "M");
        let mut out = [0f32; 2];
        let mut at = |t: f64| {
            m.predict(&tl, t, &mut out);
            out
        };
        assert!(at(1.02)[0] > 0.7, "open during AA: {:?}", at(1.02));
        assert!(at(0.7)[0] < 0.3, "closed in silence: {:?}", at(0.7));
        assert!(at(1.16)[0] < 0.3, "closed in M: {:?}", at(1.16));
        // The mouth opens before the sound: 40 ms before AA, in IY, it is already open,
        // and early in IY it is not.
        assert!(at(0.96)[0] > 0.5, "leads the sound: {:?}", at(0.96));
        assert!(at(0.9)[0] < 0.3, "not too early: {:?}", at(0.9));
        // A constant component stays at its value.
        assert!((at(1.02)[1] - 0.5).abs() < 0.05);
    }

    #[test]
    fn the_predicted_mouth_moves_continuously_across_phone_boundaries() {
        let (phones, track) = recording();
        let frames = track.frames.len() as u32;
        let m = MouthModel::fit(&phones, &track, 50.0, frames, &[], &[1.0]).unwrap();
        let mut tl = PhoneTimeline::default();
        tl.push(0.5, 1.0, "M");
        tl.push(1.0, 1.2, "AA1");
        tl.push(1.2, 1.6, "M");
        let mut out = [0f32; 2];
        let opening: Vec<f32> = (0..800)
            .map(|i| {
                m.predict(&tl, 0.6 + i as f64 * 1e-3, &mut out);
                out[0]
            })
            .collect();
        let range = opening.iter().copied().fold(f32::MIN, f32::max)
            - opening.iter().copied().fold(f32::MAX, f32::min);
        let largest_ms_step = opening
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f32::max);
        // It opens and closes, and no 1 ms step jumps by more than 3 % of that (with
        // features read at single instants, it moves in a few large steps).
        assert!(range > 0.5, "opens for AA: range {range}");
        assert!(
            largest_ms_step < 0.03 * range,
            "step {largest_ms_step} of {range}"
        );
    }

    #[test]
    fn window_shares_sum_to_one_and_follow_the_phones() {
        let mut tl = PhoneTimeline::default();
        tl.push(1.0, 1.1, "AA1");
        tl.push(1.1, 1.3, "M");
        let get = |c: f64| {
            let mut v: Vec<(String, f32)> = Vec::new();
            tl.shares(c, 0.04, |l, w, _| v.push((l.to_string(), w)));
            v
        };
        for c in [0.9, 0.98, 1.0, 1.05, 1.1, 1.29, 1.4] {
            let total: f32 = get(c).iter().map(|x| x.1).sum();
            assert!((total - 1.0).abs() < 1e-5, "{c}: {:?}", get(c));
        }
        assert_eq!(get(1.05), vec![("AA".to_string(), 1.0)]);
        // At a boundary, half and half; in silence, all "sp".
        let at_edge = get(1.1);
        assert!(
            at_edge.iter().all(|x| (x.1 - 0.5).abs() < 1e-5),
            "{at_edge:?}"
        );
        assert_eq!(get(0.9), vec![("sp".to_string(), 1.0)]);
        // Triangular, not a box: 20 ms before the boundary, M fills 0.5·(1 − 0.5)² = 1/8 of
        // the window (a box would give 1/4).
        let m = get(1.08).iter().find(|x| x.0 == "M").map_or(0.0, |x| x.1);
        assert!((m - 0.125).abs() < 1e-5, "{:?}", get(1.08));
    }

    #[test]
    fn viseme_discriminants_index_the_table() {
        for (i, v) in Viseme::ALL.iter().enumerate() {
            assert_eq!(*v as usize, i);
        }
    }

    #[test]
    fn excluded_frames_teach_nothing() {
        let (phones, track) = recording();
        let frames = track.frames.len() as u32;
        // Excluding everything leaves too few frames to fit.
        assert!(MouthModel::fit(&phones, &track, 50.0, frames, &[[0.0, 1e9]], &[1.0]).is_none());
        let all = MouthModel::fit(&phones, &track, 50.0, frames, &[], &[1.0]).unwrap();
        let part = MouthModel::fit(&phones, &track, 50.0, frames, &[[0.0, 2.0]], &[1.0]).unwrap();
        assert_ne!(all.weights, part.weights);
    }

    /// A speaker whose footage never shows "AA" learns nothing about it alone, but takes the
    /// prior's mouth for it: fitted on another speaker's recording (AA opens fully, IY half,
    /// on x of a 3-D deformation space), mapped through this speaker's basis (δ₁ is x) and
    /// scaled by how far this speaker opens for IY, the one open phone it has.
    #[test]
    fn a_prior_teaches_what_the_speakers_footage_lacks() {
        let (other_phones, _) = recording();
        let other_tl = PhoneTimeline::from_corpus(&other_phones);
        let opening = |tl: &PhoneTimeline, s: f64| match tl.at(s + 0.06) {
            Some("AA") => 1.0,
            Some("IY") => 0.5,
            _ => 0.0,
        };
        let frames_of = |phones: &[CorpusPhone]| (phones.last().unwrap().end * 50.0) as u32;
        let deform = ExpressionTrack {
            dims: 3,
            frames: (0..frames_of(&other_phones))
                .map(|i| Some(vec![opening(&other_tl, i as f64 / 50.0), 0.0, 0.0]))
                .collect(),
        };
        let pooled = MouthModel::fit_pooled(
            &[Recording {
                phones: &other_phones,
                params: &deform,
                fps: 50.0,
                frames: deform.frames.len() as u32,
            }],
            3,
            &[1.0],
        )
        .unwrap();
        // This speaker: only M, IY and silence; it opens `scale` × as far as the other.
        let mut phones = Vec::new();
        let mut t = 0.0;
        for k in 0..60 {
            phones.push(phone(["M", "sp", "IY"][k % 3], t, t + 0.1));
            t += 0.1;
        }
        let tl = PhoneTimeline::from_corpus(&phones);
        let frames = frames_of(&phones);
        let track = |scale: f32| ExpressionTrack {
            dims: 2,
            frames: (0..frames)
                .map(|i| Some(vec![0.0, scale * opening(&tl, i as f64 / 50.0)]))
                .collect(),
        };
        let basis = vec![vec![0.0, 1.0, 0.0], vec![1.0, 0.0, 0.0]];
        let prior = Prior {
            model: &pooled,
            basis: &basis,
        };
        let mut aa = PhoneTimeline::default();
        aa.push(0.0, 1.0, "sp");
        aa.push(1.0, 1.3, "AA1");
        aa.push(1.3, 2.0, "sp");
        let at_aa = |m: &MouthModel| {
            let mut out = vec![0f32; m.dims()];
            m.predict(&aa, 1.1, &mut out);
            out
        };
        let full = track(1.0);
        let alone = MouthModel::fit(&phones, &full, 50.0, frames, &[], &[1.0]).unwrap();
        let helped =
            MouthModel::fit_with_prior(&phones, &full, 50.0, frames, &[], &[1.0], Some(&prior))
                .unwrap();
        let half = track(0.5);
        let helped_half =
            MouthModel::fit_with_prior(&phones, &half, 50.0, frames, &[], &[1.0], Some(&prior))
                .unwrap();
        let (o, a, h, hh) = (
            at_aa(&pooled),
            at_aa(&alone),
            at_aa(&helped),
            at_aa(&helped_half),
        );
        assert!(o[0] > 0.6, "the prior opens the mouth for AA: {o:?}");
        assert!(
            h[1] > a[1] + 0.2,
            "with the prior AA opens (on δ₁): {h:?}, alone {a:?}"
        );
        assert!(h[0].abs() < 0.05, "and nothing leaks into δ₀: {h:?}");
        let (lift, lift_half) = (h[1] - alone.mean[1], hh[1] - 0.5 * alone.mean[1]);
        assert!(
            (lift_half / lift - 0.5).abs() < 0.15,
            "a speaker who opens half as far takes half the prior's AA: {lift_half} vs {lift}"
        );
        // A basis of another space is refused (no prior), not misread.
        let wrong = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let bad = Prior {
            model: &pooled,
            basis: &wrong,
        };
        let refused =
            MouthModel::fit_with_prior(&phones, &full, 50.0, frames, &[], &[1.0], Some(&bad))
                .unwrap();
        assert_eq!(refused.weights, alone.weights);
    }

    /// The fit's cost on an hour of speech (a synthetic recording: every ARPABET phone,
    /// 50–150 ms long, 32 expression dims at 30 fps):
    /// `cargo test --release --lib -- --ignored --nocapture mouth_model_on_an_hour`.
    #[test]
    #[ignore = "benchmark: reports the fit time on an hour of speech"]
    fn mouth_model_on_an_hour() {
        use crate::transcript::viseme::ARPABET;
        let (fps, dims) = (30.0, 32usize);
        let mut phones = Vec::new();
        let (mut t, mut seed) = (0.0, 12345u64);
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize
        };
        while t < 3600.0 {
            let label = ARPABET[next() % ARPABET.len()];
            let len = 0.05 + (next() % 100) as f64 * 1e-3;
            phones.push(phone(label, t, t + len));
            t += len;
        }
        let frames = (t * fps) as usize;
        let track = ExpressionTrack {
            dims,
            frames: (0..frames)
                .map(|i| {
                    Some(
                        (0..dims)
                            .map(|d| ((i * (d + 1)) % 97) as f32 / 97.0)
                            .collect(),
                    )
                })
                .collect(),
        };
        let t0 = std::time::Instant::now();
        let m = MouthModel::fit(&phones, &track, fps, frames as u32, &[], &LAMBDAS).unwrap();
        let fit = t0.elapsed();
        let timeline = PhoneTimeline::from_corpus(&phones);
        let mut out = vec![0f32; dims];
        let t1 = std::time::Instant::now();
        for i in 0..1000 {
            m.predict(&timeline, 100.0 + i as f64 / fps, &mut out);
        }
        let predict = t1.elapsed();
        eprintln!(
            "mouth model on {:.0} s of speech ({} phones, {frames} frames, {} features): fit {:.2} s, predict {:.1} µs per frame",
            t,
            phones.len(),
            m.feature_count(),
            fit.as_secs_f64(),
            predict.as_secs_f64() * 1e3
        );
        assert!(out.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn the_candidate_search_finds_the_least_error_and_skips_failures() {
        let errs = [5.0, 3.0, 2.0, 1.0, 4.0, 6.0];
        let mut calls = 0;
        let best = best_candidate(errs.len(), |i| {
            calls += 1;
            Some(errs[i])
        });
        assert_eq!(best, Some(3));
        assert!(calls < errs.len(), "{calls} evaluations");
        // Decreasing towards the start.
        assert_eq!(best_candidate(5, |i| Some(i as f64)), Some(0));
        // Failures are skipped; all failing gives none.
        assert_eq!(
            best_candidate(4, |i| (i != 1).then_some((i as f64 - 2.5).abs())),
            Some(2)
        );
        assert_eq!(best_candidate(3, |_| None), None);
        assert_eq!(best_candidate(0, |_| Some(0.0)), None);
    }

    #[test]
    fn cross_validation_penalises_noise_more_than_signal() {
        let (phones, mut track) = recording();
        let frames = track.frames.len() as u32;
        let lambdas = [0.1, 1.0, 10.0, 100.0, 1000.0];
        // Clean: δ₀ follows the phones exactly, a weak penalty fits best.
        let clean = MouthModel::fit(&phones, &track, 50.0, frames, &[], &lambdas).unwrap();
        // Noise: δ₀ is unrelated to the phones, a strong penalty fits best.
        let mut seed = 7u64;
        for f in track.frames.iter_mut().flatten() {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            f[0] = (seed >> 40) as f32 / (1u64 << 24) as f32;
        }
        let noisy = MouthModel::fit(&phones, &track, 50.0, frames, &[], &lambdas).unwrap();
        assert!(
            clean.lambda() < noisy.lambda(),
            "clean {} noisy {}",
            clean.lambda(),
            noisy.lambda()
        );
        assert!(clean.lambda() <= 10.0, "clean {}", clean.lambda());
        // A recording past CV_MAX_FRAMES is not cross-validated: the fixed penalty.
        let long =
            MouthModel::fit(&phones, &track, 50.0, CV_MAX_FRAMES + 1, &[], &lambdas).unwrap();
        assert_ne!(
            noisy.lambda(),
            LAMBDA,
            "the noisy fit must tell the cases apart"
        );
        assert_eq!(long.lambda(), LAMBDA);
    }

    #[test]
    fn cholesky_solves_a_small_system() {
        // [[4, 2], [2, 3]] x = [2, 1; 5, 1] (two right-hand sides).
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        let mut b = vec![2.0, 1.0, 5.0, 1.0];
        solve_spd(&mut a, &mut b, 2, 2).unwrap();
        // x₀ = (-0.5, 2), x₁ = (0.125, 0.25).
        let want = [-0.5, 0.125, 2.0, 0.25];
        for (g, w) in b.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{b:?}");
        }
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert!(solve_spd(&mut bad, &mut [1.0, 1.0], 2, 1).is_none());
    }
}
