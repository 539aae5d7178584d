//! Tests of the search: optimality against the brute force (property test), the incremental
//! reuse (cells counted), cancellation, and the shape of results.

use std::sync::Arc;

use proptest::prelude::*;

use super::brute;
use super::corpus::CorpusPhone;
use super::plain::search_plain;
use super::*;
use crate::engine::job::{CancelToken, JobContext};

fn corpus_of(phones: &[(String, f64)]) -> Corpus {
    let mut t = 0.0;
    let v: Vec<CorpusPhone> = phones
        .iter()
        .map(|(l, d)| {
            let p = CorpusPhone {
                label: l.clone(),
                start: t,
                end: t + d,
            };
            t += d;
            p
        })
        .collect();
    Corpus::new(&v).unwrap()
}

fn query_of(phones: &[(String, f64)]) -> Query {
    Query::new(
        phones
            .iter()
            .map(|(l, d)| QueryPhone {
                label: l.clone(),
                duration: *d,
            })
            .collect(),
    )
    .unwrap()
}

/// Checks that the segments tile the query and that their pairs re-add to their costs.
fn check_result(r: &SearchResult, c: &Corpus, q: &Query, p: &SearchParams) {
    let mut next = 0;
    let mut total = 0.0;
    for s in &r.segments {
        assert_eq!(s.query_start, next);
        next = s.query_end;
        let mut cost = 0.0;
        let (mut qi, mut ci) = (s.query_start, s.corpus_start);
        for pair in &s.pairs {
            match *pair {
                (Some(a), Some(b)) => {
                    assert_eq!((a, b), (qi, ci));
                    let qc = c.codes.lookup(&q.phones[a].label);
                    cost += p.swap(qc, q.phones[a].duration, c.code[b], c.dur[b]);
                    qi += 1;
                    ci += 1;
                }
                (Some(a), None) => {
                    assert_eq!(a, qi);
                    cost += 1.0;
                    qi += 1;
                }
                (None, Some(b)) => {
                    assert_eq!(b, ci);
                    cost += p.delete(c.code[b]);
                    ci += 1;
                }
                (None, None) => panic!("empty pair"),
            }
        }
        assert_eq!((qi, ci), (s.query_end, s.corpus_end));
        assert!((cost - s.cost).abs() < 1e-9, "{cost} vs {}", s.cost);
        total += s.cost + s.len_cost;
    }
    assert_eq!(next, q.len());
    assert!((total - r.cost).abs() < 1e-9);
}

const LABELS: [&str; 10] = ["AA1", "AA0", "AE1", "M", "B", "P", "F", "S", "T", "sp"];

fn phones(max: usize, min: usize, long: bool) -> impl Strategy<Value = Vec<(String, f64)>> {
    let dur = if long { 0.01f64..2.5 } else { 0.02f64..0.3 };
    prop::collection::vec(
        (
            prop::sample::select(&LABELS[..]).prop_map(str::to_string),
            dur,
        ),
        min..=max,
    )
}

type Case = (Vec<(String, f64)>, Vec<(String, f64)>, SearchParams);

