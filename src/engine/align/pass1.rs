//! Pass 1 over a long recording in bounded memory. PocketSphinx's alignment search keeps
//! state for every frame of what it aligns (8.1 GB over 9.5 minutes), so a recording longer
//! than [`WHOLE_S`] is aligned in overlapping chunks of [`CHUNK_S`]: each chunk gets the
//! transcript's tokens from the last anchor on, fewer than its voiced seconds hold at the
//! recording's mean rate ([`TOKEN_SHARE`]; surplus words squeezed into a chunk's end make the
//! search fail, while speech without words is absorbed by the final silence). The chunk's
//! last [`LOOSE_TOKENS`] words and words ending in its last [`TAIL_S`] are not kept; the last
//! kept word followed by a pause is the anchor where the next chunk starts, in that pause.
//!
//! A chunk that fails at both beams stops the walk: the caller cuts the rest of the
//! recording into pieces by voiced time and pass 2's retry ladder aligns them.

use super::result::shifted;
use super::samples::Samples;
use super::sphinx::{Beams, RawSegment, Sphinx, FRAME_RATE};
use super::{add_words, join_tokens, word_segments, AlignError, ModelPaths, PASS1_DS};

/// Recordings up to this long are aligned in one pass-1 search (as every clip is).
pub const WHOLE_S: f64 = 90.0;
/// Audio per chunk of a longer recording.
pub const CHUNK_S: f64 = 30.0;
/// Words ending in a chunk's last seconds are left to the next chunk.
pub const TAIL_S: f64 = 6.0;
/// Share of its estimated tokens a chunk is given.
const TOKEN_SHARE: f64 = 0.85;
/// A chunk's last words, which may be stretched over speech they do not own.
const LOOSE_TOKENS: usize = 8;

/// Where the walk got to: tokens `0..tokens` are placed (handed to `on_batch`), the rest of
/// the recording starts at `sample`.
pub(super) struct Walk {
    pub tokens: usize,
    pub sample: usize,
}

/// Seconds of voice in each 10 ms frame's prefix (frames louder than the room by 10 dB).
pub(super) fn voiced_prefix(pcm: &Samples) -> Result<Vec<f64>, AlignError> {
    // The scan's windows hold whole 10 ms frames (`SCAN` is a multiple of 160).
    let mut levels: Vec<f64> = Vec::with_capacity(pcm.len() / 160 + 1);
    pcm.scan(|block| {
        levels.extend(block.chunks(160).map(|c| {
            let ms = c.iter().map(|&s| (s as f64).powi(2)).sum::<f64>() / c.len() as f64;
            10.0 * ms.max(1.0).log10()
        }))
    })?;
    let mut sorted = levels.clone();
    sorted.sort_by(f64::total_cmp);
    let room = sorted.get(sorted.len() / 10).copied().unwrap_or(0.0);
    let mut prefix = Vec::with_capacity(levels.len() + 1);
    prefix.push(0.0);
    let mut acc = 0.0;
    for l in levels {
        if l > room + 10.0 {
            acc += 0.01;
        }
        prefix.push(acc);
    }
    Ok(prefix)
}

/// Voiced seconds between samples `a` and `b`.
pub(super) fn voiced_between(prefix: &[f64], a: usize, b: usize) -> f64 {
    let f = |s: usize| prefix[(s / 160).min(prefix.len() - 1)];
    (f(b) - f(a)).max(0.0)
}

/// Receives a final run of words: (segments, first token, first sample, end sample).
pub(super) type OnBatch<'a> = &'a mut dyn FnMut(&[RawSegment], usize, usize, usize);

