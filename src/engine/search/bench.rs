//! The search benchmark (`retake bench-search`): a synthetic recording of about an hour,
//! made from a real English text (CMUdict primary pronunciations, realistic phone lengths:
//! typical read-speech lengths, longer stressed vowels, log-normal jitter, a speaking rate
//! per sentence, 10 ms aligner frames, pauses at punctuation), and queries of 1–3 words
//! (half drawn from the text's vocabulary, half from the whole dictionary) with lengths from
//! the duration model. Every query is searched cold (no cache) with the fast search on all
//! threads, again on one thread, and with the straightforward DP of [`super::plain`]; the
//! optima must agree.
//!
//! Must not read files: the caller passes the text.

use std::fmt;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::corpus::{Corpus, CorpusPhone};
use super::plain::search_plain;
use super::query::{typical_duration, DurationModel, Query};
use super::searcher::search;
use super::{SearchError, SearchParams};
use crate::engine::job::JobContext;
use crate::engine::phonetics::dictionary;
use crate::transcript::viseme::split_stress;

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BenchOptions {
    /// Length of the synthetic recording (the text is repeated if it is shorter).
    pub seconds: f64,
    pub queries: usize,
    /// Queries longer than this (phones) are drawn again.
    pub max_query_phones: usize,
    pub seed: u64,
    /// Also time the straightforward DP (slow: about a second per query per hour).
    pub baseline: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            seconds: 3600.0,
            queries: 200,
            max_query_phones: 15,
            seed: 2019,
            baseline: true,
        }
    }
}

/// Latency distribution, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub p50_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
    pub mean_ms: f64,
    pub total_ms: f64,
}

impl Timing {
    fn of(mut ms: Vec<f64>) -> Self {
        ms.sort_by(f64::total_cmp);
        let at = |p: f64| {
            ms.get(((p * ms.len() as f64).ceil() as usize).saturating_sub(1))
                .copied()
                .unwrap_or(f64::NAN)
        };
        let total: f64 = ms.iter().sum();
        Self {
            p50_ms: at(0.5),
            p95_ms: at(0.95),
            max_ms: ms.last().copied().unwrap_or(f64::NAN),
            mean_ms: total / ms.len().max(1) as f64,
            total_ms: total,
        }
    }
}

/// Benchmark results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    pub corpus_phones: usize,
    pub corpus_seconds: f64,
    /// Times the text was read to make the corpus (> 1: the text repeats).
    pub text_passes: f64,
    pub queries: usize,
    pub query_phones_min: usize,
    pub query_phones_max: usize,
    pub query_phones_mean: f64,
    pub threads: usize,
    /// Fast search, all threads of the global rayon pool.
    pub fast: Timing,
    /// Fast search on one thread.
    pub fast_one_thread: Timing,
    /// The straightforward DP (one thread), when run.
    pub plain: Option<Timing>,
    /// plain total / fast total (all threads), and per-query median of the ratio.
    pub speedup_total: Option<f64>,
    pub speedup_median: Option<f64>,
    /// plain total / fast total, both on one thread.
    pub speedup_one_thread: Option<f64>,
    /// Queries whose optimum differed between the fast search and the plain DP.
    pub mismatches: usize,
    pub mean_cells_fast: f64,
}

/// A deterministic generator (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.unit().max(1e-12), self.unit());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Words of `text` with the punctuation after each (`.`, `,` or none).
fn tokens(text: &str) -> Vec<(String, char)> {
    let mut out: Vec<(String, char)> = Vec::new();
    let mut word = String::new();
    for ch in text.chars().chain(std::iter::once(' ')) {
        if ch.is_ascii_alphabetic() || (ch == '\'' && !word.is_empty()) {
            word.push(ch.to_ascii_lowercase());
            continue;
        }
        if !word.is_empty() {
            out.push((std::mem::take(&mut word), ' '));
        }
        if let (Some(last), '.' | '!' | '?' | ',' | ';' | ':') = (out.last_mut(), ch) {
            last.1 = if ch == ',' || ch == ';' { ',' } else { '.' };
        }
    }
    out
}

