//! Transcript diff: original words vs edited words → a [`Transaction`] whose natural reading
//! ([`Transaction::ops`]) is a short list of Keep / Delete / Move / Insert.
//!
//! Words are compared by [`match_key`] (case and punctuation ignored). The algorithm is
//! greedy string tiling: after the common prefix and suffix, the longest common runs of
//! words are matched first, each word at most once; matched runs in order are kept, matched
//! runs out of order are moves, unmatched original words are deleted and unmatched edited
//! words inserted. So a run of original words that reappears elsewhere is one Move, not a
//! Delete plus an Insert. A single-word match out of order only counts as a move when its
//! neighbours on both sides are matched too (a word picked up and dropped between matched
//! words); a lone common word inside rewritten text ("the") stays part of the rewrite.
//!
//! Copied words keep the original's display text and timing; callers that want the edited
//! punctuation copy `text` from the edited words by target index. No I/O.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use crate::timeline::Word;

use super::edit::{Piece, Transaction};
use super::normalize::match_key;

/// A matched run: original `a..a+len` equals edited `b..b+len`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Block {
    a: usize,
    b: usize,
    len: usize,
}

/// The edit that turns `original` into `edited`.
pub fn diff(original: &[Word], edited: &[Word]) -> Transaction {
    let ka: Vec<String> = original.iter().map(|w| match_key(&w.text)).collect();
    let kb: Vec<String> = edited.iter().map(|w| match_key(&w.text)).collect();
    let blocks = natural_blocks(&ka, &kb);
    let mut pieces = Vec::new();
    let mut j = 0;
    for blk in blocks {
        if j < blk.b {
            pieces.push(Piece::New {
                words: edited[j..blk.b].to_vec(),
            });
        }
        pieces.push(Piece::Source {
            start: blk.a,
            end: blk.a + blk.len,
        });
        j = blk.b + blk.len;
    }
    if j < edited.len() {
        pieces.push(Piece::New {
            words: edited[j..].to_vec(),
        });
    }
    // Blocks never reuse an original word, so this cannot fail; fall back to "replace all"
    // rather than panic if it ever did.
    Transaction::from_pieces(original.len(), pieces).unwrap_or_else(|_| {
        let whole = vec![Piece::New {
            words: edited.to_vec(),
        }];
        Transaction::from_pieces(original.len(), whole)
            .unwrap_or_else(|_| Transaction::identity(original.len()))
    })
}

/// Matched blocks in edited order, after tiling and the single-word move filter.
fn natural_blocks(a: &[String], b: &[String]) -> Vec<Block> {
    let prefix = a.iter().zip(b).take_while(|(x, y)| x == y).count();
    let suffix = a[prefix..]
        .iter()
        .rev()
        .zip(b[prefix..].iter().rev())
        .take_while(|(x, y)| x == y)
        .count();
    let (ma, mb) = (&a[prefix..a.len() - suffix], &b[prefix..b.len() - suffix]);
    let mut blocks: Vec<Block> = Vec::new();
    if prefix > 0 {
        blocks.push(Block {
            a: 0,
            b: 0,
            len: prefix,
        });
    }
    blocks.extend(tile(ma, mb).into_iter().map(|t| Block {
        a: t.a + prefix,
        b: t.b + prefix,
        len: t.len,
    }));
    if suffix > 0 {
        blocks.push(Block {
            a: a.len() - suffix,
            b: b.len() - suffix,
            len: suffix,
        });
    }
    blocks.sort_unstable_by_key(|blk| blk.b);
    filter_lone_moves(blocks, a.len(), b.len())
}

/// Minimum run lengths of the tiling passes: long anchors first, so frequent short words
/// are only matched among what is left.
const PASSES: [usize; 5] = [16, 8, 4, 2, 1];

/// In a pass, an n-gram occurring this often (occurrences in original × in edited) is not
/// used as a seed; this bounds the work on large rewrites. Runs it would have seeded are
/// still found from rarer seeds or in the prefix/suffix; the result stays exact, at worst
/// less minimal.
const MAX_PAIRS_PER_SEED: usize = 4096;

