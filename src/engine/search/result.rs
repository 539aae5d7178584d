//! What a search returns: the chosen split of the query, each piece's matched corpus range
//! with the phone-by-phone correspondence, its cost, and the total (Eq. 2). Serializes to the
//! JSON of `retake search --json`; `Display` is the text form.
//!
//! Plain data; must not compute anything beyond formatting.

use std::fmt;

use serde::{Deserialize, Serialize};

/// One piece `W_i` of the chosen split and its match `V_i`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Query phones `query_start..query_end` (indices into the query).
    pub query_start: usize,
    pub query_end: usize,
    /// Corpus phones `corpus_start..corpus_end` (indices into the corpus phone list, silences
    /// included); empty when no corpus phone is used.
    pub corpus_start: usize,
    pub corpus_end: usize,
    /// `C_match(W_i, V_i)`.
    pub cost: f64,
    /// `C_len(W_i) = φ / |W_i|`.
    pub len_cost: f64,
    /// The correspondence in order: `[q, c]` a query phone matched to a corpus phone,
    /// `[q, null]` a query phone with no partner (inserted), `[null, c]` a corpus phone
    /// inside the range that is skipped (deleted). Indices are global (query, corpus).
    pub pairs: Vec<(Option<usize>, Option<usize>)>,
    /// Start of `corpus_start` and end of `corpus_end - 1`, seconds.
    pub start_s: f64,
    pub end_s: f64,
    /// Labels of the matched corpus phones, for display.
    pub corpus_labels: Vec<String>,
}

/// Work done by one search.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SearchStats {
    /// DP cells (swap evaluations on the fast path) computed by this search.
    pub cells: u64,
    /// Distinct pieces matched by this search.
    pub pieces_matched: usize,
    /// Pieces whose result came from earlier searches (or earlier in this one).
    pub pieces_reused: usize,
}

/// The optimum of Eq. 2 for one query.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchResult {
    /// `C(W, V)`: Σ over segments of `cost + len_cost`.
    pub cost: f64,
    pub segments: Vec<Segment>,
    pub elapsed_ms: f64,
    /// The query's phone labels.
    pub query: Vec<String>,
    pub stats: SearchStats,
}

impl fmt::Display for SearchResult {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "query: {}\ncost {:.6} in {} segment(s), {:.2} ms ({} cells, {} pieces matched, {} reused)",
            self.query.join(" "),
            self.cost,
            self.segments.len(),
            self.elapsed_ms,
            self.stats.cells,
            self.stats.pieces_matched,
            self.stats.pieces_reused,
        )?;
        for s in &self.segments {
            let q = self
                .query
                .get(s.query_start..s.query_end)
                .map(|l| l.join(" "))
                .unwrap_or_default();
            writeln!(
                f,
                "  query {}..{} [{}] ← corpus {}..{} [{}] {:.3}–{:.3} s, C_match {:.6} + C_len {:.6}",
                s.query_start,
                s.query_end,
                q,
                s.corpus_start,
                s.corpus_end,
                s.corpus_labels.join(" "),
                s.start_s,
                s.end_s,
                s.cost,
                s.len_cost
            )?;
            let pairs: Vec<String> = s
                .pairs
                .iter()
                .map(|p| match p {
                    (Some(q), Some(c)) => format!("{q}↔{c}"),
                    (Some(q), None) => format!("{q}↔ins"),
                    (None, Some(c)) => format!("del↔{c}"),
                    (None, None) => "?".into(),
                })
                .collect();
            writeln!(f, "    {}", pairs.join("  "))?;
        }
        Ok(())
    }
}
