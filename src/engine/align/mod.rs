//! Forced alignment (paper sec. 3.1): the transcript's words and phones timed against the
//! speech, offline, with PocketSphinx 5 (en-us acoustic model from its PyPI sdist).
//!
//! How: the display words become spoken words (numbers and abbreviations expanded by
//! `transcript`); words PocketSphinx's dictionary lacks are added with retake's G2P (CMUdict,
//! else espeak-ng) with stress removed. Pass 1 aligns words over the whole recording, scoring
//! the acoustic model on every fourth frame only (it just finds the pauses; a recording over
//! 90 s is walked in overlapping 30 s chunks from anchor to anchor, [`pass1`], so memory does
//! not grow with its length); the
//! recording is then cut at the silences pass 1 found into pieces of about
//! [`PIECE_TARGET_S`], and every piece is aligned again — words, then phones
//! (`ps_set_alignment`) — in parallel with rayon. A piece that fails is retried with wider
//! beams, then split in two; if it still fails, its words are returned with `aligned:
//! false` and no times. Nothing is ever spread evenly and called aligned.
//!
//! Must not write files; the caller stores the result in the project.

mod dereverb;
mod fallback;
mod ffi;
mod pass1;
mod result;
mod samples;
mod sphinx;

pub use fallback::place as place_by_synthetic_speech;
pub use result::{AlignedPhone, AlignedWord, Alignment, Timing};
pub use sphinx::{Beams, ModelPaths};

use rayon::prelude::*;
use std::path::PathBuf;

use crate::engine::job::{Cancelled, JobContext};
use crate::engine::phonetics;
use crate::timeline::Word;
use crate::transcript::{self, G2p};
use result::{Piece, TimedToken};
pub use samples::Samples;
use sphinx::{RawSegment, Sphinx, FRAME_RATE};

/// Pieces of the second pass aim at this length (seconds of audio).
pub const PIECE_TARGET_S: f64 = 20.0;
/// Pass 1 scores the acoustic model on every `PASS1_DS`-th frame only: it just finds pauses
/// to cut at (pass 2 aligns every frame).
const PASS1_DS: i64 = 4;
/// Audio kept on each side of a piece's words so their edges are not clipped.
const PIECE_MARGIN_S: f64 = 0.15;

#[derive(Debug, thiserror::Error)]
pub enum AlignError {
    #[error("{}: PocketSphinx model file missing; {}", path.display(), crate::engine::data_dir::Layout::get().remedy())]
    ModelMissing { path: PathBuf },
    #[error("the aligner found no path through the transcript for this audio")]
    SearchFailed,
    #[error("the transcript has no words to align")]
    NoWords,
    #[error(
        "the audio is silent (loudest 25 ms at {peak_dbfs:.0} dBFS); there is no speech to align"
    )]
    Silent { peak_dbfs: f64 },
    #[error("expected 16 kHz mono audio, got {rate} Hz with {channels} channels")]
    WrongAudio { rate: u32, channels: u16 },
    #[error("cannot pronounce {word:?}: {detail}")]
    Pronunciation { word: String, detail: String },
    #[error("aligner: {0}")]
    Internal(String),
    #[error("alignment cancelled")]
    Cancelled(#[from] Cancelled),
}

/// Align `words` (display words of the transcript) to `audio` (16 kHz mono samples).
pub fn align(
    words: &[Word],
    audio: &[f32],
    model: &ModelPaths,
    ctx: &JobContext,
) -> Result<Alignment, AlignError> {
    align_pcm(words, &to_i16(audio), model, ctx)
}

/// [`align`] on 16 kHz mono 16-bit samples (what the recognizer takes; half the memory of
/// float samples, so a long recording is held only this way).
pub fn align_pcm(
    words: &[Word],
    pcm: &[i16],
    model: &ModelPaths,
    ctx: &JobContext,
) -> Result<Alignment, AlignError> {
    align_reported(words, pcm, model, ctx).map(|(a, _)| a)
}

