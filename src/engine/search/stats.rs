//! The paper's Appendix A on our own recording (`retake corpus-stats`): how likely an exact
//! match of a phoneme / viseme subsequence of length K = 1…10 is (Fig. 17 left), and how
//! much the lengths of each viseme vary (Fig. 17 right).
//!
//! Leave-one-out as in Fig. 17: a subsequence drawn from the recording counts as matched
//! when the same sequence occurs elsewhere — at a position that does not overlap it. Instead
//! of sampling, every window is counted, so the probability is exact for a uniformly drawn
//! window. Windows never span a silence (`sp`), like search matches.
//!
//! Computation only; `stats_files::write_corpus_stats` writes the JSON and the plots.

use std::collections::HashMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use super::corpus::Corpus;
use crate::transcript::viseme::{viseme_of, Viseme};

/// Options of the corpus statistics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StatsOptions {
    /// Largest subsequence length K (paper: 10).
    pub max_k: usize,
}

impl Default for StatsOptions {
    fn default() -> Self {
        Self { max_k: 10 }
    }
}

/// Exact-match probability at one length K.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MatchRow {
    pub k: usize,
    /// Windows of K speech phones (none spans a silence).
    pub windows: usize,
    /// Fraction of windows whose phoneme sequence (stress ignored) occurs elsewhere.
    pub phoneme: Option<f64>,
    /// Fraction of windows whose viseme sequence occurs elsewhere.
    pub viseme: Option<f64>,
}

/// Spread of one viseme's instance lengths, seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisemeSpread {
    pub viseme: Viseme,
    pub count: usize,
    pub min: f64,
    pub p05: f64,
    pub p25: f64,
    pub median: f64,
    pub p75: f64,
    pub p95: f64,
    pub max: f64,
}

/// Appendix A numbers for one recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorpusStats {
    pub phones: usize,
    pub speech_phones: usize,
    pub silences: usize,
    pub speech_seconds: f64,
    pub exact_match: Vec<MatchRow>,
    pub viseme_durations: Vec<VisemeSpread>,
    /// Largest over smallest median viseme length (the paper reports about 5 on TIMIT).
    pub median_ratio: Option<f64>,
}

