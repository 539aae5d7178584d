//! Viseme search (paper sec. 3.3): split the query's phones into pieces and find, for each,
//! the best-matching run of phones anywhere in the recording — the exact optimum of Eq. 2,
//! in milliseconds on an hour of speech, incrementally as the user types.
//!
//! # Objective (exactly as published)
//! `C_match(W_i, V)` is a Levenshtein distance with insert = delete = 1 and the swap cost of
//! Eq. 1, `C_vis(v, w)(|v| + |w|) + χ||v| − |w||` (`C_vis` ∈ {0, 0.5, 1}: same phoneme —
//! ARPABET symbol without stress —, same viseme of Table 1, otherwise), minimized over every
//! corpus range (free start and end). Eq. 2 adds `C_len = φ/|W_i|` per piece and takes the
//! minimum over every split of the query. χ and φ are [`SearchParams`] (paper: 1e-4, 1e-3).
//!
//! # Silences
//! A corpus silence (`sp`) may only be matched to a query silence: skipping it or swapping
//! it with speech is forbidden ([`SearchParams::silence_barrier`], on by default), so a
//! match never spans a pause unless the query asks for one there (a silent mouth copied
//! into a word, or a jump across a pause, would show). A query `sp` can still match speech
//! at `C_vis = 1`. With the barrier off, `sp` is simply viseme v17 (the literal objective).
//!
//! # How it is fast, and why it stays exact
//! - **Memoization by content, shortest pieces first** (`searcher`): each distinct piece is
//!   matched once per handle and cached across queries.
//! - **Limits that cannot change the answer**: a piece is only worth using if
//!   `C_match + φ/|W| ≤ S`, where `S` is the best cost of covering the same phones with
//!   shorter pieces (known, since shorter pieces are solved first). So each piece is matched
//!   under the limit `S − φ/|W|`; above it the optimum of Eq. 2 provably uses a split, and
//!   the piece's exact cost is not needed. This limit is a function of the piece alone,
//!   hence cache-safe. With the paper's φ the limit is usually ≪ 1.
//! - **Limit < 1 ⇒ pure diagonals** (`matcher`): any insertion or deletion costs 1, so the
//!   only alignments under the limit are runs of swaps. Candidate starts come from a
//!   per-phoneme position index, filtered by a lower bound of Eq. 1 per phoneme group
//!   (C_vis and the group's duration range); each run stops once its sum passes the best so
//!   far. This is the common case and costs about (occurrences of the first phone) cells.
//! - **Limit ≥ 1 ⇒ banded DP**: the full semi-global DP with Ukkonen's cut-off (all costs are
//!   ≥ 0, so cells above the limit or above the best complete match can be dropped); the
//!   alignment is recovered from a 2k-wide window. Used for single phones (limit 1) and for
//!   queries whose phones match badly.
//! - **rayon** across the pieces of each length; the corpus is a structure of arrays
//!   (codes, durations) so the inner loops are branch-light and contiguous. Bit-parallel
//!   Myers/Hyyrö DP does not apply: the costs are real-valued, not unit.
//!
//! Modules: [`corpus`] (the recording as arrays), [`query`] (the query and the duration
//! model), [`cost`] (Eq. 1 and 3), `matcher` (one piece), [`searcher`] (Eq. 2, cache,
//! cancellation), [`result`], [`plain`] (the straightforward DP, the benchmark's baseline),
//! [`stats`] (Appendix A: `corpus-stats`), [`bench`] (the synthetic 1-hour benchmark).
//!
//! Must not do file I/O, except [`write_corpus_stats`], which writes the
//! corpus-stats report into the folder it is given.

pub mod bench;
pub mod corpus;
pub mod cost;
mod matcher;
pub mod plain;
mod plot;
pub mod query;
pub mod result;
pub mod searcher;
pub mod stats;
mod stats_files;

#[cfg(test)]
mod brute;
#[cfg(test)]
mod tests;

pub use bench::{benchmark, BenchOptions, BenchReport};
pub use corpus::{Corpus, CorpusPhone};
pub use cost::SearchParams;
pub use query::{parse_durations, typical_duration, DurationModel, Query, QueryPhone};
pub use result::{SearchResult, SearchStats, Segment};
pub use searcher::{search, Searcher};
pub use stats::{corpus_stats, CorpusStats, StatsOptions};
pub use stats_files::{write_corpus_stats, DURATION_PNG, MATCH_PNG, STATS_JSON};

/// What can go wrong in a search or a corpus-stats run.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    #[error("bad corpus: {0}")]
    BadCorpus(String),
    #[error("bad query: {0}")]
    BadQuery(String),
    #[error("search cancelled")]
    Cancelled,
    #[error("cannot write {path}: {source}")]
    Write {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("plotting failed: {0}")]
    Plot(String),
    #[error("internal search error: {0}")]
    Internal(String),
}

impl From<crate::engine::job::Cancelled> for SearchError {
    fn from(_: crate::engine::job::Cancelled) -> Self {
        SearchError::Cancelled
    }
}
