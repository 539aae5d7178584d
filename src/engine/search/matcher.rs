//! `C_match` of one query piece against the whole corpus (free start and end), restricted
//! to alignments that cost at most a limit: the exact optimum when it is within the limit,
//! otherwise the fact that it is above.
//!
//! Two exact paths, chosen by the limit:
//! - limit < 1: an insertion or a deletion alone costs 1, so every alignment within the limit
//!   is a pure run of swaps (a diagonal). Only corpus positions whose phoneme group can start
//!   such a run are tried (a lower bound of Eq. 1 per group, from the group's duration
//!   range), and each run stops as soon as its running sum passes the best cost so far.
//! - limit ≥ 1: the full semi-global Levenshtein DP, column by column over the corpus, with
//!   Ukkonen's cut-off: a cell above the limit (or above the best complete match so far) can
//!   never be on a better path, because every step costs ≥ 0; only rows up to the last live
//!   one (plus the vertical chain above it) are computed. The alignment is then recovered
//!   from a small window DP ending at the best end (an optimal match spans ≤ 2k phones).
//!
//! Must not allocate per corpus phone or depend on the order pieces are matched in: the same
//! piece and limit always do the same work (the incremental tests count cells).

use super::corpus::{Code, Corpus};
use super::cost::{SearchParams, INSERT};
use crate::engine::job::Cancelled;

/// One step of an alignment, in order along the query and the corpus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Op {
    /// Query phone matched to corpus phone (Eq. 1).
    Swap,
    /// Query phone with no corpus partner (cost 1).
    Insert,
    /// Corpus phone skipped inside the match (cost 1).
    Delete,
}

/// The best match of one piece.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PieceMatch {
    pub cost: f64,
    /// Matched corpus phones `start..end` (empty when every query phone is inserted).
    pub start: usize,
    pub end: usize,
    pub ops: Vec<Op>,
}

/// What matching a piece under a limit found.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Outcome {
    Exact(PieceMatch),
    /// Every alignment costs more than this limit.
    Above(f64),
}

/// The piece to match: codes and durations of its phones.
pub(crate) struct Piece<'a> {
    pub code: &'a [Code],
    pub dur: &'a [f64],
}

/// How often the loops look at the abort flag.
const POLL: usize = 4096;

/// Match `piece` against `corpus`, exactly, when its optimum is ≤ `limit`.
pub(crate) fn match_piece(
    corpus: &Corpus,
    params: &SearchParams,
    piece: &Piece,
    limit: f64,
    abort: &(dyn Fn() -> bool + Sync),
    cells: &mut u64,
) -> Result<Outcome, Cancelled> {
    if piece.code.is_empty() {
        return Ok(Outcome::Exact(PieceMatch {
            cost: 0.0,
            start: 0,
            end: 0,
            ops: Vec::new(),
        }));
    }
    if piece.code.len() == 1 {
        Ok(single(
            corpus,
            params,
            piece.code[0],
            piece.dur[0],
            limit,
            cells,
        ))
    } else if limit < INSERT {
        diagonal(corpus, params, piece, limit, abort, cells)
    } else {
        banded(corpus, params, piece, limit, abort, cells)
    }
}

/// About how many cells [`match_piece`] will compute (to decide whether threads pay off).
pub(crate) fn estimate_cells(
    corpus: &Corpus,
    params: &SearchParams,
    piece: &Piece,
    limit: f64,
) -> usize {
    match piece.code.len() {
        0 => 0,
        1 => 3 * corpus.groups.len(),
        k if limit < INSERT => corpus
            .groups
            .iter()
            .filter(|g| group_bound(params, piece.code[0], piece.dur[0], g) <= limit)
            .map(|g| g.positions.len())
            .sum::<usize>()
            .saturating_mul(k.min(2)),
        k => corpus.len().saturating_mul(k),
    }
}