/// A synthetic aligned recording made from a text.
#[derive(Debug, Clone)]
pub struct Synthetic {
    pub corpus: Corpus,
    /// The distinct dictionary words of the text, sorted.
    pub vocabulary: Vec<String>,
    /// How many times the text was read to fill the length asked for (1.0 = once).
    pub passes: f64,
}

/// A synthetic aligned recording of `seconds` from `text`.
pub fn synthetic_corpus(text: &str, seconds: f64, seed: u64) -> Result<Synthetic, SearchError> {
    let dict = dictionary().map_err(|e| SearchError::Internal(e.to_string()))?;
    let words: Vec<(Vec<String>, String, char)> = tokens(text)
        .into_iter()
        .filter_map(|(w, p)| dict.primary(&w).map(|ph| (ph, w, p)))
        .collect();
    if words.is_empty() {
        return Err(SearchError::BadCorpus(
            "the text has no dictionary words".into(),
        ));
    }
    let mut rng = Rng(seed);
    let frame = |d: f64| ((d / 0.01).round().max(2.0)) * 0.01;
    let mut phones = Vec::new();
    let mut t = 0.0;
    let mut rate = 1.0;
    let mut push = |label: String, d: f64, t: &mut f64| {
        phones.push(CorpusPhone {
            label,
            start: *t,
            end: *t + d,
        });
        *t += d;
    };
    push("sp".into(), 0.5, &mut t);
    let mut read = 0usize;
    'outer: loop {
        for (ph, _, punct) in &words {
            read += 1;
            for p in ph {
                let (_, stress) = split_stress(p);
                let stress_factor = match stress {
                    Some(1) => 1.25,
                    Some(0) => 0.8,
                    _ => 1.0,
                };
                let d = typical_duration(p) * stress_factor * rate * (0.3 * rng.normal()).exp();
                push(p.clone(), frame(d), &mut t);
            }
            match punct {
                '.' => {
                    push("sp".into(), frame(0.35 + 0.45 * rng.unit()), &mut t);
                    rate = 0.85 + 0.3 * rng.unit();
                }
                ',' => push("sp".into(), frame(0.12 + 0.18 * rng.unit()), &mut t),
                _ => {}
            }
            if t >= seconds {
                break 'outer;
            }
        }
    }
    let passes = read as f64 / words.len() as f64;
    let mut vocabulary: Vec<String> = words.into_iter().map(|(_, w, _)| w).collect();
    vocabulary.sort();
    vocabulary.dedup();
    Ok(Synthetic {
        corpus: Corpus::new(&phones)?,
        vocabulary,
        passes,
    })
}

