//! Leave-one-out evaluation of the planned mouth (`retake eval --leave-one-out`): every
//! sentence of the transcript is typed anew (its own text, as new words) and planned with its
//! own time range removed from the corpus, from what the mouth model learns, from the visual
//! lead's estimate and from the speaker's lexicon (`PlanOptions::exclude_from_corpus`); the
//! planned mouth is then compared with the real one over that sentence.
//!
//! Measured per sentence, and over all sentences weighted by their frames:
//! - `r`: Pearson correlation of the inner-lip distance (`FaceModel::mouth_opening` of δ)
//!   planned vs real, the real frames taken from the smoothed fit;
//! - `mae`: mean |planned − real| inner-lip distance, in face-model units;
//! - `seam_ratio` (whole run only): p99 of the frame-to-frame δ step at the plans' seams
//!   ([`seam_steps`]) over the p99 within the real footage ([`within_steps`]).
//!
//! The planned phones take the duration model's lengths, not the real ones, so the two are
//! compared through a time warp: a real frame at fraction u of phone k of word j is compared
//! with the planned trajectory at fraction u of planned phone k of word j ([`Warp::Phone`];
//! per word where the phones differ, or always with [`Warp::Word`]).
//!
//! With `fraction` F < 1 the corpus is only the first F of the footage (everything after
//! F × duration is excluded too); every sentence is still evaluated, each also held out, so
//! the numbers of different fractions are over the same sentences and frames.
//!
//! Pure computation: no printing, no UI; progress and cancellation through the
//! [`JobContext`].

use std::path::PathBuf;
use std::sync::Arc;

use serde::Serialize;

use crate::engine::blend::{
    FrameParams, MouthPrior, PlanError, PlanOptions, Planner, ProjectFaceParams,
};
use crate::engine::face::{FaceError, FaceParams};
use crate::engine::job::{Cancelled, JobContext};
use crate::engine::project::Project;
use crate::timeline::plan::{Plan, PlanFrame};
use crate::timeline::Word;
use crate::transcript::{EditError, Piece, Transaction};

/// A sentence with fewer usable real frames than this is not scored (r is noise there).
pub const MIN_FRAMES: usize = 5;

/// How real and planned time are matched (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Warp {
    /// Fraction of the word.
    Word,
    /// Fraction of the phone, where the planned word has as many phones as the real one.
    Phone,
}

/// What to measure; the default is what `retake eval --leave-one-out` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaveOneOutOptions {
    /// The corpus is the first `fraction` of the footage, in (0, 1].
    pub fraction: f64,
    pub warp: Warp,
    /// Remove each sentence from its own corpus (false: left in, the measurement's ceiling).
    pub held_out: bool,
    /// [`PlanOptions::mouth_model`] (0: the paper's blending of matched frames alone).
    pub mouth_model: f64,
    /// [`PlanOptions::mouth_prior`]: other speakers' mouths (fitted without this project).
    pub mouth_prior: Option<Arc<MouthPrior>>,
}

impl Default for LeaveOneOutOptions {
    fn default() -> Self {
        Self {
            fraction: 1.0,
            warp: Warp::Phone,
            held_out: true,
            mouth_model: PlanOptions::default().mouth_model,
            mouth_prior: None,
        }
    }
}

/// One sentence's scores.
#[derive(Debug, Clone, Serialize)]
pub struct SentenceScore {
    pub text: String,
    /// Real frames compared (usable face, inside the sentence's words).
    pub frames: usize,
    pub r: f64,
    pub mae: f64,
    /// Source span of the sentence's words, seconds.
    pub start_s: f64,
    pub end_s: f64,
    /// Standard deviation of the planned opening over that of the real one (1: the planned
    /// mouth moves as much as the real one).
    pub spread: f64,
    /// The visual lead the planner estimated without this sentence, seconds.
    pub visual_lead_s: f64,
}