/// [`align_pcm`] with how each piece of pass 2 went (in recording order).
pub fn align_reported(
    words: &[Word],
    pcm: &[i16],
    model: &ModelPaths,
    ctx: &JobContext,
) -> Result<(Alignment, Vec<PieceReport>), AlignError> {
    align_samples(words, &Samples::Memory(pcm), model, ctx)
}

/// [`align_reported`] on samples in memory or spilled to a file ([`Samples`]).
pub fn align_samples(
    words: &[Word],
    pcm: &Samples,
    model: &ModelPaths,
    ctx: &JobContext,
) -> Result<(Alignment, Vec<PieceReport>), AlignError> {
    trace("start");
    let reports = Reports::default();
    ctx.report(0.0, "preparing pronunciations");
    let spoken = spoken_tokens(words);
    if spoken.iter().all(|s| s.is_empty()) {
        return Err(AlignError::NoWords);
    }
    let peak_dbfs = loudest_window_dbfs(pcm)?;
    if peak_dbfs < SILENCE_DBFS {
        return Err(AlignError::Silent { peak_dbfs });
    }
    // A reverberant room's tails cleaned off first (a dry recording is left as it is).
    let (front, cleaned) = dereverb::front_end(pcm)?;
    trace(&format!(
        "dereverb: band gain {:.2} dB, {}",
        front.band_gain_db,
        if front.applied {
            "applied"
        } else {
            "not needed"
        }
    ));
    let pcm: &Samples = match &cleaned {
        Some(c) => c,
        None => pcm,
    };
    ctx.check_cancelled()?;
    let flat: Vec<(usize, String)> = spoken
        .iter()
        .enumerate()
        .flat_map(|(i, toks)| toks.iter().map(move |t| (i, t.clone())))
        .collect();
    let additions = oov_pronunciations(&flat, model)?;
    ctx.check_cancelled()?;

    trace("pronunciations done");
    ctx.report(0.05, "aligning words (pass 1)");
    // Pass 1 only finds the pauses to cut at: default beams (narrower beams were measured
    // to fail and cost a retry), widened if they fail.
    let timed = if pcm.seconds() <= pass1::WHOLE_S {
        // A short recording is aligned from memory (at most `WHOLE_S` of samples).
        let whole = pcm.window(0..pcm.len())?;
        let pieces = pass1_whole(&flat, &whole, &additions, model)?;
        ctx.check_cancelled()?;
        trace(&format!("pass 1 done, {} pieces", pieces.len()));
        ctx.report(0.3, "aligning phones (pass 2)");
        pass2(
            &pieces,
            &flat,
            &Samples::Memory(&whole),
            &additions,
            model,
            &ctx.sub(0.3, 1.0),
            &reports,
        )?
    } else {
        align_long(&flat, pcm, &additions, model, ctx, &reports)?
    };
    let mut alignment = result::assemble(words, &flat, timed, pcm.seconds());
    trace("assembled");
    if !alignment.unaligned_words.is_empty() {
        ctx.report(0.99, "placing the words the aligner missed");
        place_unaligned(&mut alignment, &spoken, pcm)?;
    }
    let mut reports = reports.into_inner().unwrap_or_else(|p| p.into_inner());
    reports.sort_by(|a, b| a.start.total_cmp(&b.start).then(a.end.total_cmp(&b.end)));
    Ok((alignment, reports))
}

/// How one piece of the recording (pass 2) went, for diagnosing failures from `--json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PieceReport {
    /// Seconds of the recording.
    pub start: f64,
    pub end: f64,
    /// Display words `words[0]..words[1]` of the transcript in the piece.
    pub words: [usize; 2],
    /// The widest beam tried: "default", "wide" or "widest".
    pub beam: &'static str,
    /// "aligned"; "split" (no beam aligned it; its halves are reported on their own); or
    /// "failed" (too short to split: its words are left to the fallback).
    pub result: &'static str,
}

/// Pass 2's piece reports, gathered from its threads.
type Reports = std::sync::Mutex<Vec<PieceReport>>;

/// Words at most warped together by the fallback (its DTW is quadratic in length).
const FALLBACK_RUN: usize = 24;