/// Lower bound of Eq. 1 for query phone (`q`, `dq`) against any phone of group `g`.
fn group_bound(params: &SearchParams, q: Code, dq: f64, g: &super::corpus::Group) -> f64 {
    if g.positions.is_empty() || (params.silence_barrier && g.code.is_silence() && !q.is_silence())
    {
        return f64::INFINITY;
    }
    let nearest = dq.clamp(g.dur_min, g.dur_max);
    SearchParams::c_vis(q, g.code) * (dq + g.dur_min) + params.chi * (dq - nearest).abs()
}

/// A single query phone: its best swap anywhere (or 1, inserted with no partner). Eq. 1
/// against one phoneme group is convex and piecewise linear in the corpus length `dv` (slope
/// `C_vis − χ` below `dq`, `C_vis + χ` above), so its minimum over the group is at the
/// shortest instance or at an instance next to `dq` in the group's length order.
fn single(
    corpus: &Corpus,
    params: &SearchParams,
    q: Code,
    dq: f64,
    limit: f64,
    cells: &mut u64,
) -> Outcome {
    let mut best: Option<(f64, usize)> = None;
    for g in &corpus.groups {
        if g.by_duration.is_empty() || group_bound(params, q, dq, g) > best.map_or(INSERT, |b| b.0)
        {
            continue;
        }
        let at = g.by_duration.partition_point(|e| e.0 < dq);
        // The first entry of a run of equal lengths has the smallest position.
        let first_of = |i: usize| g.by_duration.partition_point(|e| e.0 < g.by_duration[i].0);
        let mut candidates = vec![0];
        if at < g.by_duration.len() {
            candidates.push(at);
        }
        if at > 0 {
            candidates.push(first_of(at - 1));
        }
        for i in candidates {
            let (dv, pos) = g.by_duration[i];
            let c = params.swap(q, dq, g.code, dv);
            *cells += 1;
            let pos = pos as usize;
            if best.is_none_or(|(b, bp)| c < b || (c == b && pos < bp)) {
                best = Some((c, pos));
            }
        }
    }
    let m = match best {
        Some((c, pos)) if c <= INSERT => PieceMatch {
            cost: c,
            start: pos,
            end: pos + 1,
            ops: vec![Op::Swap],
        },
        _ => PieceMatch {
            cost: INSERT,
            start: 0,
            end: 0,
            ops: vec![Op::Insert],
        },
    };
    if m.cost <= limit {
        Outcome::Exact(m)
    } else {
        Outcome::Above(limit)
    }
}

fn diagonal(
    corpus: &Corpus,
    params: &SearchParams,
    piece: &Piece,
    limit: f64,
    abort: &(dyn Fn() -> bool + Sync),
    cells: &mut u64,
) -> Result<Outcome, Cancelled> {
    let k = piece.code.len();
    let n = corpus.len();
    if k > n {
        return Ok(Outcome::Above(limit));
    }
    let (q0, d0) = (piece.code[0], piece.dur[0]);
    let mut best = limit;
    let mut best_start: Option<usize> = None;
    let mut polled = 0usize;
    for g in &corpus.groups {
        if g.positions.is_empty() || group_bound(params, q0, d0, g) > best {
            continue;
        }
        for &s in &g.positions {
            let s = s as usize;
            if s + k > n {
                break;
            }
            polled += 1;
            if polled.is_multiple_of(POLL) && abort() {
                return Err(Cancelled);
            }
            let mut sum = 0.0;
            let mut whole = true;
            for t in 0..k {
                sum += params.swap(
                    piece.code[t],
                    piece.dur[t],
                    corpus.code[s + t],
                    corpus.dur[s + t],
                );
                *cells += 1;
                if sum > best {
                    whole = false;
                    break;
                }
            }
            if whole
                && (best_start.is_none()
                    || sum < best
                    || best_start.is_some_and(|b| s < b && sum == best))
            {
                best = sum;
                best_start = Some(s);
            }
        }
    }
    Ok(match best_start {
        Some(s) => Outcome::Exact(PieceMatch {
            cost: best,
            start: s,
            end: s + k,
            ops: vec![Op::Swap; k],
        }),
        None => Outcome::Above(limit),
    })
}