/// A sentence that was not scored, and why.
#[derive(Debug, Clone, Serialize)]
pub struct SkippedSentence {
    pub text: String,
    pub start_s: Option<f64>,
    pub end_s: Option<f64>,
    pub reason: String,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct LeaveOneOutReport {
    /// Frame-weighted mean of the sentences' r.
    pub r: f64,
    /// Mean absolute inner-lip distance error over all compared frames (face-model units).
    pub mae: f64,
    /// `seam_p99 / within_p99`; `None` when the plans have no seam.
    pub seam_ratio: Option<f64>,
    /// Real frames compared, all sentences.
    pub frames: usize,
    pub fraction: f64,
    pub sentences: Vec<SentenceScore>,
    /// Median of the sentences' r.
    pub median_r: f64,
    /// Mean real inner-lip distance over the compared frames (to read `mae` against).
    pub mean_opening: f64,
    /// p99 of the frame-to-frame δ step at the plans' seams, and how many steps.
    pub seam_p99: Option<f64>,
    pub seam_steps: usize,
    /// p99 of the frame-to-frame δ step within the real footage (all of it), and how many.
    pub within_p99: f64,
    pub within_steps: usize,
    /// Source time after which nothing is in the corpus (the duration when `fraction` is 1).
    pub corpus_end_s: f64,
    pub warp: Warp,
    pub held_out: bool,
    pub mouth_model: f64,
    /// The other recordings the mouth model was pulled towards (`None`: none).
    pub mouth_prior: Option<PriorSummary>,
    pub skipped: Vec<SkippedSentence>,
}

/// What a leave-one-out run's [`MouthPrior`] was fitted on.
#[derive(Debug, Clone, Serialize)]
pub struct PriorSummary {
    /// Source videos of the other recordings.
    pub sources: Vec<String>,
    /// Their usable frames.
    pub frames: usize,
    /// The ridge penalty of the pooled fit (chosen leaving one recording out).
    pub lambda: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum LeaveOneOutError {
    #[error("{}: the project has no face tracking (expected face/ as `retake annotate` writes it)", .0.display())]
    NoFace(PathBuf),
    #[error("corpus fraction {0}: expected a number in (0, 1]")]
    Fraction(f64),
    #[error("{}: no sentence could be planned and scored ({reasons})", path.display())]
    NothingScored { path: PathBuf, reasons: String },
    #[error(transparent)]
    Face(#[from] FaceError),
    #[error(transparent)]
    Plan(PlanError),
    #[error(transparent)]
    Edit(#[from] EditError),
    #[error("leave-one-out evaluation cancelled")]
    Cancelled,
}

impl From<Cancelled> for LeaveOneOutError {
    fn from(_: Cancelled) -> Self {
        LeaveOneOutError::Cancelled
    }
}

impl From<PlanError> for LeaveOneOutError {
    fn from(e: PlanError) -> Self {
        match e {
            PlanError::Cancelled => LeaveOneOutError::Cancelled,
            e => LeaveOneOutError::Plan(e),
        }
    }
}

/// Euclidean length of the step from δ `a` to δ `b`.
fn step(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Frame-to-frame δ steps at a plan's seams: into every frame with a cross-fade
/// (`seam_weight > 0`) from the frame before, where both have δ.
pub fn seam_steps(plan: &Plan) -> Vec<f64> {
    plan.frames
        .windows(2)
        .filter(|w: &&[PlanFrame]| {
            w[1].seam_weight > 0.0 && !w[0].expression.is_empty() && !w[1].expression.is_empty()
        })
        .map(|w| step(&w[0].expression, &w[1].expression))
        .collect()
}

/// Frame-to-frame δ steps within untouched footage: consecutive source frames `0..frames`
/// that both have δ.
pub fn within_steps(params: &dyn FrameParams, frames: u32) -> Vec<f64> {
    (1..frames)
        .filter_map(|i| Some(step(params.expression(i - 1)?, params.expression(i)?)))
        .collect()
}

/// The 99th percentile (nearest rank below); `None` when `v` is empty.
pub fn p99(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[(v.len() * 99 / 100).min(v.len() - 1)])
}

/// Pearson correlation of `a` and `b` (over the shorter length).
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt().max(1e-12)
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Frame-weighted mean of `value` over `sentences`.
fn weighted(sentences: &[SentenceScore], value: impl Fn(&SentenceScore) -> f64) -> f64 {
    let frames: usize = sentences.iter().map(|s| s.frames).sum();
    sentences
        .iter()
        .map(|s| value(s) * s.frames as f64)
        .sum::<f64>()
        / frames.max(1) as f64
}

/// Planned and real inner-lip distance of sentence `s` in `plan` (see the module doc for
/// the warp).
fn compare(
    plan: &Plan,
    words: &[Word],
    s: std::ops::Range<usize>,
    fitted: &FaceParams,
    fps: f64,
    warp: Warp,
) -> (Vec<f64>, Vec<f64>) {
    let model = &fitted.model;
    // The planned phones in output order: [start_s, end_s].
    let mut planned_phones: Vec<[f64; 2]> = plan
        .regions
        .iter()
        .flat_map(|r| &r.matches)
        .flat_map(|m| m.query_out_s.iter().copied())
        .collect();
    planned_phones.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let opening = |f: &PlanFrame| {
        (!f.expression.is_empty()).then(|| f64::from(model.mouth_opening(&f.expression)))
    };
    let (mut planned, mut real) = (Vec::new(), Vec::new());
    for (j, w) in words[s.clone()].iter().enumerate() {
        let (Some(a), Some(b), Some(o)) = (w.start, w.end, plan.word_times.get(s.start + j)) else {
            continue;
        };
        let mine: Vec<[f64; 2]> = planned_phones
            .iter()
            .filter(|p| (o[0]..o[1]).contains(&(0.5 * (p[0] + p[1]))))
            .copied()
            .collect();
        // (real span, planned span) pairs to warp between.
        let pieces: Vec<([f64; 2], [f64; 2])> =
            if warp == Warp::Phone && mine.len() == w.phones.len() && !mine.is_empty() {
                w.phones
                    .iter()
                    .zip(&mine)
                    .map(|(p, q)| ([p.start.0, p.end.0], *q))
                    .collect()
            } else {
                vec![([a.0, b.0], *o)]
            };
        for i in (a.0 * fps).round() as usize..(b.0 * fps).round() as usize {
            let Some(fit) = fitted.smoothed.get(i).filter(|f| f.usable) else {
                continue;
            };
            let t = i as f64 / fps;
            let Some((ra, pa)) = pieces.iter().find(|(r, _)| t < r[1]).or(pieces.last()) else {
                continue;
            };
            let u = ((t - ra[0]) / (ra[1] - ra[0]).max(1e-6)).clamp(0.0, 1.0);
            // The planned trajectory at the warped instant (linear between its frames).
            let x = ((pa[0] + u * (pa[1] - pa[0])) * plan.fps).max(0.0);
            let (k, f) = (x.floor() as usize, x.fract());
            let at = |k: usize| plan.frames.get(k).and_then(opening);
            let m = match (at(k), at(k + 1)) {
                (Some(a), Some(b)) => Some(a + f * (b - a)),
                (a, _) => a,
            };
            if let Some(m) = m {
                planned.push(m);
                real.push(f64::from(model.mouth_opening(&fit.expression)));
            }
        }
    }
    (planned, real)
}

/// The transaction that types sentence `s` anew (the words before and after copied, the
/// sentence's words new and untimed) and the edited words it makes.
fn retyped(
    words: &[Word],
    s: std::ops::Range<usize>,
) -> Result<(Transaction, Vec<Word>), EditError> {
    let new: Vec<Word> = words[s.clone()]
        .iter()
        .map(|w| Word::untimed(w.text.clone()))
        .collect();
    let pieces = vec![
        Piece::Source {
            start: 0,
            end: s.start,
        },
        Piece::New { words: new },
        Piece::Source {
            start: s.end,
            end: words.len(),
        },
    ];
    let tx = Transaction::from_pieces(words.len(), pieces)?;
    let edited = tx.apply(words)?;
    Ok((tx, edited))
}

/// Leave-one-out evaluation of `project` (see the module doc).
pub fn leave_one_out(
    project: &Project,
    options: &LeaveOneOutOptions,
    ctx: &JobContext,
) -> Result<LeaveOneOutReport, LeaveOneOutError> {
    let f = options.fraction;
    if !(f > 0.0 && f <= 1.0) {
        return Err(LeaveOneOutError::Fraction(f));
    }
    let dir = project.dir();
    let face =
        ProjectFaceParams::load(dir)?.ok_or_else(|| LeaveOneOutError::NoFace(dir.to_path_buf()))?;
    let fitted = FaceParams::load(&dir.join("face"))?;
    let media = &project.meta.media;
    let fps = media.fps;
    let corpus_end_s = f * media.duration_s;
    let words = &project.transcript.words;
    let sentences = crate::transcript::sentences(words);
    let n = sentences.len().max(1) as f32;
    let (mut scored, mut skipped, mut seams) = (Vec::new(), Vec::new(), Vec::new());
    let (mut abs_sum, mut opening_sum) = (0.0, 0.0);
    for (k, s) in sentences.into_iter().enumerate() {
        ctx.check_cancelled()?;
        // The planner's progress fills this sentence's share, under the sentence's name.
        let stage = format!("sentence {} of {}", k + 1, n as usize);
        let (from, to) = (k as f32 / n, (k + 1) as f32 / n);
        ctx.report(from, &stage);
        let parent = ctx.clone();
        let sub = JobContext::new(ctx.cancel_token().clone(), move |p| {
            parent.report(from + (to - from) * p.fraction, &stage)
        });
        let text: Vec<&str> = words[s.clone()].iter().map(|w| w.text.as_str()).collect();
        let text = text.join(" ");
        let (Some(t0), Some(t1)) = (words[s.start].start, words[s.end - 1].end) else {
            skipped.push(SkippedSentence {
                text,
                start_s: None,
                end_s: None,
                reason: "its words are not aligned".into(),
            });
            continue;
        };
        let mut exclude = Vec::new();
        if options.held_out {
            exclude.push([t0.0, t1.0]);
        }
        if f < 1.0 {
            exclude.push([corpus_end_s, f64::INFINITY]);
        }
        let plan_options = PlanOptions {
            exclude_from_corpus: exclude,
            mouth_model: options.mouth_model,
            mouth_prior: options.mouth_prior.clone(),
            ..PlanOptions::default()
        };
        let planner = Planner::open(project, Some(&face), plan_options)?;
        let (tx, edited) = retyped(words, s.clone())?;
        let skip = |reason: String| SkippedSentence {
            text: text.clone(),
            start_s: Some(t0.0),
            end_s: Some(t1.0),
            reason,
        };
        let plan = match planner.plan_transaction(&tx, &edited, &sub) {
            Ok(plan) => plan,
            Err(PlanError::Cancelled) => return Err(LeaveOneOutError::Cancelled),
            Err(e) => {
                skipped.push(skip(format!("not planned: {e}")));
                continue;
            }
        };
        let (planned, real) = compare(&plan, words, s, &fitted, fps, options.warp);
        if real.len() < MIN_FRAMES {
            skipped.push(skip(format!(
                "{} usable frames (fewer than {MIN_FRAMES})",
                real.len()
            )));
            continue;
        }
        seams.extend(seam_steps(&plan));
        let abs: f64 = planned.iter().zip(&real).map(|(a, b)| (a - b).abs()).sum();
        abs_sum += abs;
        opening_sum += real.iter().sum::<f64>();
        scored.push(SentenceScore {
            frames: real.len(),
            r: pearson(&planned, &real),
            mae: abs / real.len() as f64,
            start_s: t0.0,
            end_s: t1.0,
            spread: std_dev(&planned) / std_dev(&real).max(1e-12),
            visual_lead_s: plan.visual_lead_s,
            text,
        });
    }
    if scored.is_empty() {
        let reasons: Vec<String> = skipped
            .iter()
            .map(|s| format!("\"{}\": {}", s.text, s.reason))
            .collect();
        return Err(LeaveOneOutError::NothingScored {
            path: dir.to_path_buf(),
            reasons: if reasons.is_empty() {
                "the transcript has no sentence".into()
            } else {
                reasons.join("; ")
            },
        });
    }
    ctx.report(1.0, "seams");
    let frames: usize = scored.iter().map(|s| s.frames).sum();
    let within = within_steps(&face, media.frames);
    let within_n = within.len();
    let within_p99 = p99(within).unwrap_or(0.0);
    let seam_n = seams.len();
    let seam_p99 = p99(seams);
    let median_r = {
        let mut v: Vec<f64> = scored.iter().map(|s| s.r).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok(LeaveOneOutReport {
        r: weighted(&scored, |s| s.r),
        mae: abs_sum / frames as f64,
        seam_ratio: seam_p99.map(|a| a / within_p99.max(1e-12)),
        frames,
        fraction: f,
        median_r,
        mean_opening: opening_sum / frames as f64,
        seam_p99,
        seam_steps: seam_n,
        within_p99,
        within_steps: within_n,
        corpus_end_s,
        warp: options.warp,
        held_out: options.held_out,
        mouth_model: options.mouth_model,
        mouth_prior: options.mouth_prior.as_deref().map(|p| PriorSummary {
            sources: p.sources.clone(),
            frames: p.frames,
            lambda: p.lambda(),
        }),
        sentences: scored,
        skipped,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn pearson_of_a_line_is_one_and_of_its_mirror_minus_one() {
        let a = [1.0, 2.0, 3.0, 5.0];
        let b: Vec<f64> = a.iter().map(|x| 2.0 * x + 1.0).collect();
        let c: Vec<f64> = a.iter().map(|x| -x).collect();
        assert!((pearson(&a, &b) - 1.0).abs() < 1e-12);
        assert!((pearson(&a, &c) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn p99_is_the_nearest_rank_below() {
        assert_eq!(p99(Vec::new()), None);
        assert_eq!(p99(vec![3.0]), Some(3.0));
        let v: Vec<f64> = (0..200).rev().map(f64::from).collect();
        assert_eq!(p99(v), Some(198.0));
    }

    #[test]
    fn retyping_a_sentence_makes_its_words_new() {
        let words: Vec<Word> = ["a", "b.", "c", "d."]
            .iter()
            .map(|t| Word::untimed(t.to_string()))
            .collect();
        let (tx, edited) = retyped(&words, 2..4).unwrap();
        let texts: Vec<&str> = edited.iter().map(|w| w.text.as_str()).collect();
        assert_eq!(texts, ["a", "b.", "c", "d."]);
        assert_eq!(tx.pieces().len(), 2);
        assert!(matches!(&tx.pieces()[1], Piece::New { words } if words.len() == 2));
    }
}
