//! Unit selection for the own voice (Hunt & Black 1996): for every phone of new words, the
//! corpus phone of the same phoneme whose sound fits best, chosen for the whole insertion at
//! once by dynamic programming over
//! - a target cost: the corpus phone's neighbours in the recording against the new phone's
//!   neighbours (coarticulation: a /t/ said before /r/ sounds unlike one before /iy/; a
//!   neighbour of the same viseme class costs half), and
//!   how far its length must be stretched;
//! - a join cost: nothing for phones that follow each other in the recording (a run plays
//!   as the speaker said it), else a fixed price plus how unlike the natural continuation
//!   the join is — the spectrum (band energies, so loudness too) of what followed the
//!   previous phone in the recording against the next phone's start, and the same at the
//!   other side, plus the pitch jump.
//!
//! Reads only the mono audio of candidate phones and their neighbours; must not decide phone
//! lengths (the mouth's plan gives them). Pure computation.

use std::ops::Range;

use super::sound_table::SoundTable;
use super::MonoView;

/// Weights of the costs (roughly: a mismatched neighbour costs as much as 1.0).
const CONTEXT: f64 = 1.0;
/// Per unit of |ln(output length / source length)|.
const DURATION: f64 = 1.2;
/// Extra price of a stretch outside [`STRETCH`]: WSOLA at such factors smears or clips.
const FAR_STRETCH: f64 = 3.0;
const STRETCH: (f64, f64) = (0.5, 2.2);
/// Fixed price of a join between phones not consecutive in the recording.
const JOIN: f64 = 2.5;
/// Per 10 dB of mean band-energy difference at a join.
const SPECTRAL: f64 = 1.0;
/// Per 4 semitones of pitch jump at a join (both sides voiced).
const PITCH: f64 = 1.0;
/// Candidates kept per phone (the best by target cost), so long recordings stay fast.
const KEEP: usize = 40;

/// A corpus phone: its phoneme (stress removed; `sp` for silence) and source samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Sound<'a> {
    pub phoneme: &'a str,
    pub range: Range<u64>,
}

/// A phone to say: its phoneme and output length in samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Wanted<'a> {
    pub phoneme: &'a str,
    pub len: u64,
}

/// The sound of one edge of a phone: band energies (dB) and pitch (Hz, `None` unvoiced).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Edge {
    bands: [f64; BANDS],
    f0: Option<f64>,
}