/// Greedy string tiling: repeatedly take the longest run common to the unmatched parts.
fn tile(a: &[String], b: &[String]) -> Vec<Block> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    // Intern words so comparisons and n-gram hashing are on integers.
    let mut ids: HashMap<&str, u32> = HashMap::new();
    let mut ia = Vec::with_capacity(a.len());
    let mut ib = Vec::with_capacity(b.len());
    for (words, out) in [(a, &mut ia), (b, &mut ib)] {
        for w in words {
            let next = ids.len() as u32;
            out.push(*ids.entry(w.as_str()).or_insert(next));
        }
    }
    let mut free_a = vec![true; a.len()];
    let mut free_b = vec![true; b.len()];
    let mut out = Vec::new();
    for k in PASSES {
        tile_pass(&ia, &ib, k, &mut free_a, &mut free_b, &mut out);
    }
    out
}

fn tile_pass(
    a: &[u32],
    b: &[u32],
    k: usize,
    free_a: &mut [bool],
    free_b: &mut [bool],
    out: &mut Vec<Block>,
) {
    let free_run =
        |free: &[bool], i: usize| i + k <= free.len() && free[i..i + k].iter().all(|&f| f);
    let mut seeds: HashMap<&[u32], Vec<usize>> = HashMap::new();
    for i in 0..a.len() {
        if free_run(free_a, i) {
            seeds.entry(&a[i..i + k]).or_default().push(i);
        }
    }
    let mut in_b: HashMap<&[u32], usize> = HashMap::new();
    for j in 0..b.len() {
        if free_run(free_b, j) && seeds.contains_key(&b[j..j + k]) {
            *in_b.entry(&b[j..j + k]).or_default() += 1;
        }
    }
    // Max-heap on length; ties go to runs nearer the diagonal, then earlier in `b`.
    let key = |blk: Block| {
        let offset = (blk.a as i64 - blk.b as i64).unsigned_abs();
        (blk.len, Reverse(offset), Reverse(blk.b), Reverse(blk.a))
    };
    let both_free = |fa: &[bool], fb: &[bool], i: usize, j: usize| fa[i] && fb[j];
    let mut heap = BinaryHeap::new();
    for j in 0..b.len() {
        if !free_run(free_b, j) {
            continue;
        }
        let gram = &b[j..j + k];
        let Some(starts) = seeds.get(gram) else {
            continue;
        };
        if starts.len() * in_b.get(gram).copied().unwrap_or(0) > MAX_PAIRS_PER_SEED {
            continue;
        }
        for &i in starts {
            let extends_left =
                i > 0 && j > 0 && both_free(free_a, free_b, i - 1, j - 1) && a[i - 1] == b[j - 1];
            if extends_left {
                continue; // not the start of a maximal run
            }
            let mut len = 0;
            while i + len < a.len()
                && j + len < b.len()
                && both_free(free_a, free_b, i + len, j + len)
                && a[i + len] == b[j + len]
            {
                len += 1;
            }
            let blk = Block { a: i, b: j, len };
            heap.push((key(blk), blk.a, blk.b));
        }
    }
    while let Some(((len, ..), i, j)) = heap.pop() {
        if (0..len).all(|d| both_free(free_a, free_b, i + d, j + d)) {
            (0..len).for_each(|d| {
                free_a[i + d] = false;
                free_b[j + d] = false;
            });
            out.push(Block { a: i, b: j, len });
            continue;
        }
        // Re-queue the still-free stretches of at least `k` words; shorter ones are left to
        // later passes.
        let mut d = 0;
        while d < len {
            if both_free(free_a, free_b, i + d, j + d) {
                let start = d;
                while d < len && both_free(free_a, free_b, i + d, j + d) {
                    d += 1;
                }
                if d - start >= k {
                    let blk = Block {
                        a: i + start,
                        b: j + start,
                        len: d - start,
                    };
                    heap.push((key(blk), blk.a, blk.b));
                }
            } else {
                d += 1;
            }
        }
    }
}

/// Which blocks (in edited order) keep their relative order: the longest-by-words chain of
/// increasing original positions, ties towards more blocks.
fn in_order(blocks: &[Block]) -> Vec<bool> {
    let n = blocks.len();
    let mut best = vec![(0usize, 0usize); n];
    let mut prev = vec![usize::MAX; n];
    for i in 0..n {
        best[i] = (blocks[i].len, 1);
        for j in 0..i {
            let cand = (best[j].0 + blocks[i].len, best[j].1 + 1);
            if blocks[j].a < blocks[i].a && cand > best[i] {
                best[i] = cand;
                prev[i] = j;
            }
        }
    }
    let mut kept = vec![false; n];
    let mut cur = (0..n).max_by_key(|&i| (best[i], Reverse(i)));
    while let Some(i) = cur {
        kept[i] = true;
        cur = (prev[i] != usize::MAX).then_some(prev[i]);
    }
    kept
}