fn case() -> impl Strategy<Value = Case> {
    (
        any::<bool>(),
        prop::sample::select(vec![0.001, 0.3, 1.5]),
        prop::sample::select(vec![1e-4, 0.05]),
        any::<bool>(),
    )
        .prop_flat_map(|(long, phi, chi, barrier)| {
            (
                phones(40, 0, long),
                phones(6, 1, long),
                Just(SearchParams {
                    chi,
                    phi,
                    silence_barrier: barrier,
                }),
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10_000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Acceptance 1: the search's optimum equals the brute force over every split and every
    /// corpus range.
    #[test]
    fn search_equals_brute_force((v, w, params) in case()) {
        let corpus = Arc::new(corpus_of(&v));
        let query = query_of(&w);
        let r = search(corpus.clone(), &query, params, &JobContext::silent()).unwrap();
        let want = brute::total(&w, &v, params.chi, params.phi, params.silence_barrier);
        prop_assert!((r.cost - want).abs() <= 1e-9 * want.max(1.0), "search {} brute {}", r.cost, want);
        let plain = search_plain(&corpus, &params, &query);
        prop_assert!((plain - want).abs() <= 1e-9 * want.max(1.0), "plain {} brute {}", plain, want);
        check_result(&r, &corpus, &query, &params);
    }
}

fn sample_corpus() -> Corpus {
    // "the quick brown fox jumps over the lazy dog", twice, with pauses.
    let text = "DH AH0 K W IH1 K B R AW1 N F AA1 K S sp JH AH1 M P S OW1 V ER0 DH AH0 \
                L EY1 Z IY0 D AO1 G sp DH AH0 K W IH1 K sp B R AW1 N F AA1 K S";
    let p: Vec<(String, f64)> = text
        .split_whitespace()
        .enumerate()
        .map(|(i, l)| {
            (
                l.to_string(),
                typical_duration(l) * (0.8 + 0.05 * (i % 7) as f64),
            )
        })
        .collect();
    corpus_of(&p)
}

#[test]
fn finds_an_exact_word() {
    let c = Arc::new(sample_corpus());
    let m = DurationModel::from_corpus(&c);
    let q = Query::parse("F AA1 K S", None, &m, None).unwrap();
    let r = search(
        c.clone(),
        &q,
        SearchParams::default(),
        &JobContext::silent(),
    )
    .unwrap();
    assert_eq!(r.segments.len(), 1, "{r}");
    let s = &r.segments[0];
    assert_eq!(s.corpus_labels, ["F", "AA1", "K", "S"]);
    assert!(s.cost < 1e-3);
    check_result(&r, &c, &q, &SearchParams::default());
    let json = serde_json::to_value(&r).unwrap();
    assert!(json["segments"][0]["pairs"][0].is_array());
    assert!(json["cost"].is_number() && json["elapsed_ms"].is_number());
}

#[test]
fn a_match_never_spans_a_silence() {
    // "K S" then a pause then "JH": the query K S JH must be split at the pause.
    let c = Arc::new(sample_corpus());
    let m = DurationModel::from_corpus(&c);
    let q = Query::parse("K S JH AH1", None, &m, None).unwrap();
    let r = search(
        c.clone(),
        &q,
        SearchParams::default(),
        &JobContext::silent(),
    )
    .unwrap();
    for s in &r.segments {
        assert!(!s.corpus_labels.iter().any(|l| l == "sp"), "{r}");
    }
    assert!(r.segments.len() >= 2, "{r}");
    // With an explicit pause the query can use the corpus's.
    let q = Query::parse("K S sp JH AH1", None, &m, None).unwrap();
    let r = search(
        c.clone(),
        &q,
        SearchParams::default(),
        &JobContext::silent(),
    )
    .unwrap();
    assert_eq!(r.segments.len(), 1, "{r}");
}

/// Acceptance 3: typing a 3-word insertion one word at a time, the second and third searches
/// compute only the pieces that are new.
#[test]
fn typing_word_by_word_reuses_earlier_work() {
    let c = Arc::new(sample_corpus());
    let m = DurationModel::from_corpus(&c);
    let words = ["B R AW1 N", "F AA1 K S", "JH AH1 M P S"];
    let queries: Vec<Query> = (1..=3)
        .map(|n| Query::parse(&words[..n].join(" "), None, &m, Some(1.0)).unwrap())
        .collect();
    let typing = Searcher::new(c.clone(), SearchParams::default()).unwrap();
    let ctx = JobContext::silent();
    let mut incremental = Vec::new();
    for q in &queries {
        let before = typing.cells_computed();
        let r = typing.search(q, &ctx).unwrap();
        assert_eq!(r.stats.cells, typing.cells_computed() - before);
        incremental.push(r);
    }
    for (i, q) in queries.iter().enumerate() {
        let fresh = search(c.clone(), q, SearchParams::default(), &ctx).unwrap();
        assert_eq!(fresh.cost, incremental[i].cost);
        let so_far: u64 = incremental[..=i].iter().map(|r| r.stats.cells).sum();
        // Everything up to this query together did exactly the work of a fresh search.
        assert_eq!(so_far, fresh.stats.cells, "query {i}");
        if i > 0 {
            assert!(incremental[i].stats.cells < fresh.stats.cells);
            assert!(incremental[i].stats.pieces_reused > 0);
        }
    }
    // Searching the same query again costs nothing.
    let again = typing.search(&queries[2], &ctx).unwrap();
    assert_eq!(again.stats.cells, 0);
}

#[test]
fn a_newer_search_cancels_the_older() {
    let c = Arc::new(sample_corpus());
    let m = DurationModel::from_corpus(&c);
    let searcher = Arc::new(Searcher::new(c, SearchParams::default()).unwrap());
    let newer = Query::parse("F AA1 K S", None, &m, None).unwrap();
    let older = Query::parse("B R AW1 N F AA1 K S", None, &m, None).unwrap();
    let inner = searcher.clone();
    let fired = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let once = fired.clone();
    let newer_result = Arc::new(std::sync::Mutex::new(None));
    let slot = newer_result.clone();
    // The older search's first progress report starts a newer search.
    let ctx = JobContext::new(CancelToken::default(), move |_| {
        if !once.swap(true, std::sync::atomic::Ordering::SeqCst) {
            let r = inner.search(&newer, &JobContext::silent());
            *slot.lock().unwrap() = Some(r.is_ok());
        }
    });
    let r = searcher.search(&older, &ctx);
    assert!(matches!(r, Err(SearchError::Cancelled)), "{r:?}");
    assert_eq!(*newer_result.lock().unwrap(), Some(true));
    // A cancelled token cancels too.
    let token = CancelToken::default();
    token.cancel();
    let r = searcher.search(&older, &JobContext::new(token, |_| {}));
    assert!(matches!(r, Err(SearchError::Cancelled)));
}

#[test]
fn empty_corpus_inserts_everything() {
    let c = Arc::new(corpus_of(&[]));
    let q = Query::parse("F AA1", Some(&[0.1, 0.1]), &DurationModel::typical(), None).unwrap();
    let r = search(
        c.clone(),
        &q,
        SearchParams::default(),
        &JobContext::silent(),
    )
    .unwrap();
    assert!((r.cost - (2.0 + 0.0005)).abs() < 1e-12, "{r}");
    check_result(&r, &c, &q, &SearchParams::default());
}

#[test]
fn corpus_json_is_parsed_and_checked() {
    let c = Corpus::from_phones_json(
        r#"{"phones":[{"label":"sp","start":0,"end":0.2},{"label":"f","start":0.2,"end":0.3}]}"#,
    )
    .unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!(c.label(1), Some("F"));
    assert!(Corpus::from_phones_json(r#"{"phones":[{"label":"F","start":1,"end":0.5}]}"#).is_err());
    assert!(Corpus::from_phones_json("[]").is_err());
    for silent in [
        r#"{"phones":[]}"#,
        r#"{"phones":[{"label":"sp","start":0,"end":0.2}]}"#,
    ] {
        let e = Corpus::from_phones_json(silent).unwrap_err().to_string();
        assert!(e.contains("no speech phones"), "{silent}: {e}");
    }
}

#[test]
fn corpus_from_timed_words_fills_gaps_with_silence() {
    use crate::timeline::{Phone, Seconds, Word};
    let phone = |s: &str, a: f64, b: f64| Phone {
        symbol: s.into(),
        start: Seconds(a),
        end: Seconds(b),
    };
    let word = |phones: Vec<Phone>| Word {
        text: "w".into(),
        start: Some(phones[0].start),
        end: Some(phones[phones.len() - 1].end),
        phones,
    };
    let words = vec![
        word(vec![phone("F", 0.0, 0.1), phone("AA1", 0.1, 0.2)]),
        word(vec![phone("K", 0.5, 0.6)]),
        Word::untimed("x"),
    ];
    let c = Corpus::from_words(&words).unwrap();
    let labels: Vec<&str> = (0..c.len()).filter_map(|i| c.label(i)).collect();
    assert_eq!(labels, ["F", "AA1", "sp", "K"]);
    assert!((c.duration(2).unwrap() - 0.3).abs() < 1e-12);
}

#[test]
fn text_queries_use_the_dictionary() {
    let dict = crate::engine::phonetics::dictionary().unwrap();
    let espeak = crate::engine::phonetics::EspeakNg::default();
    let g2p = crate::transcript::G2p::new(dict, &espeak, "en");
    let q = Query::from_text("fox", &g2p, &DurationModel::typical(), None).unwrap();
    assert_eq!(q.labels(), ["F", "AA1", "K", "S"]);
    assert!((q.phones[0].duration - typical_duration("F")).abs() < 1e-12);
}

#[test]
fn the_benchmark_runs_and_agrees_with_the_plain_dp() {
    let text = "The quick brown fox jumps over the lazy dog. A stitch in time saves nine, \
                they said, and the early bird catches the worm.";
    let opts = BenchOptions {
        seconds: 60.0,
        queries: 8,
        ..BenchOptions::default()
    };
    let r = benchmark(text, &opts, SearchParams::default(), &JobContext::silent()).unwrap();
    assert_eq!(r.queries, 8);
    assert_eq!(r.mismatches, 0);
    assert!(r.text_passes > 1.0 && r.corpus_seconds >= 60.0);
    assert!(r.plain.is_some() && r.speedup_total.is_some());
    assert!(r.query_phones_max <= 15);
}
