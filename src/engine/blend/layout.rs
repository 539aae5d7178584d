//! The output timeline in source-rate samples: cuts between source words, spans of kept
//! source audio and of new words (query phones with the speaker's lengths, matched by the
//! viseme search), and where every target word plays.
//!
//! Must not decide regions or frames; pure computation on the loaded clip.

use std::ops::Range;

use super::{PlanError, PlanOptions, Pronounce, SourceClip};
use crate::engine::job::JobContext;
use crate::engine::search::{DurationModel, Query, Searcher};
use crate::engine::voice;
use crate::timeline::plan::audio_samples_for_frames;
use crate::timeline::Word;
use crate::transcript::{Piece, Transaction};

/// What planning reads.
pub(super) struct Env<'a> {
    pub clip: &'a SourceClip,
    /// The mono mix of the source audio (read where it is needed).
    pub mono: voice::MonoView<'a>,
    pub pronounce: &'a dyn Pronounce,
    pub searcher: Option<&'a Searcher>,
    pub model: &'a DurationModel,
    pub options: &'a PlanOptions,
    /// Per insertion (in order), the take that speaks it, when the voice is not the own
    /// voice.
    pub voice: &'a [VoiceSlice],
    /// The speaker's mouth model, blended into the δ of new words.
    pub mouth: Option<&'a super::mouth_model::MouthModel>,
    /// The source's cuts ([`cuts`]), made once per planner.
    pub cuts: std::sync::Arc<Vec<u64>>,
    /// The corpus matched by phoneme ([`crate::engine::search::Corpus::new_phonemic`]) as
    /// the own voice's unit selection reads them (`None` without a corpus), indexed once by
    /// the planner: where the sounds of new words are cut.
    pub unit_sounds: Option<&'a voice::sound_table::SoundTable>,
    /// Edge sounds of those phones measured by earlier plans, kept by the planner.
    pub unit_edges: &'a voice::units::EdgeStore,
}

/// The words of one insertion in a prepared take.
#[derive(Debug, Clone)]
pub(super) struct VoiceSlice {
    /// Index into the plan's `takes`.
    pub take: u32,
    pub data: std::sync::Arc<voice::take::Take>,
    pub words: Range<usize>,
}

/// One query phone of new words.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct VoicePhone {
    pub label: String,
    pub out_len: u64,
    /// Matched corpus phone and its source sample range (the mouth: matched by viseme).
    pub corpus: Option<(usize, Range<u64>)>,
    /// The corpus phone whose sound says it (matched by phoneme; own voice only).
    pub sound: Option<(usize, Range<u64>)>,
    /// The source samples of the corpus phones just before and after [`VoicePhone::sound`]
    /// in the recording, each given only when it is the phoneme that comes before / after
    /// this phone in the new words: a join can then be cut in that phone's middle, where
    /// the sound is steady, instead of at the aligner's boundary.
    pub around: [Option<Range<u64>>; 2],
}

/// A search segment: query phones `query` (indices into the span's phones) ← corpus phones.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SpanMatch {
    pub query: Range<usize>,
    pub corpus: Range<usize>,
    pub source_s: (f64, f64),
    pub query_labels: Vec<String>,
    pub corpus_labels: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub(super) enum SpanKind {
    /// Source samples from `src_start`.
    Source { src_start: u64 },
    /// New words.
    Voice {
        phones: Vec<VoicePhone>,
        matches: Vec<SpanMatch>,
        /// Take index and first sample frame, when a take speaks them (else own voice).
        take: Option<(u32, u64)>,
    },
}

/// A stretch of the output, in source-rate sample frames.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Span {
    pub out_start: u64,
    pub len: u64,
    pub kind: SpanKind,
}

impl Span {
    pub fn out_end(&self) -> u64 {
        self.out_start + self.len
    }
}

/// Where a target word comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Origin {
    Source(usize),
    New,
}

