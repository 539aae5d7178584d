//! Edited regions: every seam of the layout, widened to its sentences (or a number of words,
//! [`Background`]; in a sentence of more than 40 words — an unpunctuated draft — to 8 words
//! on each side), merged when regions touch; each region's background is the original
//! stretch between its untouched neighbours. The stretches between regions are copies.
//!
//! Must not compute frames or audio.

use std::ops::Range;

use super::layout::{Env, Layout, Origin, SpanKind};
use super::Background;
use crate::timeline::plan::RegionKind;
use crate::timeline::Word;

/// A region in output samples (source rate).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Reg {
    pub kind: RegionKind,
    pub words: Range<usize>,
    pub out: Range<u64>,
    /// Background source samples shown over `out` (nearest-neighbour retimed).
    pub src: Range<u64>,
    pub continuous: bool,
}

/// Whether target boundary `b` (before target word `b`) joins adjacent source.
fn continuous(lay: &Layout, b: usize) -> bool {
    let n = lay.cuts.len() - 1;
    let t = lay.origin.len();
    let prev = if b == 0 {
        Some(None)
    } else {
        match lay.origin[b - 1] {
            Origin::Source(i) => Some(Some(i)),
            Origin::New => None,
        }
    };
    let next = if b == t {
        Some(n)
    } else {
        match lay.origin[b] {
            Origin::Source(i) => Some(i),
            Origin::New => None,
        }
    };
    match (prev, next) {
        (Some(None), Some(j)) => j == 0,
        (Some(Some(i)), Some(j)) => i + 1 == j,
        _ => false,
    }
}

/// A "sentence" longer than this many words is no background: a draft transcript from the
/// recognizer has no punctuation, so the whole recording is one sentence, and every edit
/// would re-render all of it.
const LONG_SENTENCE_WORDS: usize = 40;
/// In such a sentence, the background of word `j` is this many words on each side of it.
const LONG_SENTENCE_CONTEXT: usize = 8;

/// The background of word `j` in `sentence` (which contains it): the sentence, or, when it
/// is longer than [`LONG_SENTENCE_WORDS`], the [`LONG_SENTENCE_CONTEXT`] words on either
/// side of `j` within it.
fn background_of(sentence: Range<usize>, j: usize) -> Range<usize> {
    if sentence.len() <= LONG_SENTENCE_WORDS {
        return sentence;
    }
    let lo = j.saturating_sub(LONG_SENTENCE_CONTEXT).max(sentence.start);
    let hi = (j + 1 + LONG_SENTENCE_CONTEXT).min(sentence.end);
    lo..hi
}

/// All regions, in output order, partitioning `0..lay.total`.
pub(super) fn regions(env: &Env<'_>, lay: &Layout, edited: &[Word]) -> Vec<Reg> {
    let t = lay.origin.len();
    let sentences = crate::transcript::sentences(edited);
    let sentence_of = |j: usize| -> Range<usize> {
        if edited.len() == t {
            if let Some(r) = sentences.iter().find(|r| r.contains(&j)) {
                return background_of(r.clone(), j);
            }
        }
        j..j + 1
    };
    let widen = |b: usize| -> Range<usize> {
        match env.options.background {
            Background::Sentence => {
                let lo = if b == 0 { 0 } else { sentence_of(b - 1).start };
                let hi = if b == t { t } else { sentence_of(b).end };
                lo..hi
            }
            Background::Words(k) => b.saturating_sub(1 + k)..(b + 1 + k).min(t),
        }
    };
    let mut parts: Vec<Range<usize>> = Vec::new();
    for b in 0..=t {
        if !continuous(lay, b) {
            parts.push(widen(b));
        }
    }
    // New words are inside the regions of their seams, and so is everything between them.
    let mut j = 0;
    while j < t {
        if lay.origin[j] == Origin::New {
            let k = (j..t).find(|&k| lay.origin[k] != Origin::New).unwrap_or(t);
            parts.push(j..k);
            j = k;
        } else {
            j += 1;
        }
    }
    parts.sort_by_key(|r| (r.start, r.end));
    let mut merged: Vec<Range<usize>> = Vec::new();
    for p in parts {
        match merged.last_mut() {
            Some(m) if p.start <= m.end => m.end = m.end.max(p.end),
            _ => merged.push(p),
        }
    }
    let mut out = Vec::new();
    let mut at = 0u64;
    for words in merged {
        let o0 = if words.start == 0 {
            0
        } else {
            lay.word_out[words.start].start
        };
        let o1 = if words.end == t {
            lay.total
        } else {
            lay.word_out[words.end - 1].end
        };
        if o0 > at {
            out.push(copy_region(lay, at..o0, words.start..words.start));
        }
        let kind = if lay.origin[words.clone()].contains(&Origin::New) {
            RegionKind::Synthesized
        } else {
            RegionKind::Retimed
        };
        let (src, continuous) = background(lay, &words, o1 - o0);
        out.push(Reg {
            kind,
            words,
            out: o0..o1,
            src,
            continuous,
        });
        at = o1;
    }
    if at < lay.total || out.is_empty() {
        out.push(copy_region(lay, at..lay.total, t..t));
    }
    out
}

/// A copy stretch: its source is where the output maps to.
fn copy_region(lay: &Layout, out: Range<u64>, words: Range<usize>) -> Reg {
    let src = |p: u64| {
        lay.spans
            .iter()
            .find(|s| p >= s.out_start && p <= s.out_end())
            .map_or(p, |s| match s.kind {
                SpanKind::Source { src_start } => src_start + (p - s.out_start),
                SpanKind::Voice { .. } => p,
            })
    };
    Reg {
        kind: RegionKind::Copy,
        words,
        src: src(out.start)..src(out.end),
        out,
        continuous: true,
    }
}

/// The source stretch between the region's untouched neighbours, or, when a move leaves it
/// empty, the stretch of the right length that starts at the left neighbour.
fn background(lay: &Layout, words: &Range<usize>, len: u64) -> (Range<u64>, bool) {
    let t = lay.origin.len();
    let src0 = match words.start {
        0 => 0,
        j => match lay.origin[j] {
            Origin::Source(i) => lay.cuts[i],
            Origin::New => 0,
        },
    };
    let src1 = if words.end == t {
        lay.source_len
    } else {
        match lay.origin[words.end - 1] {
            Origin::Source(i) => lay.cuts[i + 1],
            Origin::New => lay.source_len,
        }
    };
    if src1 > src0 {
        return (src0..src1, true);
    }
    let end = (src0 + len).min(lay.source_len);
    let start = end.saturating_sub(len);
    (start..end, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sentence_is_the_background_unless_it_is_very_long() {
        assert_eq!(background_of(10..30, 12), 10..30);
        assert_eq!(
            background_of(0..LONG_SENTENCE_WORDS, 0),
            0..LONG_SENTENCE_WORDS
        );
        // An unpunctuated draft of 300 words: 8 words either side, inside the sentence.
        assert_eq!(background_of(0..300, 100), 92..109);
        assert_eq!(background_of(0..300, 3), 0..12);
        assert_eq!(background_of(5..300, 298), 290..300);
    }
}
