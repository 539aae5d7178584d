//! The incremental, cancellable search handle: solves Eq. 2 over every split of the query,
//! matching each distinct piece once and remembering the outcome across queries.
//!
//! Pieces are solved shortest first. For a piece `W[a..b)`, `S` = the best cost of covering
//! it with two or more shorter pieces (already known); the piece alone can only be chosen if
//! `C_match + φ/|W| ≤ S`, so it is matched under the limit `S − φ/|W|` (see `matcher`). The
//! limit depends only on the piece's own phones, so outcomes are cached by content and stay
//! valid for every later query: typing one more word matches only the new pieces.
//!
//! A newer `search` on the same handle (or the caller's cancel token) cancels the older one;
//! what the cancelled search already matched stays cached. Must not do I/O.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;

use super::corpus::{Code, Corpus};
use super::cost::SearchParams;
use super::matcher::{estimate_cells, match_piece, Op, Outcome, Piece, PieceMatch};
use super::query::Query;
use super::result::{SearchResult, SearchStats, Segment};
use super::SearchError;
use crate::engine::job::{Cancelled, JobContext};

/// A piece's identity for the cache: phoneme, viseme and exact length of each phone.
type PieceKey = Vec<(u16, u16, u64)>;

/// Search handle over one corpus with fixed parameters.
pub struct Searcher {
    corpus: Arc<Corpus>,
    params: SearchParams,
    cache: Mutex<HashMap<PieceKey, Arc<Outcome>>>,
    generation: AtomicU64,
    cells: AtomicU64,
    searches: AtomicU64,
}

/// Relative slack on limits so rounding in `S − φ/|W|` never hides a tie.
const SLACK: f64 = 1e-9;

/// Levels with less estimated work than this are matched on the calling thread.
const PARALLEL_CELLS: usize = 200_000;

enum Choice {
    Piece(Arc<Outcome>),
    Split(usize),
}

impl Searcher {
    pub fn new(corpus: Arc<Corpus>, params: SearchParams) -> Result<Self, SearchError> {
        if !params.is_valid() {
            return Err(SearchError::BadQuery(format!(
                "χ = {} and φ = {} must be finite and ≥ 0",
                params.chi, params.phi
            )));
        }
        Ok(Self {
            corpus,
            params,
            cache: Mutex::new(HashMap::new()),
            generation: AtomicU64::new(0),
            cells: AtomicU64::new(0),
            searches: AtomicU64::new(0),
        })
    }

    pub fn corpus(&self) -> &Corpus {
        &self.corpus
    }

    pub fn params(&self) -> &SearchParams {
        &self.params
    }

    /// DP cells computed by every search on this handle so far.
    pub fn cells_computed(&self) -> u64 {
        self.cells.load(Ordering::Relaxed)
    }

    /// Searches started on this handle so far (cancelled ones included).
    pub fn searches_started(&self) -> u64 {
        self.searches.load(Ordering::Relaxed)
    }

    /// Cancel the search in flight, if any.
    pub fn cancel_current(&self) {
        self.generation.fetch_add(1, Ordering::SeqCst);
    }

    /// Forget cached piece outcomes.
    pub fn clear_cache(&self) {
        if let Ok(mut c) = self.cache.lock() {
            c.clear();
        }
    }

    fn cached(&self, key: &PieceKey) -> Option<Arc<Outcome>> {
        self.cache.lock().ok().and_then(|c| c.get(key).cloned())
    }