fn banded(
    corpus: &Corpus,
    params: &SearchParams,
    piece: &Piece,
    limit: f64,
    abort: &(dyn Fn() -> bool + Sync),
    cells: &mut u64,
) -> Result<Outcome, Cancelled> {
    let k = piece.code.len();
    let cap = limit.min(k as f64);
    // col[i] = D[i][j]: best cost of query prefix i ending after corpus phone j (free start).
    let mut col: Vec<f64> = (0..=k)
        .map(|i| {
            if i as f64 <= cap {
                i as f64
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let mut active = col.iter().rposition(|v| v.is_finite()).unwrap_or(0);
    let (mut best, mut best_end) = if col[k].is_finite() {
        (col[k], Some(0))
    } else {
        (f64::INFINITY, None)
    };
    for j in 0..corpus.len() {
        if j % POLL == POLL - 1 && abort() {
            return Err(Cancelled);
        }
        let thr = cap.min(best);
        let (v, dv) = (corpus.code[j], corpus.dur[j]);
        let del = params.delete(v);
        let mut diag_src = col[0];
        let mut last = 0;
        for i in 1..=k {
            let up = col[i];
            let diag = diag_src + params.swap(piece.code[i - 1], piece.dur[i - 1], v, dv);
            let mut val = diag.min(up + del).min(col[i - 1] + INSERT);
            if val > thr {
                val = f64::INFINITY;
            }
            *cells += 1;
            diag_src = up;
            col[i] = val;
            if val.is_finite() {
                last = i;
            } else if i > active {
                break;
            }
        }
        active = last;
        if col[k] < best {
            best = col[k];
            best_end = Some(j + 1);
        }
    }
    match best_end {
        Some(end) if best <= cap => Ok(Outcome::Exact(window(corpus, params, piece, end, cells))),
        _ => Ok(Outcome::Above(limit)),
    }
}

/// The optimal alignment of `piece` whose match ends at corpus position `end`: a full DP
/// over the `2k` corpus phones before it (enough: an alignment of cost ≤ k has ≤ k
/// deletions and ≤ k swaps), then the trace back.
pub(crate) fn window(
    corpus: &Corpus,
    params: &SearchParams,
    piece: &Piece,
    end: usize,
    cells: &mut u64,
) -> PieceMatch {
    let k = piece.code.len();
    let from = end.saturating_sub(2 * k);
    let w = end - from;
    let at = |i: usize, j: usize| i * (w + 1) + j;
    let mut d = vec![0.0f64; (k + 1) * (w + 1)];
    for i in 1..=k {
        d[at(i, 0)] = i as f64;
        for j in 1..=w {
            let (v, dv) = (corpus.code[from + j - 1], corpus.dur[from + j - 1]);
            let diag =
                d[at(i - 1, j - 1)] + params.swap(piece.code[i - 1], piece.dur[i - 1], v, dv);
            d[at(i, j)] = diag
                .min(d[at(i, j - 1)] + params.delete(v))
                .min(d[at(i - 1, j)] + INSERT);
            *cells += 1;
        }
    }
    let cost = d[at(k, w)];
    let mut ops = Vec::with_capacity(2 * k);
    let (mut i, mut j) = (k, w);
    while i > 0 {
        let here = d[at(i, j)];
        if j > 0 {
            let (v, dv) = (corpus.code[from + j - 1], corpus.dur[from + j - 1]);
            let swap = params.swap(piece.code[i - 1], piece.dur[i - 1], v, dv);
            if d[at(i - 1, j - 1)] + swap == here {
                ops.push(Op::Swap);
                i -= 1;
                j -= 1;
                continue;
            }
        }
        if d[at(i - 1, j)] + INSERT == here || j == 0 {
            ops.push(Op::Insert);
            i -= 1;
        } else {
            ops.push(Op::Delete);
            j -= 1;
        }
    }
    ops.reverse();
    PieceMatch {
        cost,
        start: from + j,
        end,
        ops,
    }
}