/// Run the benchmark on `text`.
pub fn benchmark(
    text: &str,
    opts: &BenchOptions,
    params: SearchParams,
    ctx: &JobContext,
) -> Result<BenchReport, SearchError> {
    ctx.report(0.0, "building the synthetic corpus");
    let synthetic = synthetic_corpus(text, opts.seconds, opts.seed)?;
    let (corpus, vocab, passes) = (
        Arc::new(synthetic.corpus),
        synthetic.vocabulary,
        synthetic.passes,
    );
    let dict = dictionary().map_err(|e| SearchError::Internal(e.to_string()))?;
    let mut all: Vec<&str> = dict
        .words()
        .filter(|w| w.len() <= 12 && w.bytes().all(|b| b.is_ascii_lowercase()))
        .collect();
    all.sort_unstable();
    let model = DurationModel::from_corpus(&corpus);
    let mut rng = Rng(opts.seed ^ 0x5EED);
    let end = corpus.time_at(corpus.len());
    let mut queries = Vec::with_capacity(opts.queries);
    while queries.len() < opts.queries {
        let n = 1 + rng.below(3);
        let mut labels = Vec::new();
        for _ in 0..n {
            let w = if rng.below(2) == 0 {
                vocab[rng.below(vocab.len())].as_str()
            } else {
                all[rng.below(all.len())]
            };
            labels.extend(dict.primary(w).unwrap_or_default());
        }
        if labels.is_empty() || labels.len() > opts.max_query_phones {
            continue;
        }
        queries.push(Query::from_labels(
            &labels,
            None,
            &model,
            Some(rng.unit() * end),
        )?);
    }
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| SearchError::Internal(format!("cannot start a thread pool: {e}")))?;
    let (mut fast, mut single, mut plain, mut ratios) = (vec![], vec![], vec![], vec![]);
    let (mut mismatches, mut cells) = (0, 0u64);
    for (i, q) in queries.iter().enumerate() {
        ctx.check_cancelled()?;
        ctx.report(i as f32 / queries.len() as f32, "timing queries");
        let t = Instant::now();
        let r = search(corpus.clone(), q, params, ctx)?;
        fast.push(t.elapsed().as_secs_f64() * 1e3);
        cells += r.stats.cells;
        let t = Instant::now();
        let r1 = one.install(|| search(corpus.clone(), q, params, ctx))?;
        single.push(t.elapsed().as_secs_f64() * 1e3);
        if r1.cost != r.cost {
            mismatches += 1;
        }
        if opts.baseline {
            let t = Instant::now();
            let c = search_plain(&corpus, &params, q);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            plain.push(ms);
            ratios.push(ms / fast.last().copied().unwrap_or(f64::NAN));
            if (c - r.cost).abs() > 1e-9 * c.max(1.0) {
                mismatches += 1;
            }
        }
    }
    let lens: Vec<usize> = queries.iter().map(Query::len).collect();
    let fast = Timing::of(fast);
    let fast_one_thread = Timing::of(single);
    let plain = opts.baseline.then(|| Timing::of(plain));
    ratios.sort_by(f64::total_cmp);
    Ok(BenchReport {
        corpus_phones: corpus.len(),
        corpus_seconds: end,
        text_passes: passes,
        queries: queries.len(),
        query_phones_min: lens.iter().copied().min().unwrap_or(0),
        query_phones_max: lens.iter().copied().max().unwrap_or(0),
        query_phones_mean: lens.iter().sum::<usize>() as f64 / lens.len().max(1) as f64,
        threads: rayon::current_num_threads(),
        fast,
        fast_one_thread,
        speedup_total: plain.map(|p| p.total_ms / fast.total_ms),
        speedup_median: ratios.get(ratios.len() / 2).copied(),
        speedup_one_thread: plain.map(|p| p.total_ms / fast_one_thread.total_ms),
        plain,
        mismatches,
        mean_cells_fast: cells as f64 / queries.len().max(1) as f64,
    })
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "corpus: {} phones, {:.0} s ({:.2} readings of the text); {} queries of {}–{} phones (mean {:.1}); {} threads",
            self.corpus_phones,
            self.corpus_seconds,
            self.text_passes,
            self.queries,
            self.query_phones_min,
            self.query_phones_max,
            self.query_phones_mean,
            self.threads
        )?;
        let row = |f: &mut fmt::Formatter<'_>, name: &str, t: &Timing| {
            writeln!(
                f,
                "  {name:<22} p50 {:8.3} ms  p95 {:8.3} ms  max {:8.3} ms  mean {:8.3} ms",
                t.p50_ms, t.p95_ms, t.max_ms, t.mean_ms
            )
        };
        row(f, "fast (all threads)", &self.fast)?;
        row(f, "fast (1 thread)", &self.fast_one_thread)?;
        if let Some(p) = &self.plain {
            row(f, "plain DP (1 thread)", p)?;
        }
        if let (Some(t), Some(m), Some(o)) = (
            self.speedup_total,
            self.speedup_median,
            self.speedup_one_thread,
        ) {
            writeln!(
                f,
                "  speed-up over plain DP: {t:.0}× total, {m:.0}× median per query, {o:.0}× thread for thread"
            )?;
        }
        writeln!(
            f,
            "  mean cells per query (fast): {:.0}; optimum mismatches: {}",
            self.mean_cells_fast, self.mismatches
        )
    }
}