/// Gives the words the aligner could not place times by [`fallback`]: each run of them is
/// warped into the stretch between its aligned neighbours (a long run in parts of at most
/// [`FALLBACK_RUN`] words and [`fallback::MAX_STRETCH_S`] of recording, the stretch shared by
/// word count). They stay in `unaligned_words`, with `timing` "fallback" and a low confidence.
fn place_unaligned(
    alignment: &mut Alignment,
    spoken: &[Vec<String>],
    audio: &Samples,
) -> Result<(), AlignError> {
    let unaligned = alignment.unaligned_words.clone();
    let mut runs: Vec<Vec<usize>> = Vec::new();
    for &wi in &unaligned {
        match runs.last_mut() {
            Some(run)
                if run
                    .last()
                    .is_some_and(|&l| (l + 1..wi).all(|k| spoken[k].is_empty())) =>
            {
                run.push(wi)
            }
            _ => runs.push(vec![wi]),
        }
    }
    let total = audio.seconds();
    for run in runs {
        let (first, last) = (run[0], run[run.len() - 1]);
        let before = alignment.words[..first].iter().rev().find(|w| w.aligned);
        let after = alignment.words[last + 1..].iter().find(|w| w.aligned);
        let t0 = before.and_then(|w| w.end).unwrap_or(0.0);
        let t1 = after.and_then(|w| w.start).unwrap_or(total).max(t0);
        let parts = run
            .len()
            .div_ceil(FALLBACK_RUN)
            .max(((t1 - t0) / fallback::MAX_STRETCH_S).ceil() as usize)
            .clamp(1, run.len());
        let per_part = run.len().div_ceil(parts);
        for (k, part) in run.chunks(per_part).enumerate() {
            let share = |i: usize| t0 + (t1 - t0) * (k * per_part + i) as f64 / run.len() as f64;
            let (a, b) = (share(0), share(part.len()));
            let (sa, sb) = (
                (a * 16_000.0) as usize,
                ((b * 16_000.0) as usize).min(audio.len()),
            );
            let texts: Vec<String> = part.iter().map(|&wi| spoken[wi].join(" ")).collect();
            let seg = audio.window(sa..sb.max(sa))?;
            let Some(spans) = fallback::place(&texts, &to_f32(&seg)) else {
                continue;
            };
            for (&wi, (s, e)) in part.iter().zip(spans) {
                let w = &mut alignment.words[wi];
                w.start = Some(a + s);
                w.end = Some(a + e);
                w.confidence = Some(fallback::FALLBACK_CONFIDENCE);
                w.timing = Some(Timing::Fallback);
            }
        }
    }
    Ok(())
}

/// Pass 1 in one search over the whole (short) recording, cut into pieces at its pauses.
fn pass1_whole(
    flat: &[(usize, String)],
    pcm: &[i16],
    additions: &[(String, String)],
    model: &ModelPaths,
) -> Result<Vec<Piece>, AlignError> {
    // Pass 1 only finds the pauses to cut at: default beams (narrower beams were measured
    // to fail and cost a retry), widened if they fail.
    let text = join_tokens(flat);
    for beams in [Beams::DEFAULT, Beams::WIDE] {
        let mut first = Sphinx::for_coarse_alignment(model, beams, PASS1_DS)?;
        add_words(&mut first, additions)?;
        match first.align(&text, pcm) {
            Ok(segs) => {
                let segs = word_segments(&segs);
                if segs.len() == flat.len() {
                    return Ok(cut_pieces(&segs, 0, pcm.len()));
                }
                break;
            }
            Err(AlignError::SearchFailed) => {}
            Err(e) => return Err(e),
        }
    }
    // Pass 1 failed: one piece over everything; the retry ladder takes it from there.
    Ok(vec![Piece {
        tokens: 0..flat.len(),
        samples: 0..pcm.len(),
    }])
}