#[derive(Debug, Clone, PartialEq)]
pub(super) struct Layout {
    pub spans: Vec<Span>,
    /// Per source boundary `0..=n` (before word i; `n` = after the last), source samples.
    pub cuts: Vec<u64>,
    /// Per target word: origin and output sample range.
    pub origin: Vec<Origin>,
    pub word_out: Vec<Range<u64>>,
    /// Output length in samples (before padding to whole frames).
    pub total: u64,
    /// Source length in samples (the video's duration).
    pub source_len: u64,
}

/// Lays out the output of `tx` (edited words `edited`, for the text of new words).
pub(super) fn layout(
    env: &Env<'_>,
    tx: &Transaction,
    edited: &[Word],
    ctx: &JobContext,
) -> Result<Layout, PlanError> {
    let clip = env.clip;
    let rate = clip.sample_rate as f64;
    let source_len = audio_samples_for_frames(clip.frames as u64, clip.sample_rate, clip.fps);
    let cuts = env.cuts.to_vec();
    if cuts.len() != clip.words.len() + 1 {
        return Err(PlanError::Internal(format!(
            "{} cuts for {} words",
            cuts.len(),
            clip.words.len()
        )));
    }
    let n = clip.words.len();
    let mut spans: Vec<Span> = Vec::new();
    let mut origin = Vec::new();
    let mut word_out = Vec::new();
    let mut at = 0u64;
    push_source(&mut spans, &mut at, 0, cuts[0]);
    let mut target = 0usize;
    let mut insertion = 0usize;
    for piece in tx.pieces() {
        ctx.check_cancelled()?;
        match piece {
            Piece::Source { start, end } => {
                for i in *start..*end {
                    origin.push(Origin::Source(i));
                    word_out.push(at + (cuts[i] - cuts[*start])..at + (cuts[i + 1] - cuts[*start]));
                }
                push_source(&mut spans, &mut at, cuts[*start], cuts[*end]);
            }
            Piece::New { words } => {
                let insert_at = spans.last().map_or(0.0, |s| match s.kind {
                    SpanKind::Source { src_start } => (src_start + s.len) as f64 / rate,
                    SpanKind::Voice { .. } => 0.0,
                });
                let span = new_words(
                    env,
                    edited,
                    target,
                    words,
                    insert_at,
                    at,
                    env.voice.get(insertion),
                    &mut word_out,
                    ctx,
                )?;
                insertion += 1;
                origin.extend(std::iter::repeat_n(Origin::New, words.len()));
                if span.len > 0 {
                    at += span.len;
                    spans.push(span);
                }
            }
        }
        target += piece.len();
    }
    push_source(&mut spans, &mut at, cuts[n], source_len);
    Ok(Layout {
        spans,
        cuts,
        origin,
        word_out,
        total: at,
        source_len,
    })
}

/// Appends source samples `from..to`, merging with a span that ends where it starts.
fn push_source(spans: &mut Vec<Span>, at: &mut u64, from: u64, to: u64) {
    if to <= from {
        return;
    }
    let len = to - from;
    if let Some(Span {
        len: l,
        kind: SpanKind::Source { src_start },
        ..
    }) = spans.last_mut()
    {
        if *src_start + *l == from {
            *l += len;
            *at += len;
            return;
        }
    }
    spans.push(Span {
        out_start: *at,
        len,
        kind: SpanKind::Source { src_start: from },
    });
    *at += len;
}