/// Drops single-word out-of-order matches whose neighbours are not matched (they become part
/// of a Delete and an Insert).
fn filter_lone_moves(blocks: Vec<Block>, len_a: usize, len_b: usize) -> Vec<Block> {
    let kept = in_order(&blocks);
    let mut covered_a = vec![false; len_a];
    let mut covered_b = vec![false; len_b];
    for blk in &blocks {
        (blk.a..blk.a + blk.len).for_each(|i| covered_a[i] = true);
        (blk.b..blk.b + blk.len).for_each(|j| covered_b[j] = true);
    }
    let anchored = |covered: &[bool], i: usize| {
        let left = i == 0 || covered[i - 1];
        let right = i + 1 >= covered.len() || covered[i + 1];
        left && right
    };
    blocks
        .into_iter()
        .zip(kept)
        .filter(|(blk, kept)| {
            *kept || blk.len > 1 || (anchored(&covered_a, blk.a) && anchored(&covered_b, blk.b))
        })
        .map(|(blk, _)| blk)
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::transcript::edit::EditOp;
    use crate::transcript::normalize::words_from_text;

    fn ops(a: &str, b: &str) -> Vec<EditOp> {
        let (wa, wb) = (words_from_text(a), words_from_text(b));
        let t = diff(&wa, &wb);
        let got: Vec<String> = t
            .apply(&wa)
            .unwrap()
            .iter()
            .map(|w| match_key(&w.text))
            .collect();
        let want: Vec<String> = wb.iter().map(|w| match_key(&w.text)).collect();
        assert_eq!(got, want, "apply(diff) must give the edited text");
        t.ops()
    }

    fn count(ops: &[EditOp]) -> (usize, usize, usize, usize) {
        let mut c = (0, 0, 0, 0);
        for op in ops {
            match op {
                EditOp::Keep { .. } => c.0 += 1,
                EditOp::Delete { .. } => c.1 += 1,
                EditOp::Move { .. } => c.2 += 1,
                EditOp::Insert { .. } => c.3 += 1,
            }
        }
        c
    }

    #[test]
    fn paper_example_delete_is_one_delete() {
        let o = ops("hello wonderful world", "hello world");
        assert_eq!(
            o,
            vec![
                EditOp::Keep { from: 0..1, to: 0 },
                EditOp::Delete { from: 1..2, at: 1 },
                EditOp::Keep { from: 2..3, to: 1 },
            ]
        );
    }

    #[test]
    fn paper_example_insert_is_one_insert() {
        let o = ops("hello wonderful world", "hello big wonderful world");
        assert_eq!(count(&o), (2, 0, 0, 1));
        assert!(matches!(&o[1], EditOp::Insert { at: 1, words } if words.len() == 1));
    }

    #[test]
    fn swapping_two_phrases_is_one_move() {
        let o = ops(
            "the quick brown fox jumps over the lazy dog",
            "jumps over the lazy dog the quick brown fox",
        );
        assert_eq!(count(&o), (1, 0, 1, 0), "{o:?}");
        let o = ops("I went home. Then I slept.", "Then I slept. I went home.");
        assert_eq!(count(&o), (1, 0, 1, 0), "{o:?}");
        let o = ops("hello world", "world hello");
        assert_eq!(count(&o), (1, 0, 1, 0), "{o:?}");
    }

    #[test]
    fn punctuation_and_case_do_not_count_as_edits() {
        let o = ops("Hello, world.", "hello world!");
        assert_eq!(o, vec![EditOp::Keep { from: 0..2, to: 0 }]);
    }

    #[test]
    fn a_lone_common_word_in_a_rewrite_is_not_a_move() {
        let o = ops(
            "we saw the film and went home",
            "and went home after a really long day at the office",
        );
        assert!(
            !o.iter()
                .any(|op| matches!(op, EditOp::Move { from, .. } if from.len() == 1)),
            "{o:?}"
        );
    }

    #[test]
    fn replacing_everything_is_delete_plus_insert() {
        let o = ops("one two three", "four five");
        assert_eq!(count(&o), (0, 1, 0, 1), "{o:?}");
        assert_eq!(count(&ops("", "a b")), (0, 0, 0, 1));
        assert_eq!(count(&ops("a b", "")), (0, 1, 0, 0));
    }
}