/// Align every piece (pass 2) in parallel, progress from `span.0` to `span.1`.
fn pass2(
    pieces: &[Piece],
    flat: &[(usize, String)],
    pcm: &Samples,
    additions: &[(String, String)],
    model: &ModelPaths,
    ctx: &JobContext,
    reports: &Reports,
) -> Result<Vec<TimedToken>, AlignError> {
    // Counted and reported under one lock, so pieces finishing together on several threads
    // cannot report out of order (progress only goes forward).
    let done = std::sync::Mutex::new(0usize);
    let n = pieces.len();
    let results: Vec<Result<Vec<TimedToken>, AlignError>> = pieces
        .par_iter()
        .map(|p| {
            ctx.check_cancelled()?;
            let r = align_piece(p, flat, pcm, additions, model, 0, reports);
            if let Ok(mut k) = done.lock() {
                *k += 1;
                let f = *k as f32 / n.max(1) as f32;
                ctx.report(f, "aligning phones (pass 2)");
            }
            r
        })
        .collect();
    trace("pass 2 done");
    let mut timed: Vec<TimedToken> = Vec::new();
    for r in results {
        timed.extend(r?);
    }
    Ok(timed)
}

/// A long recording: pass 1 walks it chunk by chunk in bounded memory ([`pass1`]) on one
/// thread while pass 2 aligns the pieces it has finished on the others; where the walk
/// stops, the rest is cut by voiced time.
fn align_long(
    flat: &[(usize, String)],
    pcm: &Samples,
    additions: &[(String, String)],
    model: &ModelPaths,
    ctx: &JobContext,
    reports: &Reports,
) -> Result<Vec<TimedToken>, AlignError> {
    use rayon::iter::ParallelBridge;
    let total_s = pcm.seconds();
    let prefix = pass1::voiced_prefix(pcm)?;
    trace("voiced frames found");
    let (tx, rx) = std::sync::mpsc::channel::<Piece>();
    let cancelled = || ctx.cancel_token().is_cancelled();
    let reported = std::sync::Mutex::new(0.05f32);
    let report = |t: f64| {
        if let Ok(mut r) = reported.lock() {
            let f = (0.05 + 0.95 * (t / total_s) as f32).min(1.0);
            if f > *r {
                *r = f;
                ctx.report(f, "aligning words and phones");
            }
        }
    };
    let (walked, aligned) = rayon::join(
        || {
            let tx = tx;
            let mut send = |segs: &[RawSegment], first_tok: usize, a: usize, b: usize| {
                for p in cut_pieces(segs, a, b) {
                    let _ = tx.send(Piece {
                        tokens: p.tokens.start + first_tok..p.tokens.end + first_tok,
                        samples: p.samples,
                    });
                }
            };
            let walk = pass1::walk(flat, pcm, &prefix, additions, model, &cancelled, &mut send)?;
            if walk.tokens < flat.len() {
                trace(&format!(
                    "pass 1 stopped at token {} of {}, sample {}",
                    walk.tokens,
                    flat.len(),
                    walk.sample
                ));
                let rest = walk.tokens..flat.len();
                for p in proportional_pieces(rest, walk.sample..pcm.len(), &prefix) {
                    let _ = tx.send(p);
                }
            }
            trace("pass 1 done");
            Ok::<(), AlignError>(())
        },
        || {
            rx.into_iter()
                .par_bridge()
                .map(|p| {
                    ctx.check_cancelled()?;
                    let r = align_piece(&p, flat, pcm, additions, model, 0, reports);
                    report(p.samples.end as f64 / 16_000.0);
                    r
                })
                .collect::<Vec<Result<Vec<TimedToken>, AlignError>>>()
        },
    );
    walked?;
    trace("pass 2 done");
    let mut timed = Vec::new();
    for r in aligned {
        timed.extend(r?);
    }
    Ok(timed)
}