/// Per wanted phone, the chosen corpus phone (index into `corpus`), `None` where the
/// recording has no phone of that phoneme. `left` / `right`: the phonemes said just before
/// and after the new phones (context of the first and last). `mono` and `rate`: the audio
/// the ranges index; `store`: the edge sounds of `corpus` measured by earlier selections
/// (kept by the planner, so a keystroke measures only the candidates it has not seen).
pub fn select(
    corpus: &SoundTable,
    wanted: &[Wanted<'_>],
    left: Option<&str>,
    right: Option<&str>,
    mono: MonoView<'_>,
    rate: u32,
    store: &EdgeStore,
) -> Vec<Option<usize>> {
    let edges = EdgeReader::new(mono, rate, store);
    let mut chosen = vec![None; wanted.len()];
    // Candidates per wanted phone with their target costs: the KEEP cheapest, cheapest
    // first (ties by corpus order). The table lists each phoneme's phones, so an hour's
    // 100 k phones are not scanned.
    let candidates: Vec<Vec<(usize, f64)>> = wanted
        .iter()
        .enumerate()
        .map(|(q, w)| {
            let before = if q == 0 {
                left
            } else {
                Some(wanted[q - 1].phoneme)
            };
            let after = wanted.get(q + 1).map(|n| n.phoneme).or(right);
            let mut c: Vec<(usize, f64)> = corpus
                .of_phoneme(w.phoneme)
                .iter()
                .map(|&i| (i, target_cost(corpus, i, w.len, before, after)))
                .collect();
            let order =
                |a: &(usize, f64), b: &(usize, f64)| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0));
            if c.len() > KEEP {
                c.select_nth_unstable_by(KEEP, order);
                c.truncate(KEEP);
            }
            c.sort_by(order);
            c
        })
        .collect();
    // The edge sounds every join of a candidate reads, measured once per candidate (the
    // Viterbi below asks for each of them KEEP times per neighbour); those no earlier
    // selection measured are measured in parallel first (a new word's letter brings a few
    // hundred).
    edges.measure(
        corpus,
        candidates.iter().flatten().flat_map(|&(c, _)| {
            [
                Some((c, false)),
                Some((c, true)),
                Some((c + 1, false)),
                c.checked_sub(1).map(|b| (b, true)),
            ]
            .into_iter()
            .flatten()
        }),
    );
    let ends: Vec<Vec<Ends>> = candidates
        .iter()
        .map(|cs| {
            cs.iter()
                .map(|&(c, _)| Ends::of(corpus, &edges, c))
                .collect()
        })
        .collect();
    // Viterbi over each run of phones that have candidates.
    let mut q = 0;
    while q < wanted.len() {
        if candidates[q].is_empty() {
            q += 1;
            continue;
        }
        let start = q;
        while q < wanted.len() && !candidates[q].is_empty() {
            q += 1;
        }
        let run = start..q;
        // cost[k][j]: best total ending with candidate j at run position k; back pointers.
        let mut cost: Vec<Vec<f64>> = vec![candidates[start].iter().map(|c| c.1).collect()];
        let mut back: Vec<Vec<usize>> = vec![vec![0; candidates[start].len()]];
        for p in run.clone().skip(1) {
            let prev = &candidates[p - 1];
            let prev_cost = cost.last().map(Vec::as_slice).unwrap_or(&[]);
            let mut row = Vec::with_capacity(candidates[p].len());
            let mut brow = Vec::with_capacity(candidates[p].len());
            for (&(c, t), c_ends) in candidates[p].iter().zip(&ends[p]) {
                let mut best = (f64::INFINITY, 0usize);
                for (j, (&(pc, _), p_ends)) in prev.iter().zip(&ends[p - 1]).enumerate() {
                    let total = prev_cost[j] + join_cost(corpus, (pc, p_ends), (c, c_ends));
                    if total < best.0 {
                        best = (total, j);
                    }
                }
                row.push(best.0 + t);
                brow.push(best.1);
            }
            cost.push(row);
            back.push(brow);
        }
        let last = cost.last().map(Vec::as_slice).unwrap_or(&[]);
        let mut j = (0..last.len())
            .min_by(|&a, &b| last[a].total_cmp(&last[b]))
            .unwrap_or(0);
        for (k, p) in run.clone().enumerate().rev() {
            chosen[p] = candidates[p].get(j).map(|c| c.0);
            j = back[k].get(j).copied().unwrap_or(0);
        }
    }
    chosen
}

/// The edge sounds a join with one corpus phone reads: its own first and last
/// [`EDGE_S`], the start of the phone after it and the end of the phone before it in the
/// recording (what naturally surrounded it).
#[derive(Debug, Clone, Copy)]
struct Ends {
    head: Option<Edge>,
    tail: Option<Edge>,
    next_head: Option<Edge>,
    prev_tail: Option<Edge>,
}

impl Ends {
    fn of(corpus: &SoundTable, edges: &EdgeReader<'_>, i: usize) -> Self {
        Self {
            head: edges.head(corpus, i),
            tail: edges.tail(corpus, i),
            next_head: (i + 1 < corpus.len())
                .then(|| edges.head(corpus, i + 1))
                .flatten(),
            prev_tail: i.checked_sub(1).and_then(|b| edges.tail(corpus, b)),
        }
    }
}

/// Target cost of corpus phone `i` for a phone of `len` samples between `before` and
/// `after`.
fn target_cost(
    corpus: &SoundTable,
    i: usize,
    len: u64,
    before: Option<&str>,
    after: Option<&str>,
) -> f64 {
    let neighbour = |j: Option<usize>| j.and_then(|j| corpus.phoneme(j));
    // A neighbour of the same viseme class coarticulates much as the wanted one: half price.
    let mismatch = |want: Option<&str>, got: Option<&str>| match (want, got) {
        (Some(w), Some(g)) => CONTEXT * crate::transcript::viseme::c_vis(w, g),
        (Some(_), None) => CONTEXT,
        (None, _) => 0.0,
    };
    let src = corpus.range(i).map_or(1, |r| (r.end - r.start).max(1)) as f64;
    let ratio = len.max(1) as f64 / src;
    let far = if ratio < STRETCH.0 || ratio > STRETCH.1 {
        FAR_STRETCH
    } else {
        0.0
    };
    mismatch(before, neighbour(i.checked_sub(1)))
        + mismatch(after, neighbour(Some(i + 1)))
        + DURATION * ratio.ln().abs()
        + far
}