    /// Solve Eq. 2 for `query`. Cancels any older search on this handle; returns
    /// [`SearchError::Cancelled`] if a newer one (or `ctx`) cancels this one.
    pub fn search(&self, query: &Query, ctx: &JobContext) -> Result<SearchResult, SearchError> {
        let t0 = Instant::now();
        let gen = self.generation.fetch_add(1, Ordering::SeqCst) + 1;
        self.searches.fetch_add(1, Ordering::Relaxed);
        let abort =
            || ctx.cancel_token().is_cancelled() || self.generation.load(Ordering::SeqCst) != gen;
        let m = query.len();
        if m == 0 {
            return Err(SearchError::BadQuery("the query has no phones".into()));
        }
        let code: Vec<Code> = query
            .phones
            .iter()
            .map(|p| self.corpus.codes.lookup(&p.label))
            .collect();
        let dur: Vec<f64> = query.phones.iter().map(|p| p.duration).collect();
        let key_of = |a: usize, b: usize| -> PieceKey {
            (a..b)
                .map(|i| (code[i].phoneme, code[i].viseme, dur[i].to_bits()))
                .collect()
        };
        let idx = |a: usize, b: usize| a * (m + 1) + b;
        let mut best = vec![f64::INFINITY; (m + 1) * (m + 1)];
        let mut choice: Vec<Option<Choice>> = (0..(m + 1) * (m + 1)).map(|_| None).collect();
        let mut stats = SearchStats::default();
        for len in 1..=m {
            if abort() {
                return Err(SearchError::Cancelled);
            }
            ctx.report((len - 1) as f32 / m as f32, "matching query pieces");
            // S and the limit of every piece of this length.
            let mut level: Vec<(usize, f64, usize, PieceKey, f64)> = Vec::new();
            for a in 0..=m - len {
                let b = a + len;
                let (mut s, mut cut) = (f64::INFINITY, 0);
                for c in a + 1..b {
                    let v = best[idx(a, c)] + best[idx(c, b)];
                    if v < s {
                        (s, cut) = (v, c);
                    }
                }
                let limit = (s - self.params.c_len(len)).min(len as f64);
                let limit = limit + SLACK * limit.abs().max(1.0);
                level.push((a, s, cut, key_of(a, b), limit));
            }
            let mut todo: Vec<(PieceKey, f64)> = Vec::new();
            for (_, _, _, key, limit) in &level {
                let usable = self.cached(key).is_some_and(|o| match &*o {
                    Outcome::Exact(_) => true,
                    Outcome::Above(l) => *l >= *limit,
                });
                if usable || todo.iter().any(|(k, _)| k == key) {
                    stats.pieces_reused += 1;
                } else {
                    todo.push((key.clone(), *limit));
                }
            }
            let unpack = |key: &PieceKey| -> (Vec<Code>, Vec<f64>) {
                key.iter()
                    .map(|&(p, v, d)| {
                        (
                            Code {
                                phoneme: p,
                                viseme: v,
                            },
                            f64::from_bits(d),
                        )
                    })
                    .unzip()
            };
            let work: usize = todo
                .iter()
                .map(|(key, limit)| {
                    let (pc, pd) = unpack(key);
                    estimate_cells(
                        &self.corpus,
                        &self.params,
                        &Piece {
                            code: &pc,
                            dur: &pd,
                        },
                        *limit,
                    )
                })
                .sum();
            let run = |(key, limit): (PieceKey, f64)| {
                let (pc, pd) = unpack(&key);
                let piece = Piece {
                    code: &pc,
                    dur: &pd,
                };
                let mut cells = 0u64;
                let r = match_piece(
                    &self.corpus,
                    &self.params,
                    &piece,
                    limit,
                    &abort,
                    &mut cells,
                );
                (key, r, cells)
            };
            // Waking threads costs more than a few hundred thousand cells of work.
            let done: Vec<(PieceKey, Result<Outcome, Cancelled>, u64)> =
                if work >= PARALLEL_CELLS && todo.len() > 1 {
                    todo.into_par_iter().map(run).collect()
                } else {
                    todo.into_iter().map(run).collect()
                };
            let mut cancelled = false;
            if let Ok(mut cache) = self.cache.lock() {
                for (key, r, cells) in done {
                    stats.cells += cells;
                    self.cells.fetch_add(cells, Ordering::Relaxed);
                    match r {
                        Ok(o) => {
                            stats.pieces_matched += 1;
                            cache.insert(key, Arc::new(o));
                        }
                        Err(Cancelled) => cancelled = true,
                    }
                }
            }
            if cancelled {
                return Err(SearchError::Cancelled);
            }
            for (a, s, cut, key, _) in level {
                let b = a + len;
                let outcome = self.cached(&key).ok_or_else(|| {
                    SearchError::Internal("a matched piece left the cache".into())
                })?;
                let alone = match &*outcome {
                    Outcome::Exact(pm) => pm.cost + self.params.c_len(len),
                    Outcome::Above(_) => f64::INFINITY,
                };
                if alone <= s {
                    best[idx(a, b)] = alone;
                    choice[idx(a, b)] = Some(Choice::Piece(outcome));
                } else {
                    best[idx(a, b)] = s;
                    choice[idx(a, b)] = Some(Choice::Split(cut));
                }
            }
        }
        let mut segments = Vec::new();
        self.collect(&choice, &idx, 0, m, &mut segments)?;
        ctx.report(1.0, "search done");
        Ok(SearchResult {
            cost: best[idx(0, m)],
            segments,
            elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
            query: query.labels(),
            stats,
        })
    }

    fn collect(
        &self,
        choice: &[Option<Choice>],
        idx: &dyn Fn(usize, usize) -> usize,
        a: usize,
        b: usize,
        out: &mut Vec<Segment>,
    ) -> Result<(), SearchError> {
        match choice.get(idx(a, b)).and_then(Option::as_ref) {
            Some(Choice::Split(c)) if *c > a && *c < b => {
                self.collect(choice, idx, a, *c, out)?;
                self.collect(choice, idx, *c, b, out)
            }
            Some(Choice::Piece(o)) => match &**o {
                Outcome::Exact(pm) => {
                    out.push(self.segment(pm, a, b));
                    Ok(())
                }
                Outcome::Above(_) => Err(SearchError::Internal("chose an unmatched piece".into())),
            },
            _ => Err(SearchError::Internal(format!(
                "no choice for piece {a}..{b}"
            ))),
        }
    }

    fn segment(&self, pm: &PieceMatch, a: usize, b: usize) -> Segment {
        let (mut q, mut c) = (a, pm.start);
        let mut pairs = Vec::with_capacity(pm.ops.len());
        for op in &pm.ops {
            match op {
                Op::Swap => {
                    pairs.push((Some(q), Some(c)));
                    q += 1;
                    c += 1;
                }
                Op::Insert => {
                    pairs.push((Some(q), None));
                    q += 1;
                }
                Op::Delete => {
                    pairs.push((None, Some(c)));
                    c += 1;
                }
            }
        }
        let corpus = &self.corpus;
        Segment {
            query_start: a,
            query_end: b,
            corpus_start: pm.start,
            corpus_end: pm.end,
            cost: pm.cost,
            len_cost: self.params.c_len(b - a),
            pairs,
            start_s: corpus.time_at(pm.start),
            end_s: if pm.end > pm.start {
                corpus.time_at(pm.end - 1) + corpus.duration(pm.end - 1).unwrap_or(0.0)
            } else {
                corpus.time_at(pm.start)
            },
            corpus_labels: corpus
                .labels
                .get(pm.start..pm.end)
                .map(<[String]>::to_vec)
                .unwrap_or_default(),
        }
    }
}

/// Search once (no reuse across calls).
pub fn search(
    corpus: Arc<Corpus>,
    query: &Query,
    params: SearchParams,
    ctx: &JobContext,
) -> Result<SearchResult, SearchError> {
    Searcher::new(corpus, params)?.search(query, ctx)
}