/// `tokens` over `samples` in pieces of about [`PIECE_TARGET_S`], tokens shared out by
/// voiced time (where pass 1 could not place them).
fn proportional_pieces(
    tokens: std::ops::Range<usize>,
    samples: std::ops::Range<usize>,
    prefix: &[f64],
) -> Vec<Piece> {
    let total_voiced = pass1::voiced_between(prefix, samples.start, samples.end).max(1e-3);
    let count = ((samples.len() as f64 / 16_000.0) / PIECE_TARGET_S)
        .ceil()
        .max(1.0) as usize;
    let step = samples.len() / count;
    let mut out = Vec::with_capacity(count);
    let mut tok = tokens.start;
    for k in 0..count {
        let a = samples.start + k * step;
        let b = if k + 1 == count {
            samples.end
        } else {
            a + step
        };
        let share = pass1::voiced_between(prefix, samples.start, b) / total_voiced;
        let tok_end = if k + 1 == count {
            tokens.end
        } else {
            (tokens.start + (share * tokens.len() as f64).round() as usize).clamp(tok, tokens.end)
        };
        out.push(Piece {
            tokens: tok..tok_end,
            samples: a..b,
        });
        tok = tok_end;
    }
    out.retain(|p| !p.tokens.is_empty());
    out
}

/// With `RETAKE_ALIGN_TRACE` set, print stage times to stderr (for benchmarking).
fn trace(stage: &str) {
    use std::sync::OnceLock;
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    if std::env::var_os("RETAKE_ALIGN_TRACE").is_some() {
        let t0 = START.get_or_init(std::time::Instant::now);
        // Resident and peak memory so far (Linux), to see which stage grows.
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let kb = |key: &str| {
            status
                .lines()
                .find(|l| l.starts_with(key))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<u64>().ok())
                .map_or(0, |v| v / 1024)
        };
        eprintln!(
            "align trace: {:8.3} s  rss {:5} MB peak {:5} MB  {stage}",
            t0.elapsed().as_secs_f64(),
            kb("VmRSS:"),
            kb("VmHWM:")
        );
    }
}

/// Spoken lower-case tokens for each display word (empty for unspoken tokens).
fn spoken_tokens(words: &[Word]) -> Vec<Vec<String>> {
    (0..words.len())
        .map(|i| {
            let next = words.get(i + 1).map(|w| w.text.as_str());
            transcript::spoken_words(&words[i].text, next)
                .into_iter()
                .map(|t| t.trim_matches('\'').to_string())
                .filter(|t| !t.is_empty())
                .collect()
        })
        .collect()
}