/// Cut before every source word and after the last, at the quietest point of the pause
/// (source samples, non-decreasing). They depend on the source alone, so a planner computes
/// them once ([`Env::cuts`]) and every plan of it reuses them.
pub(super) fn cuts(clip: &SourceClip, mono: voice::MonoView<'_>, slack: f64) -> Vec<u64> {
    use rayon::prelude::*;
    let rate = clip.sample_rate as f64;
    let source_len = audio_samples_for_frames(clip.frames as u64, clip.sample_rate, clip.fps);
    let words = &clip.words;
    let n = words.len();
    let window = (0.010 * rate).round() as usize;
    let dur = source_len as f64 / rate;
    // Where each cut may go (sequential: it depends on the words before), then the quietest
    // point of each pause (independent, so in parallel: an hour has ten thousand of them).
    let mut ranges = Vec::with_capacity(n + 1);
    let mut prev_end = 0.0f64;
    let mut prev_start = 0.0f64;
    for i in 0..=n {
        let next = words[i.min(n)..].iter().find(|w| w.is_timed());
        let (next_start, next_end) = next
            .and_then(|w| Some((w.start?.0, w.end?.0)))
            .unwrap_or((dur, dur));
        let (lo, hi) = (prev_end.min(next_start), next_start.max(prev_end));
        let lo_s = (lo - slack).max(prev_start).max(0.0);
        let hi_s = (hi + slack).min(next_end).min(dur);
        ranges.push((lo, hi, lo_s, hi_s));
        if let Some(w) = words.get(i).filter(|w| w.is_timed()) {
            prev_start = w.start.map_or(prev_start, |s| s.0);
            prev_end = w.end.map_or(prev_end, |e| e.0);
        }
    }
    let picks: Vec<u64> = ranges
        .par_iter()
        .map(|&(lo, hi, lo_s, hi_s)| {
            let (a, b) = (
                (lo_s * rate).round() as usize,
                (hi_s * rate).round() as usize,
            );
            // The energy of the pause only: the mix is read there and nowhere else.
            voice::Energy::near(mono, a..b.saturating_add(1), window)
                .quietest(a, b)
                .map_or(((lo + hi) / 2.0 * rate).round() as u64, |p| p as u64)
        })
        .collect();
    let mut last = 0u64;
    picks
        .into_iter()
        .map(|pick| {
            last = pick.clamp(last, source_len);
            last
        })
        .collect()
}

/// The span of new words `words` (target index `target`), inserted at source time `at_s`,
/// starting at output sample `out_start`; pushes each word's output range.
#[allow(clippy::too_many_arguments)]
fn new_words(
    env: &Env<'_>,
    edited: &[Word],
    target: usize,
    words: &[Word],
    at_s: f64,
    out_start: u64,
    take: Option<&VoiceSlice>,
    word_out: &mut Vec<Range<u64>>,
    ctx: &JobContext,
) -> Result<Span, PlanError> {
    if let Some(slice) = take {
        return take_words(env, words, at_s, out_start, slice, word_out, ctx);
    }
    let mut labels: Vec<String> = Vec::new();
    let mut word_phones = Vec::with_capacity(words.len());
    for (k, w) in words.iter().enumerate() {
        let next = edited.get(target + k + 1).map(|n| n.text.as_str());
        let prev = (target + k)
            .checked_sub(1)
            .and_then(|i| edited.get(i))
            .map(|n| n.text.as_str());
        let phones = env
            .pronounce
            .phones(&w.text, prev, next)
            .map_err(|reason| PlanError::Pronounce {
                word: w.text.clone(),
                reason,
            })?;
        word_phones.push(labels.len()..labels.len() + phones.len());
        labels.extend(phones);
    }
    let text = || {
        words
            .iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    };
    if labels.is_empty() {
        word_out.extend(std::iter::repeat_n(out_start..out_start, words.len()));
        return Ok(Span {
            out_start,
            len: 0,
            kind: SpanKind::Voice {
                phones: Vec::new(),
                matches: Vec::new(),
                take: None,
            },
        });
    }
    if env.clip.audio.is_empty() {
        return Err(PlanError::NoAudio(env.clip.name.clone()));
    }
    if env.searcher.is_none() {
        return Err(PlanError::NoCorpus { words: text() });
    }
    let starts: Vec<usize> = word_phones.iter().map(|r| r.start).collect();
    super::trace("plan: pronounced");
    let (mut phones, matches, bounds) = searched(env, &labels, &starts, None, at_s, ctx)?;
    sounds(env, &mut phones, &starts, at_s, ctx)?;
    for r in word_phones {
        word_out.push(out_start + bounds[r.start]..out_start + bounds[r.end]);
    }
    Ok(Span {
        out_start,
        len: bounds[labels.len()],
        kind: SpanKind::Voice {
            phones,
            matches,
            take: None,
        },
    })
}

