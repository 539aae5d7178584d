//! The straightforward implementation of the same objective, as the paper describes it:
//! every piece of the query (memoized by position) matched by a full semi-global DP over
//! the whole corpus, then the best split by dynamic programming over cut points. No
//! limits, no index, one thread. The benchmark's baseline and a cross-check in tests.
//!
//! Must not share code paths with `matcher` beyond the cost functions.

use super::corpus::{Code, Corpus};
use super::cost::{SearchParams, INSERT};
use super::query::Query;

/// `C_match` of `code`/`dur` against the corpus, by the full DP (k × n cells).
pub(crate) fn c_match_plain(
    corpus: &Corpus,
    params: &SearchParams,
    code: &[Code],
    dur: &[f64],
) -> f64 {
    let n = corpus.len();
    let mut prev = vec![0.0f64; n + 1];
    let mut cur = vec![0.0f64; n + 1];
    for i in 1..=code.len() {
        cur[0] = i as f64;
        for j in 1..=n {
            let (v, dv) = (corpus.code[j - 1], corpus.dur[j - 1]);
            let diag = prev[j - 1] + params.swap(code[i - 1], dur[i - 1], v, dv);
            cur[j] = diag
                .min(prev[j] + INSERT)
                .min(cur[j - 1] + params.delete(v));
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The optimum of Eq. 2 by the straightforward method.
pub fn search_plain(corpus: &Corpus, params: &SearchParams, query: &Query) -> f64 {
    let code: Vec<Code> = query
        .phones
        .iter()
        .map(|p| corpus.codes.lookup(&p.label))
        .collect();
    let dur: Vec<f64> = query.phones.iter().map(|p| p.duration).collect();
    let m = code.len();
    // best[b] = optimum of Eq. 2 for the prefix W[..b).
    let mut best = vec![f64::INFINITY; m + 1];
    best[0] = 0.0;
    for b in 1..=m {
        for a in 0..b {
            let c = c_match_plain(corpus, params, &code[a..b], &dur[a..b]) + params.c_len(b - a);
            best[b] = best[b].min(best[a] + c);
        }
    }
    best[m]
}