fn join_tokens(flat: &[(usize, String)]) -> String {
    flat.iter()
        .map(|(_, t)| t.as_str())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Audio whose loudest 25 ms window stays below this level holds no speech.
const SILENCE_DBFS: f64 = -55.0;

/// RMS level of the loudest 25 ms window, in dB relative to full scale.
fn loudest_window_dbfs(pcm: &Samples) -> Result<f64, AlignError> {
    // The scan's windows hold whole 25 ms windows (`SCAN` is a multiple of 400).
    let mut peak = 0.0f64;
    pcm.scan(|block| {
        for w in block.chunks(400) {
            let energy = w
                .iter()
                .map(|&s| (f64::from(s) / 32767.0).powi(2))
                .sum::<f64>();
            peak = peak.max((energy / w.len() as f64).sqrt());
        }
    })?;
    Ok(20.0 * peak.max(1e-10).log10())
}

fn sample_i16(s: f32) -> i16 {
    (s.clamp(-1.0, 1.0) * 32767.0).round() as i16
}

fn to_i16(audio: &[f32]) -> Vec<i16> {
    audio.iter().copied().map(sample_i16).collect()
}

fn to_f32(pcm: &[i16]) -> Vec<f32> {
    pcm.iter().map(|&s| f32::from(s) / 32767.0).collect()
}

/// Pronunciations (model phone set: upper-case ARPABET without stress) for tokens PocketSphinx's
/// dictionary lacks.
fn oov_pronunciations(
    flat: &[(usize, String)],
    model: &ModelPaths,
) -> Result<Vec<(String, String)>, AlignError> {
    let probe = Sphinx::for_alignment(model, Beams::WIDE)?;
    let mut missing: Vec<&str> = flat
        .iter()
        .map(|(_, t)| t.as_str())
        .filter(|t| !probe.knows(t))
        .collect();
    missing.sort_unstable();
    missing.dedup();
    if missing.is_empty() {
        return Ok(Vec::new());
    }
    let dict = phonetics::dictionary().map_err(|e| AlignError::Pronunciation {
        word: missing[0].to_string(),
        detail: e.to_string(),
    })?;
    let espeak = phonetics::EspeakNg::default();
    let g2p = G2p::new(dict, &espeak, "en");
    missing
        .into_iter()
        .map(|w| {
            let p = g2p
                .pronounce_token(w, None)
                .map_err(|e| AlignError::Pronunciation {
                    word: w.to_string(),
                    detail: e.to_string(),
                })?;
            let phones: Vec<String> = p
                .phones
                .iter()
                .map(|ph| {
                    ph.trim_end_matches(|c: char| c.is_ascii_digit())
                        .to_uppercase()
                })
                .collect();
            Ok((w.to_string(), phones.join(" ")))
        })
        .collect()
}

fn add_words(s: &mut Sphinx, additions: &[(String, String)]) -> Result<(), AlignError> {
    for (w, p) in additions {
        s.add_word(w, p)?;
    }
    Ok(())
}

fn is_filler(name: &str) -> bool {
    name.starts_with('<') || name.starts_with('[') || name == "(NULL)" || name.is_empty()
}

/// The non-silence word segments of an alignment, in order.
fn word_segments(segs: &[RawSegment]) -> Vec<RawSegment> {
    segs.iter()
        .filter(|s| !is_filler(&s.name))
        .cloned()
        .collect()
}

/// Cut at gaps between consecutive words (silence found by pass 1) so that each piece is
/// about [`PIECE_TARGET_S`] long.
fn cut_pieces(words: &[RawSegment], first_sample: usize, end_sample: usize) -> Vec<Piece> {
    let sample_of = |frame: i32| ((frame.max(0) as f64 / FRAME_RATE) * 16_000.0) as usize;
    let mut pieces = Vec::new();
    let mut start_tok = 0;
    let mut start_sample = first_sample;
    for i in 1..words.len() {
        let gap_start = words[i - 1].start + words[i - 1].frames;
        let gap_end = words[i].start;
        let piece_len = (gap_start - words[start_tok].start) as f64 / FRAME_RATE;
        if gap_end > gap_start && piece_len >= PIECE_TARGET_S {
            let cut = sample_of((gap_start + gap_end) / 2);
            pieces.push(Piece {
                tokens: start_tok..i,
                samples: start_sample..cut,
            });
            start_tok = i;
            start_sample = cut;
        }
    }
    pieces.push(Piece {
        tokens: start_tok..words.len(),
        samples: start_sample..end_sample,
    });
    pieces
}

/// Align one piece with default beams; on failure retry with wider and the widest beams,
/// then as two halves.
fn align_piece(
    piece: &Piece,
    flat: &[(usize, String)],
    pcm: &Samples,
    additions: &[(String, String)],
    model: &ModelPaths,
    depth: usize,
    reports: &Reports,
) -> Result<Vec<TimedToken>, AlignError> {
    let report = |beam: &'static str, result: &'static str| {
        let words = match (
            flat.get(piece.tokens.start),
            piece.tokens.end.checked_sub(1),
        ) {
            (Some(first), Some(last)) if !piece.tokens.is_empty() => {
                [first.0, flat.get(last).map_or(first.0, |l| l.0) + 1]
            }
            _ => [0, 0],
        };
        if let Ok(mut r) = reports.lock() {
            r.push(PieceReport {
                start: piece.samples.start as f64 / 16_000.0,
                end: piece.samples.end as f64 / 16_000.0,
                words,
                beam,
                result,
            });
        }
    };
    let lo = piece
        .samples
        .start
        .saturating_sub((PIECE_MARGIN_S * 16_000.0) as usize);
    let hi = (piece.samples.end + (PIECE_MARGIN_S * 16_000.0) as usize).min(pcm.len());
    let text = join_tokens(&flat[piece.tokens.clone()]);
    let audio = pcm.window(lo..hi)?;
    for (beams, beam) in [
        (Beams::DEFAULT, "default"),
        (Beams::WIDE, "wide"),
        (Beams::WIDEST, "widest"),
    ] {
        let mut s = Sphinx::for_alignment(model, beams)?;
        add_words(&mut s, additions)?;
        match s.align(&text, &audio) {
            Ok(segs) => {
                let words = word_segments(&segs);
                if words.len() == piece.tokens.len() {
                    let offset = (lo as f64 / 16_000.0 * FRAME_RATE).round() as i32;
                    // Margins overlap the neighbours; times stay inside this piece's cut.
                    let frame_of =
                        |sample: usize| (sample as f64 / 16_000.0 * FRAME_RATE).round() as i32;
                    let bounds = (frame_of(piece.samples.start), frame_of(piece.samples.end));
                    report(beam, "aligned");
                    return Ok(piece
                        .tokens
                        .clone()
                        .zip(words)
                        .map(|(token, seg)| TimedToken {
                            token,
                            segment: result::clipped(result::shifted(seg, offset), bounds),
                        })
                        .collect());
                }
            }
            Err(AlignError::SearchFailed) => {}
            Err(e) => return Err(e),
        }
    }
    if depth < 2 && piece.tokens.len() >= 2 && piece.samples.len() > 16_000 {
        report("widest", "split");
        let (a, b) = piece.halves(pcm)?;
        let mut out = align_piece(&a, flat, pcm, additions, model, depth + 1, reports)?;
        out.extend(align_piece(
            &b,
            flat,
            pcm,
            additions,
            model,
            depth + 1,
            reports,
        )?);
        return Ok(out);
    }
    // Unaligned: these tokens get no times from the aligner (the fallback places them).
    report("widest", "failed");
    Ok(Vec::new())
}

/// An alignment of a media file's speech, with how fast it ran.
#[derive(Debug, Clone)]
pub struct FileAlignment {
    pub alignment: Alignment,
    /// How each piece of pass 2 went.
    pub pieces: Vec<PieceReport>,
    pub audio_s: f64,
    pub elapsed_s: f64,
}

impl FileAlignment {
    /// Seconds of audio aligned per second of processing.
    pub fn speed_x_realtime(&self) -> f64 {
        self.audio_s / self.elapsed_s.max(1e-9)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AlignFileError {
    #[error(transparent)]
    Media(#[from] crate::engine::media::MediaError),
    #[error("{}: contains no audio stream to align", path.display())]
    NoAudio { path: PathBuf },
    #[error("{}: {source}", path.display())]
    Align { path: PathBuf, source: AlignError },
}

/// The speech of `media` as 16 kHz mono 16-bit samples, decoded chunk by chunk into a
/// temporary file ([`samples::Spilled`]): the recording is never held in memory (an hour
/// would be 115 MB of samples), only the windows being aligned.
fn speech_of(media: &std::path::Path) -> Result<samples::Spilled, AlignFileError> {
    let mut reader = crate::engine::media::AudioReader::open(media, Some(16_000), Some(1))?
        .ok_or_else(|| AlignFileError::NoAudio {
            path: media.to_path_buf(),
        })?;
    let spill_error = |e: std::io::Error| AlignFileError::Align {
        path: media.to_path_buf(),
        source: AlignError::Internal(format!(
            "writing the decoded speech to a temporary file: {e}"
        )),
    };
    let mut out = samples::Spilled::writer().map_err(spill_error)?;
    while let Some(chunk) = reader.next_chunk()? {
        out.push(chunk.data.iter().copied().map(sample_i16))
            .map_err(spill_error)?;
    }
    out.finish().map_err(spill_error)
}

/// Decode the speech of `media` at 16 kHz mono and align `words` to it.
pub fn align_file(
    media: &std::path::Path,
    words: &[Word],
    ctx: &JobContext,
) -> Result<FileAlignment, AlignFileError> {
    let started = std::time::Instant::now();
    trace("decoding audio");
    let pcm = Samples::Spilled(speech_of(media)?);
    trace("audio decoded");
    let wrap = |source| AlignFileError::Align {
        path: media.to_path_buf(),
        source,
    };
    let model = ModelPaths::locate().map_err(wrap)?;
    let (alignment, pieces) = align_samples(words, &pcm, &model, ctx).map_err(wrap)?;
    Ok(FileAlignment {
        alignment,
        pieces,
        audio_s: pcm.seconds(),
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}