/// Phones of new words, their search segments, and their cumulative bounds in samples.
type Searched = (Vec<VoicePhone>, Vec<SpanMatch>, Vec<u64>);

/// Longest query searched as one: the exact search of Eq. 2 considers every piece of the
/// query, so its cost grows with the cube of the query's length (300 words took 9 s, 900
/// minutes). Longer insertions are searched in consecutive parts of whole words, each at
/// most this many phones (about 35 words); only a matched piece spanning a part boundary is
/// given up.
const MAX_QUERY_PHONES: usize = 120;

/// Consecutive ranges of `0..n` phones, cut only at `word_starts`, each at most
/// [`MAX_QUERY_PHONES`] long unless one word alone is longer.
fn query_parts(n: usize, word_starts: &[usize]) -> Vec<Range<usize>> {
    let mut parts = Vec::new();
    let mut start = 0;
    let mut last_cut = 0;
    for &w in word_starts.iter().chain(std::iter::once(&n)) {
        if w <= start {
            continue;
        }
        if w - start > MAX_QUERY_PHONES && last_cut > start {
            parts.push(start..last_cut);
            start = last_cut;
        }
        last_cut = w;
    }
    if start < n {
        parts.push(start..n);
    }
    parts
}

/// Query phones with their lengths (from `durations`, else the speaker's duration model)
/// matched by the viseme search: the phones, the search segments, and the cumulative phone
/// bounds in samples. `word_starts`: the phone index where each word starts (long queries
/// are searched in parts of whole words, [`MAX_QUERY_PHONES`]).
fn searched(
    env: &Env<'_>,
    labels: &[String],
    word_starts: &[usize],
    durations: Option<&[f64]>,
    at_s: f64,
    ctx: &JobContext,
) -> Result<Searched, PlanError> {
    let rate = env.clip.sample_rate as f64;
    let text = || labels.join(" ");
    let searcher = env
        .searcher
        .ok_or_else(|| PlanError::NoCorpus { words: text() })?;
    let parts = query_parts(labels.len(), word_starts);
    let mut lengths = Vec::with_capacity(labels.len());
    let mut segments = Vec::new();
    for (k, part) in parts.iter().enumerate() {
        let n = parts.len() as f32;
        let query = Query::from_labels(
            &labels[part.clone()],
            durations.map(|d| &d[part.clone()]),
            env.model,
            Some(at_s),
        )?;
        super::trace("plan: query");
        let result = searcher.search(&query, &ctx.sub(k as f32 / n, (k + 1) as f32 / n))?;
        super::trace(&format!(
            "plan: search [{}] {} matched {} reused {} cells",
            query.labels().join(" "),
            result.stats.pieces_matched,
            result.stats.pieces_reused,
            result.stats.cells
        ));
        lengths.extend(query.phones.iter().map(|p| p.duration));
        for mut seg in result.segments {
            seg.query_start += part.start;
            seg.query_end += part.start;
            for pair in &mut seg.pairs {
                pair.0 = pair.0.map(|q| q + part.start);
            }
            segments.push(seg);
        }
    }
    // Phone lengths by cumulative rounding, so the span is exactly the rounded sum.
    let mut bounds = Vec::with_capacity(labels.len() + 1);
    let mut t = 0.0;
    bounds.push(0u64);
    for d in &lengths {
        t += d;
        bounds.push((t * rate).round() as u64);
    }
    let corpus = searcher.corpus();
    let mut phones: Vec<VoicePhone> = labels
        .iter()
        .enumerate()
        .map(|(j, l)| VoicePhone {
            label: l.clone(),
            out_len: bounds[j + 1] - bounds[j],
            corpus: None,
            sound: None,
            around: [None, None],
        })
        .collect();
    let mut matches = Vec::new();
    for seg in &segments {
        for &(q, c) in &seg.pairs {
            if let (Some(q), Some(c)) = (q, c) {
                if let Some(p) = phones.get_mut(q) {
                    p.corpus = Some((c, source_samples(corpus, c, rate)));
                }
            }
        }
        matches.push(SpanMatch {
            query: seg.query_start..seg.query_end,
            corpus: seg.corpus_start..seg.corpus_end,
            source_s: (seg.start_s, seg.end_s),
            query_labels: labels
                .get(seg.query_start..seg.query_end)
                .map(<[String]>::to_vec)
                .unwrap_or_default(),
            corpus_labels: seg.corpus_labels.clone(),
        });
    }
    Ok((phones, matches, bounds))
}