/// Walk the recording chunk by chunk; `on_batch(segments, first_token, first_sample,
/// end_sample)` receives each run of words that is final (up to an anchor), as soon as it is.
pub(super) fn walk(
    flat: &[(usize, String)],
    pcm: &Samples,
    prefix: &[f64],
    additions: &[(String, String)],
    model: &ModelPaths,
    cancelled: &dyn Fn() -> bool,
    on_batch: OnBatch,
) -> Result<Walk, AlignError> {
    let n = flat.len();
    let total = pcm.len();
    let mut walk = Walk {
        tokens: 0,
        sample: 0,
    };
    let chunk = (CHUNK_S * 16_000.0) as usize;
    let whole = (WHOLE_S * 16_000.0) as usize;
    while walk.tokens < n {
        if cancelled() {
            return Err(AlignError::Cancelled(crate::engine::job::Cancelled));
        }
        let start = walk.sample;
        let last = total - start <= whole;
        let end = if last { total } else { start + chunk };
        let tok_end = if last {
            n
        } else {
            let rate = (n - walk.tokens) as f64 / voiced_between(prefix, start, total).max(1.0);
            let est = rate * voiced_between(prefix, start, end);
            (walk.tokens + ((est * TOKEN_SHARE) as usize).max(LOOSE_TOKENS + 2)).min(n)
        };
        let tokens = walk.tokens..tok_end;
        let Some(words) = align_chunk(
            &join_tokens(&flat[tokens.clone()]),
            &pcm.window(start..end)?,
            additions,
            model,
        )?
        else {
            super::trace(&format!(
                "pass 1 chunk at sample {start} failed ({} tokens)",
                tokens.len()
            ));
            return Ok(walk);
        };
        if words.len() != tokens.len() {
            super::trace(&format!(
                "pass 1 chunk at sample {start}: {} words for {} tokens",
                words.len(),
                tokens.len()
            ));
            return Ok(walk);
        }
        let offset = (start as f64 / 16_000.0 * FRAME_RATE).round() as i32;
        let words: Vec<RawSegment> = words.into_iter().map(|w| shifted(w, offset)).collect();
        if last {
            on_batch(&words, walk.tokens, start, total);
            walk.tokens = n;
            walk.sample = total;
            break;
        }
        let keep_before = ((end as f64 / 16_000.0 - TAIL_S) * FRAME_RATE) as i32;
        let anchor = (0..words.len().saturating_sub(LOOSE_TOKENS + 1))
            .rev()
            .find(|&i| {
                let w_end = words[i].start + words[i].frames;
                w_end <= keep_before && words[i + 1].start > w_end
            });
        let Some(i) = anchor else {
            super::trace(&format!("pass 1 chunk at sample {start}: no anchor"));
            return Ok(walk);
        };
        let gap = (words[i].start + words[i].frames + words[i + 1].start) / 2;
        let next_sample = (gap as f64 / FRAME_RATE * 16_000.0) as usize;
        if next_sample <= start {
            return Ok(walk);
        }
        on_batch(&words[..=i], walk.tokens, start, next_sample);
        walk.tokens += i + 1;
        walk.sample = next_sample;
    }
    Ok(walk)
}

/// Coarse alignment of `text` to `pcm` at default then wide beams; `None` when both fail.
fn align_chunk(
    text: &str,
    pcm: &[i16],
    additions: &[(String, String)],
    model: &ModelPaths,
) -> Result<Option<Vec<RawSegment>>, AlignError> {
    for beams in [Beams::DEFAULT, Beams::WIDE] {
        let mut s = Sphinx::for_coarse_alignment(model, beams, PASS1_DS)?;
        add_words(&mut s, additions)?;
        match s.align(text, pcm) {
            Ok(segs) => return Ok(Some(word_segments(&segs))),
            Err(AlignError::SearchFailed) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voiced_time_counts_only_sound_above_the_room() {
        let mut pcm = vec![10i16; 16_000 * 4];
        for (i, s) in pcm.iter_mut().enumerate().skip(16_000).take(16_000) {
            *s = ((i as f32 * 0.07).sin() * 8000.0) as i16;
        }
        let p = voiced_prefix(&Samples::Memory(&pcm)).unwrap();
        let v = voiced_between(&p, 0, pcm.len());
        assert!((v - 1.0).abs() < 0.02, "{v}");
        assert!(voiced_between(&p, 32_000, 64_000) < 0.02);
    }
}