/// Share of windows of length `k` over `seq` (runs split at `None`) that occur elsewhere
/// without overlapping.
fn match_fraction(seq: &[Option<u16>], k: usize) -> (usize, Option<f64>) {
    let mut at: HashMap<&[Option<u16>], (usize, usize)> = HashMap::new();
    let mut starts = Vec::new();
    for s in 0..seq.len().saturating_sub(k - 1) {
        let w = &seq[s..s + k];
        if w.iter().all(Option::is_some) {
            let e = at.entry(w).or_insert((s, s));
            e.1 = s; // starts come in increasing order: (first, last)
            starts.push(s);
        }
    }
    if starts.is_empty() {
        return (0, None);
    }
    let matched = starts
        .iter()
        .filter(|&&s| {
            at.get(&seq[s..s + k])
                .is_some_and(|&(first, last)| last >= s + k || first + k <= s)
        })
        .count();
    (starts.len(), Some(matched as f64 / starts.len() as f64))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((p * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1);
    sorted[i]
}

/// The Appendix A statistics of `corpus`.
pub fn corpus_stats(corpus: &Corpus, opts: &StatsOptions) -> CorpusStats {
    let speech = |i: usize| !corpus.code[i].is_silence();
    let phonemes: Vec<Option<u16>> = (0..corpus.len())
        .map(|i| speech(i).then_some(corpus.code[i].phoneme))
        .collect();
    let visemes: Vec<Option<u16>> = (0..corpus.len())
        .map(|i| speech(i).then_some(corpus.code[i].viseme))
        .collect();
    let exact_match = (1..=opts.max_k.max(1))
        .map(|k| {
            let (windows, phoneme) = match_fraction(&phonemes, k);
            let (_, viseme) = match_fraction(&visemes, k);
            MatchRow {
                k,
                windows,
                phoneme,
                viseme,
            }
        })
        .collect();
    let mut by_viseme: HashMap<Viseme, Vec<f64>> = HashMap::new();
    for i in (0..corpus.len()).filter(|&i| speech(i)) {
        if let Some(v) = viseme_of(&corpus.labels[i]) {
            by_viseme.entry(v).or_default().push(corpus.dur[i]);
        }
    }
    let mut viseme_durations: Vec<VisemeSpread> = by_viseme
        .into_iter()
        .map(|(viseme, mut d)| {
            d.sort_by(f64::total_cmp);
            VisemeSpread {
                viseme,
                count: d.len(),
                min: percentile(&d, 0.0),
                p05: percentile(&d, 0.05),
                p25: percentile(&d, 0.25),
                median: percentile(&d, 0.5),
                p75: percentile(&d, 0.75),
                p95: percentile(&d, 0.95),
                max: percentile(&d, 1.0),
            }
        })
        .collect();
    viseme_durations.sort_by_key(|s| s.viseme);
    let medians = viseme_durations
        .iter()
        .map(|s| s.median)
        .filter(|m| *m > 0.0);
    let (lo, hi) = medians.fold((f64::INFINITY, 0.0f64), |(lo, hi), m| {
        (lo.min(m), hi.max(m))
    });
    let speech_phones = (0..corpus.len()).filter(|&i| speech(i)).count();
    CorpusStats {
        phones: corpus.len(),
        speech_phones,
        silences: corpus.len() - speech_phones,
        speech_seconds: (0..corpus.len())
            .filter(|&i| speech(i))
            .map(|i| corpus.dur[i])
            .sum(),
        exact_match,
        viseme_durations,
        median_ratio: (hi > 0.0 && lo.is_finite()).then(|| hi / lo),
    }
}

impl fmt::Display for CorpusStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} phones ({} speech, {} silences), {:.1} s of speech",
            self.phones, self.speech_phones, self.silences, self.speech_seconds
        )?;
        writeln!(f, "exact match elsewhere (leave-one-out), K = length:")?;
        writeln!(f, "   K  windows  phonemes  visemes")?;
        let pct =
            |p: Option<f64>| p.map_or("     -".to_string(), |p| format!("{:6.1}%", 100.0 * p));
        for r in &self.exact_match {
            writeln!(
                f,
                "  {:2}  {:7}  {}  {}",
                r.k,
                r.windows,
                pct(r.phoneme),
                pct(r.viseme)
            )?;
        }
        writeln!(
            f,
            "viseme lengths (s):  count    min    p05 median    p95    max"
        )?;
        for s in &self.viseme_durations {
            writeln!(
                f,
                "  {}               {:6} {:6.3} {:6.3} {:6.3} {:6.3} {:6.3}",
                s.viseme, s.count, s.min, s.p05, s.median, s.p95, s.max
            )?;
        }
        if let Some(r) = self.median_ratio {
            writeln!(f, "largest / smallest median viseme length: {r:.2}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::corpus::CorpusPhone;
    use super::super::stats_files::write_corpus_stats;
    use super::*;

    fn corpus(labels: &str) -> Corpus {
        let v: Vec<CorpusPhone> = labels
            .split_whitespace()
            .enumerate()
            .map(|(i, l)| CorpusPhone {
                label: l.into(),
                start: i as f64 * 0.1,
                end: i as f64 * 0.1 + if l == "M" { 0.05 } else { 0.1 },
            })
            .collect();
        Corpus::new(&v).unwrap()
    }

    #[test]
    fn leave_one_out_counts_only_other_occurrences() {
        // Windows of 2: "M AA" at 0 and 4 match each other; "AA B" at 1 has no other
        // occurrence; "AA AA" at 5 and 6 overlap, so they do not count; B alone at 2.
        let c = corpus("M AA B sp M AA AA AA");
        let s = corpus_stats(&c, &StatsOptions { max_k: 3 });
        assert_eq!(s.exact_match[1].windows, 5);
        assert_eq!(s.exact_match[1].phoneme, Some(2.0 / 5.0));
        // K = 1: every phone but B (the only B) occurs elsewhere.
        assert_eq!(s.exact_match[0].phoneme, Some(6.0 / 7.0));
        // Visemes: M and B are both v13, so "M AA" / "B ..." classes merge.
        assert_eq!(s.exact_match[0].viseme, Some(1.0));
        assert_eq!(s.silences, 1);
        let v13 = s
            .viseme_durations
            .iter()
            .find(|v| v.viseme == Viseme::V13)
            .unwrap();
        assert_eq!(v13.count, 3);
        assert!((v13.min - 0.05).abs() < 1e-9 && (v13.max - 0.1).abs() < 1e-9);
    }

    #[test]
    fn writes_json_and_plots() {
        let c = corpus("M AA B sp M AA AA AA F IY1 L sp F IY1 T");
        let s = corpus_stats(&c, &StatsOptions::default());
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("stats");
        let files = write_corpus_stats(&s, &out).unwrap();
        assert_eq!(files.len(), 3);
        let back: CorpusStats = serde_json::from_slice(&std::fs::read(&files[0]).unwrap()).unwrap();
        assert_eq!(back.exact_match.len(), 10);
        for png in &files[1..] {
            let bytes = std::fs::read(png).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
            assert!(bytes.len() > 2000, "{} has content", png.display());
        }
    }
}