/// Corpus phone `c`'s source samples at `rate`.
pub(super) fn source_samples(
    corpus: &crate::engine::search::Corpus,
    c: usize,
    rate: f64,
) -> Range<u64> {
    let sample = |s: f64| (s * rate).round().max(0.0) as u64;
    let start = corpus.time_at(c);
    sample(start)..sample(start + corpus.duration(c).unwrap_or(0.0))
}

/// The own voice's sound of each phone: the same phones, at the lengths the mouth got,
/// chosen from the corpus by phoneme ([`Env::unit_sounds`]) with unit selection
/// ([`voice::units::select`]: neighbours in the recording, stretch, and join costs), so a new
/// /b/ is cut from a /b/ the speaker said — preferably in a run of the phones around it —
/// and not from the /p/ or /m/ the mouth search may have chosen. A phone the recording
/// lacks keeps the mouth's match.
fn sounds(
    env: &Env<'_>,
    phones: &mut [VoicePhone],
    _word_starts: &[usize],
    at_s: f64,
    ctx: &JobContext,
) -> Result<(), PlanError> {
    use crate::transcript::viseme::phoneme_identity;
    let Some(sounds) = env.unit_sounds else {
        return Ok(());
    };
    ctx.check_cancelled()?;
    let rate = env.clip.sample_rate as f64;
    // The phones said just before and after the insertion point.
    let at = (at_s * rate).round().max(0.0) as u64;
    let (left, right) = sounds.around(at, (0.02 * rate) as u64);
    let (left, right) = (
        left.and_then(|i| sounds.phoneme(i)),
        right.and_then(|i| sounds.phoneme(i)),
    );
    let ids: Vec<String> = phones
        .iter()
        .map(|p| phoneme_identity(&p.label).to_string())
        .collect();
    let wanted: Vec<voice::units::Wanted<'_>> = ids
        .iter()
        .zip(phones.iter())
        .map(|(id, p)| voice::units::Wanted {
            phoneme: id,
            len: p.out_len,
        })
        .collect();
    let chosen = voice::units::select(
        sounds,
        &wanted,
        left,
        right,
        env.mono,
        env.clip.sample_rate,
        env.unit_edges,
    );
    super::trace("plan: sounds selected");
    for (q, c) in chosen.iter().enumerate() {
        let Some(c) = *c else { continue };
        let Some(s) = sounds.sound(c) else { continue };
        // A neighbour in the recording that is the new words' neighbour phone, touching.
        let fits = |n: Option<usize>, want: Option<&str>| {
            let n = sounds.sound(n?)?;
            (Some(n.phoneme) == want
                && n.phoneme != "sp"
                && (n.range.end == s.range.start || n.range.start == s.range.end))
                .then(|| n.range.clone())
        };
        let before = q
            .checked_sub(1)
            .and_then(|k| wanted.get(k))
            .map(|w| w.phoneme);
        let after = wanted.get(q + 1).map(|w| w.phoneme);
        let around = [fits(c.checked_sub(1), before), fits(Some(c + 1), after)];
        if let Some(p) = phones.get_mut(q) {
            p.sound = Some((c, s.range.clone()));
            p.around = around;
        }
    }
    Ok(())
}