/// Cost of playing corpus phone `c` right after corpus phone `p` (each with its [`Ends`]).
fn join_cost(corpus: &SoundTable, (p, pe): (usize, &Ends), (c, ce): (usize, &Ends)) -> f64 {
    if c == p + 1 && corpus.touching(p, c) {
        return 0.0;
    }
    let mut cost = JOIN;
    // What followed `p` in the recording against how `c` starts.
    if let (Some(s), Some(h)) = (&pe.next_head, &ce.head) {
        cost += SPECTRAL * band_distance(&s.bands, &h.bands) / 10.0 / 2.0;
    }
    // What preceded `c` in the recording against how `p` ends.
    if let (Some(b), Some(t)) = (&ce.prev_tail, &pe.tail) {
        cost += SPECTRAL * band_distance(&b.bands, &t.bands) / 10.0 / 2.0;
    }
    if let (Some(t), Some(h)) = (&pe.tail, &ce.head) {
        if let (Some(a), Some(b)) = (t.f0, h.f0) {
            cost += PITCH * (12.0 * (a / b).log2()).abs() / 4.0;
        }
    }
    cost
}

/// Mean absolute difference of two band-energy vectors (dB).
fn band_distance(a: &[f64], b: &[f64]) -> f64 {
    if a.is_empty() || a.len() != b.len() {
        return 0.0;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64
}

/// Edge sounds of one corpus's phones — (phone, tail?) → the edge — measured by earlier
/// selections: the planner keeps one per corpus, so typing a word measures each candidate's
/// edges once, not at every keystroke (an edge costs tens of microseconds; a keystroke's
/// selection asks for thousands).
#[derive(Debug, Default)]
pub struct EdgeStore {
    edges: std::sync::Mutex<std::collections::HashMap<(usize, bool), Option<Edge>>>,
}

impl EdgeStore {
    fn get(&self, key: (usize, bool)) -> Option<Option<Edge>> {
        self.edges.lock().ok()?.get(&key).copied()
    }

    fn put(&self, key: (usize, bool), e: Option<Edge>) {
        if let Ok(mut m) = self.edges.lock() {
            m.insert(key, e);
        }
    }

    /// The keys of `keys` not kept yet.
    fn missing(&self, keys: impl Iterator<Item = (usize, bool)>) -> Vec<(usize, bool)> {
        let Ok(m) = self.edges.lock() else {
            return Vec::new();
        };
        let mut missing: Vec<(usize, bool)> = keys.filter(|k| !m.contains_key(k)).collect();
        missing.sort_unstable();
        missing.dedup();
        missing
    }

    fn put_all(&self, measured: Vec<((usize, bool), Option<Edge>)>) {
        if let Ok(mut m) = self.edges.lock() {
            m.extend(measured);
        }
    }

    /// Edges kept so far.
    pub fn len(&self) -> usize {
        self.edges.lock().map_or(0, |m| m.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The edge sounds of one corpus as a selection reads them: from the planner's
/// [`EdgeStore`], else measured in the audio (and kept there).
struct EdgeReader<'a> {
    mono: MonoView<'a>,
    rate: u32,
    store: &'a EdgeStore,
}

/// Length of the frame an edge is measured over (seconds).
const EDGE_S: f64 = 0.025;

impl<'a> EdgeReader<'a> {
    fn new(mono: MonoView<'a>, rate: u32, store: &'a EdgeStore) -> Self {
        Self { mono, rate, store }
    }

    /// The first [`EDGE_S`] of phone `i`.
    fn head(&self, corpus: &SoundTable, i: usize) -> Option<Edge> {
        self.edge_of(corpus, i, false)
    }

    /// The last [`EDGE_S`] of phone `i`.
    fn tail(&self, corpus: &SoundTable, i: usize) -> Option<Edge> {
        self.edge_of(corpus, i, true)
    }

    /// The first (`tail` false) or last [`EDGE_S`] of phone `i`.
    fn edge_of(&self, corpus: &SoundTable, i: usize, tail: bool) -> Option<Edge> {
        let range = corpus.range(i)?;
        self.store.get((i, tail)).unwrap_or_else(|| {
            let e = edge(self.mono, edge_samples(range, tail, self.rate), self.rate);
            self.store.put((i, tail), e);
            e
        })
    }
    /// Measures the edges `keys` ((phone, tail?)) that the store does not hold, in
    /// parallel, and keeps them there.
    fn measure(&self, corpus: &SoundTable, keys: impl Iterator<Item = (usize, bool)>) {
        use rayon::prelude::*;
        let missing = self.store.missing(keys);
        let measured: Vec<((usize, bool), Option<Edge>)> = missing
            .into_par_iter()
            .filter_map(|(i, tail)| {
                let range = corpus.range(i)?;
                let e = edge(self.mono, edge_samples(range, tail, self.rate), self.rate);
                Some(((i, tail), e))
            })
            .collect();
        self.store.put_all(measured);
    }
}

/// The samples an edge of a phone of source samples `range` is measured over: its first
/// (`tail` false) or last [`EDGE_S`].
fn edge_samples(range: &Range<u64>, tail: bool, rate: u32) -> Range<usize> {
    let n = (EDGE_S * rate as f64) as usize;
    if tail {
        (range.end as usize).saturating_sub(n)..range.end as usize
    } else {
        range.start as usize..range.start as usize + n
    }
}

/// Band energies and pitch of mono samples `range` (`None` when there are too few).
fn edge(mono: MonoView<'_>, range: Range<usize>, rate: u32) -> Option<Edge> {
    // Decimate to about 11 kHz by block means (a crude low-pass, enough for band energies
    // up to 5 kHz and for pitch).
    let d = ((rate as f64 / 11_025.0).round() as usize).max(1);
    let raw: Vec<f32> = mono.samples(range).collect();
    let x: Vec<f64> = raw
        .chunks_exact(d)
        .map(|c| c.iter().map(|&s| s as f64).sum::<f64>() / d as f64)
        .collect();
    let fs = rate as f64 / d as f64;
    if x.len() < 64 {
        return None;
    }
    Some(Edge {
        bands: {
            let mut b = [0.0; BANDS];
            for (d, v) in b.iter_mut().zip(band_energies(&x, fs)) {
                *d = v;
            }
            b
        },
        f0: pitch(&x, fs),
    })
}

/// Bands of an edge's spectrum.
const BANDS: usize = 12;

/// Energies (dB) of [`BANDS`] bands, log-spaced from 100 Hz to 5 kHz, of Hann-windowed `x` at `fs`.
fn band_energies(x: &[f64], fs: f64) -> Vec<f64> {
    let n = x.len();
    let w: Vec<f64> = with_hann(n, |hann| x.iter().zip(hann).map(|(v, h)| v * h).collect());
    const PER_BAND: usize = 3;
    let (lo, hi) = (100.0f64, 5000.0f64.min(fs / 2.0 * 0.95));
    (0..BANDS)
        .map(|b| {
            let mut e = 0.0;
            for k in 0..PER_BAND {
                let t = (b * PER_BAND + k) as f64 / (BANDS * PER_BAND - 1) as f64;
                let f = lo * (hi / lo).powf(t);
                // |Σ wᵢ·e^(−jωi)|² by Goertzel's recurrence: one cosine per frequency, not
                // two per sample (a plan computes thousands of edges while the user types).
                let c = 2.0 * (std::f64::consts::TAU * f / fs).cos();
                let (mut s1, mut s2) = (0.0f64, 0.0f64);
                for &v in &w {
                    let s0 = v + c * s1 - s2;
                    s2 = s1;
                    s1 = s0;
                }
                e += (s1 * s1 + s2 * s2 - c * s1 * s2).max(0.0);
            }
            10.0 * (e / PER_BAND as f64 / n as f64 + 1e-10).log10()
        })
        .collect()
}

/// `f` of the Hann window of `n` samples, kept per thread (every edge has the same length,
/// and its cosines cost as much as the band energies).
fn with_hann<T>(n: usize, f: impl FnOnce(&[f64]) -> T) -> T {
    thread_local! {
        static HANN: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    HANN.with(|h| {
        let mut h = h.borrow_mut();
        if h.len() != n {
            *h = (0..n)
                .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
                .collect();
        }
        f(&h)
    })
}

/// Pitch (Hz) of `x` at `fs` by normalized autocorrelation over 70–400 Hz: the shortest
/// lag whose peak is within 10 % of the best (so not an octave below); `None` when the best
/// is below 0.5 (unvoiced or silent).
fn pitch(x: &[f64], fs: f64) -> Option<f64> {
    let n = x.len();
    let (lo, hi) = (
        ((fs / 400.0) as usize).max(1),
        ((fs / 70.0) as usize).min(n * 2 / 3),
    );
    if hi <= lo + 1 {
        return None;
    }
    // Energies of x[..n − lag] and x[lag..] from prefix sums of x².
    let mut sq = Vec::with_capacity(n + 1);
    sq.push(0.0);
    for &v in x {
        sq.push(sq[sq.len() - 1] + v * v);
    }
    let r: Vec<f64> = (lo..=hi)
        .map(|lag| {
            let xy: f64 = x[..n - lag].iter().zip(&x[lag..]).map(|(a, b)| a * b).sum();
            let (xx, yy) = (sq[n - lag], sq[n] - sq[lag]);
            xy / (xx * yy).sqrt().max(1e-12)
        })
        .collect();
    let best = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if best < 0.5 {
        return None;
    }
    let k = (1..r.len() - 1)
        .find(|&k| r[k] >= 0.9 * best && r[k] >= r[k - 1] && r[k] >= r[k + 1])
        .or_else(|| r.iter().position(|&v| v == best))?;
    Some(fs / (lo + k) as f64)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn tone(freq: f64, rate: u32, n: usize, amp: f64) -> Vec<f32> {
        (0..n)
            .map(|i| (amp * (std::f64::consts::TAU * freq * i as f64 / rate as f64).sin()) as f32)
            .collect()
    }

    #[test]
    fn pitch_of_a_tone_and_none_for_silence() {
        let fs = 11_025.0;
        let x: Vec<f64> = tone(150.0, 11_025, 400, 0.5)
            .iter()
            .map(|&s| s as f64)
            .collect();
        let f = pitch(&x, fs).unwrap();
        assert!((f - 150.0).abs() < 5.0, "{f}");
        assert_eq!(pitch(&[0.0; 400], fs), None);
    }

    #[test]
    fn band_energies_see_where_the_energy_is() {
        let fs = 11_025.0;
        let low: Vec<f64> = tone(200.0, 11_025, 300, 0.5)
            .iter()
            .map(|&s| s as f64)
            .collect();
        let high: Vec<f64> = tone(3000.0, 11_025, 300, 0.5)
            .iter()
            .map(|&s| s as f64)
            .collect();
        let (a, b) = (band_energies(&low, fs), band_energies(&high, fs));
        assert!(a[1] > b[1] + 20.0, "{a:?} {b:?}");
        assert!(b[10] > a[10] + 20.0, "{a:?} {b:?}");
        assert!(band_distance(&a, &a) == 0.0 && band_distance(&a, &b) > 10.0);
    }

    #[test]
    fn neighbours_and_stretch_price_a_candidate() {
        let sound = |p: &'static str, i: u64| Sound {
            phoneme: p,
            range: i * 100..(i + 1) * 100,
        };
        // "B AA S": the AA (index 1) between B and S.
        let corpus = SoundTable::new([sound("B", 0), sound("AA", 1), sound("S", 2)]);
        let cost = |before, after, len| target_cost(&corpus, 1, len, before, after);
        assert_eq!(cost(Some("B"), Some("S"), 100), 0.0);
        // P looks like B (same viseme): half the price of T, which does not.
        let (p, t) = (cost(Some("P"), None, 100), cost(Some("T"), None, 100));
        assert!(p > 0.0 && p < t, "{p} {t}");
        // Stretching costs, and far more beyond what WSOLA does well.
        let (a, b) = (cost(None, None, 150), cost(None, None, 400));
        assert!(a > 0.0 && b > a + FAR_STRETCH, "{a} {b}");
    }

    /// A recording "a b c | b c" where the first "b c" is consecutive: asking for "b c"
    /// takes that run; asking for "c" alone takes the one whose length fits.
    #[test]
    fn runs_and_lengths_are_preferred() {
        let rate = 16_000;
        let mut audio = Vec::new();
        for f in [200.0, 300.0, 400.0, 0.0, 300.0, 400.0] {
            audio.extend(tone(f, rate, 1600, 0.3));
        }
        let mono = MonoView::new(&audio, 1);
        let names = ["a", "b", "c", "sp", "b", "c"];
        let mut corpus: Vec<Sound> = names
            .iter()
            .enumerate()
            .map(|(i, p)| Sound {
                phoneme: p,
                range: (i as u64 * 1600)..(i as u64 + 1) * 1600,
            })
            .collect();
        let want = |p: &'static str, len: u64| Wanted { phoneme: p, len };
        // "b c" after "a": the first run (context and contiguity).
        let store = EdgeStore::default();
        let table = SoundTable::new(corpus.clone());
        let pick = |store: &EdgeStore| {
            select(
                &table,
                &[want("b", 1600), want("c", 1600)],
                Some("a"),
                None,
                mono,
                rate,
                store,
            )
        };
        assert_eq!(pick(&store), vec![Some(1), Some(2)]);
        // The edges it measured are kept, and a second selection from them agrees.
        let kept = store.len();
        assert!(kept > 0);
        assert_eq!(pick(&store), vec![Some(1), Some(2)]);
        assert_eq!(store.len(), kept);
        // Without context, but the second "c" is as long as wanted and the first is not.
        corpus[2].range = 3200..3400;
        let table = SoundTable::new(corpus.clone());
        // (A changed corpus: a store of its own.)
        let got = select(
            &table,
            &[want("c", 1600)],
            None,
            None,
            mono,
            rate,
            &EdgeStore::default(),
        );
        assert_eq!(got, vec![Some(5)]);
        // A phoneme the recording lacks is None; the others are still chosen.
        let got = select(
            &table,
            &[want("x", 800), want("b", 1600)],
            None,
            None,
            mono,
            rate,
            &EdgeStore::default(),
        );
        assert_eq!(got[0], None);
        assert!(got[1].is_some());
    }

    proptest::proptest! {
        /// The Viterbi's choice costs what the best of every combination costs (all
        /// candidates kept: each phoneme has fewer than KEEP phones here).
        #[test]
        fn selection_is_optimal(
            kinds in proptest::collection::vec(0usize..3, 1..12),
            freqs in proptest::collection::vec(100.0f64..900.0, 12),
            wanted in proptest::collection::vec((0usize..3, 800u64..4000), 1..4),
            left in proptest::option::of(0usize..3),
        ) {
            let rate = 16_000;
            let names = ["a", "b", "sp"];
            let mut audio = Vec::new();
            for (k, f) in kinds.iter().zip(&freqs) {
                audio.extend(tone(if *k == 2 { 0.0 } else { *f }, rate, 1600, 0.3));
            }
            let mono = MonoView::new(&audio, 1);
            let table = SoundTable::new(kinds.iter().enumerate().map(|(i, &k)| Sound {
                phoneme: names[k],
                range: i as u64 * 1600..(i as u64 + 1) * 1600,
            }));
            let want: Vec<Wanted> = wanted
                .iter()
                .map(|&(k, len)| Wanted { phoneme: names[k % 2], len })
                .collect();
            let left = left.map(|k| names[k]);
            let store = EdgeStore::default();
            let got = select(&table, &want, left, None, mono, rate, &store);
            // Total cost of a choice (every wanted phone has one here, or none at all).
            let edges = EdgeReader::new(mono, rate, &store);
            let total = |choice: &[usize]| {
                let mut t = 0.0;
                for (q, &c) in choice.iter().enumerate() {
                    let before = if q == 0 { left } else { Some(want[q - 1].phoneme) };
                    let after = want.get(q + 1).map(|w| w.phoneme);
                    t += target_cost(&table, c, want[q].len, before, after);
                    if q > 0 {
                        let p = choice[q - 1];
                        let (pe, ce) = (Ends::of(&table, &edges, p), Ends::of(&table, &edges, c));
                        t += join_cost(&table, (p, &pe), (c, &ce));
                    }
                }
                t
            };
            let options: Vec<&[usize]> = want.iter().map(|w| table.of_phoneme(w.phoneme)).collect();
            if options.iter().any(|o| o.is_empty()) {
                // A phoneme the recording lacks splits the runs; covered elsewhere.
                return Ok(());
            }
            let mut best = f64::INFINITY;
            let mut idx = vec![0usize; want.len()];
            loop {
                let choice: Vec<usize> = idx.iter().zip(&options).map(|(&i, o)| o[i]).collect();
                best = best.min(total(&choice));
                let mut k = 0;
                while k < idx.len() {
                    idx[k] += 1;
                    if idx[k] < options[k].len() {
                        break;
                    }
                    idx[k] = 0;
                    k += 1;
                }
                if k == idx.len() {
                    break;
                }
            }
            let got: Vec<usize> = got.into_iter().map(|c| c.unwrap()).collect();
            let cost = total(&got);
            proptest::prop_assert!((cost - best).abs() < 1e-9, "chosen {cost}, best {best}");
        }
    }
}