/// New words spoken by a take: its phones and their lengths (the video follows the heard
/// audio phone by phone), searched for visemes like own-voice words.
fn take_words(
    env: &Env<'_>,
    words: &[Word],
    at_s: f64,
    out_start: u64,
    slice: &VoiceSlice,
    word_out: &mut Vec<Range<u64>>,
    ctx: &JobContext,
) -> Result<Span, PlanError> {
    let rate = env.clip.sample_rate as f64;
    let t = &slice.data;
    let (Some(first), Some(last)) = (
        t.words.get(slice.words.start),
        t.words.get(slice.words.end.saturating_sub(1)),
    ) else {
        return Err(PlanError::Internal(format!(
            "{}: has no words {:?} for \"{}\"",
            t.label,
            slice.words,
            words
                .iter()
                .map(|w| w.text.as_str())
                .collect::<Vec<_>>()
                .join(" ")
        )));
    };
    let (from, to) = (first[0], last[1]);
    // Speech phones of these words, each lasting until the next one starts (pauses inside
    // belong to the phone before them).
    let speech: Vec<&crate::engine::align::AlignedPhone> = t
        .phones
        .iter()
        .filter(|p| p.label != "sp" && p.end > from && p.start < to)
        .collect();
    if speech.is_empty() {
        return Err(PlanError::Internal(format!(
            "{}: no phones between {from:.2} and {to:.2} s",
            t.label
        )));
    }
    let mut labels = Vec::with_capacity(speech.len());
    let mut durations = Vec::with_capacity(speech.len());
    let mut word_of = Vec::with_capacity(speech.len());
    for (j, p) in speech.iter().enumerate() {
        let start = if j == 0 { from } else { p.start.max(from) };
        let end = speech.get(j + 1).map_or(to, |n| n.start.min(to));
        labels.push(p.label.clone());
        durations.push((end - start).max(1e-3));
        word_of.push(p.word.unwrap_or(slice.words.start));
    }
    let starts: Vec<usize> = (0..word_of.len())
        .filter(|&j| j == 0 || word_of[j] != word_of[j - 1])
        .collect();
    let (phones, matches, bounds) = searched(env, &labels, &starts, Some(&durations), at_s, ctx)?;
    for k in 0..words.len() {
        let w = slice.words.start + k;
        let first = word_of.iter().position(|&x| x == w);
        let end = word_of.iter().rposition(|&x| x == w).map(|i| i + 1);
        match (first, end) {
            (Some(a), Some(b)) => word_out.push(out_start + bounds[a]..out_start + bounds[b]),
            _ => {
                let at = word_out.last().map_or(out_start, |r| r.end);
                word_out.push(at..at);
            }
        }
    }
    let start_sample = (from * rate).round().max(0.0) as u64;
    Ok(Span {
        out_start,
        len: bounds[labels.len()],
        kind: SpanKind::Voice {
            phones,
            matches,
            take: Some((slice.take, start_sample)),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_queries_are_cut_into_parts_of_whole_words() {
        // Short: one part.
        assert_eq!(query_parts(10, &[0, 3, 7]), vec![0..10]);
        // 100 words of 4 phones: parts of at most MAX_QUERY_PHONES, cut at word starts,
        // covering every phone once, in order.
        let starts: Vec<usize> = (0..100).map(|w| 4 * w).collect();
        let parts = query_parts(400, &starts);
        assert!(parts.len() >= 400 / MAX_QUERY_PHONES);
        assert_eq!(parts[0].start, 0);
        assert_eq!(parts.last().unwrap().end, 400);
        for w in parts.windows(2) {
            assert_eq!(w[0].end, w[1].start);
        }
        for p in &parts {
            assert!(p.len() <= MAX_QUERY_PHONES && p.start % 4 == 0, "{p:?}");
        }
        // A word longer than the limit is a part of its own.
        let long = MAX_QUERY_PHONES + 5;
        assert_eq!(
            query_parts(long + 6, &[0, 3, 3 + long]),
            vec![0..3, 3..3 + long, 3 + long..long + 6]
        );
    }
}
