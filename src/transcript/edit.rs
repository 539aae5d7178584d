//! An edit of a transcript as a value: an invertible, composable [`Transaction`] (helix's
//! change-set idea, extended with moves), and its natural reading as [`EditOp`]s
//! (Keep / Delete / Move / Insert).
//!
//! A transaction maps a source word sequence (length `source_len`) to a target sequence as an
//! ordered list of pieces: `Source(range)` copies original words (with their timing, which is
//! what lets the video follow the text) and `New(words)` adds words that were not there. Each
//! source word is used at most once; unused source words are deleted. Pieces are kept in a
//! canonical form (no empty pieces, adjacent contiguous sources and adjacent new runs merged),
//! so two transactions that do the same thing are equal, and `compose` is associative as a
//! value, not only in effect.
//!
//! Which copied pieces are *kept* and which are *moved* is derived: the kept ones are the
//! longest (by words) subsequence of pieces whose source order agrees with the target order;
//! the others are moves. No I/O here.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::timeline::Word;

/// One piece of a transaction's target, in target order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Piece {
    /// Source words `start..end`, copied.
    Source { start: usize, end: usize },
    /// Words that are not in the source.
    New { words: Vec<Word> },
}

impl Piece {
    pub fn len(&self) -> usize {
        match self {
            Piece::Source { start, end } => end - start,
            Piece::New { words } => words.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The natural reading of a transaction. Ranges are half-open word indices; `from` is in
/// the source, `to`/`at` in the target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "lowercase")]
pub enum EditOp {
    /// Source words `from` stay, in order, at target index `to`.
    Keep { from: Range<usize>, to: usize },
    /// Source words `from` are removed; the gap is at target index `at`.
    Delete { from: Range<usize>, at: usize },
    /// Source words `from` reappear elsewhere, at target index `to`.
    Move { from: Range<usize>, to: usize },
    /// New words at target index `at`.
    Insert { at: usize, words: Vec<Word> },
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EditError {
    #[error("transaction expects {expected} source words, got {got}")]
    LengthMismatch { expected: usize, got: usize },
    #[error("piece {piece} uses source range {start}..{end}, outside 0..{len}")]
    OutOfBounds {
        piece: usize,
        start: usize,
        end: usize,
        len: usize,
    },
    #[error("source word {index} is used twice (a transaction may copy each word once)")]
    DuplicateSource { index: usize },
}

/// A transcript edit: source words → target words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transaction {
    source_len: usize,
    pieces: Vec<Piece>,
}

fn normalize(pieces: Vec<Piece>) -> Vec<Piece> {
    let mut out: Vec<Piece> = Vec::with_capacity(pieces.len());
    for piece in pieces.into_iter().filter(|p| !p.is_empty()) {
        match (out.last_mut(), piece) {
            (Some(Piece::Source { end, .. }), Piece::Source { start: s, end: e }) if *end == s => {
                *end = e;
            }
            (Some(Piece::New { words }), Piece::New { words: more }) => words.extend(more),
            (_, piece) => out.push(piece),
        }
    }
    out
}

impl Transaction {
    /// The transaction that changes nothing.
    pub fn identity(len: usize) -> Self {
        Self {
            source_len: len,
            pieces: normalize(vec![Piece::Source { start: 0, end: len }]),
        }
    }

    /// Builds a transaction, checking ranges and that no source word is used twice.
    pub fn from_pieces(source_len: usize, pieces: Vec<Piece>) -> Result<Self, EditError> {
        let mut used = vec![false; source_len];
        for (i, p) in pieces.iter().enumerate() {
            if let Piece::Source { start, end } = *p {
                if start > end || end > source_len {
                    return Err(EditError::OutOfBounds {
                        piece: i,
                        start,
                        end,
                        len: source_len,
                    });
                }
                for (index, slot) in used.iter_mut().enumerate().take(end).skip(start) {
                    if *slot {
                        return Err(EditError::DuplicateSource { index });
                    }
                    *slot = true;
                }
            }
        }
        Ok(Self {
            source_len,
            pieces: normalize(pieces),
        })
    }

    pub fn source_len(&self) -> usize {
        self.source_len
    }

    pub fn target_len(&self) -> usize {
        self.pieces.iter().map(Piece::len).sum()
    }

    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    pub fn is_identity(&self) -> bool {
        *self == Self::identity(self.source_len)
    }

    fn check_len(&self, got: usize) -> Result<(), EditError> {
        if got == self.source_len {
            Ok(())
        } else {
            Err(EditError::LengthMismatch {
                expected: self.source_len,
                got,
            })
        }
    }

    /// The target words: copied source words keep their timing and phones.
    pub fn apply(&self, source: &[Word]) -> Result<Vec<Word>, EditError> {
        self.check_len(source.len())?;
        let mut out = Vec::with_capacity(self.target_len());
        for p in &self.pieces {
            match p {
                Piece::Source { start, end } => out.extend_from_slice(&source[*start..*end]),
                Piece::New { words } => out.extend(words.iter().cloned()),
            }
        }
        Ok(out)
    }

    /// The transaction that undoes this one: it maps `self.apply(source)` back to `source`.
    pub fn invert(&self, source: &[Word]) -> Result<Transaction, EditError> {
        self.check_len(source.len())?;
        // (source start, source end, target start) of every copied piece.
        let mut copies = Vec::new();
        let mut at = 0;
        for p in &self.pieces {
            if let Piece::Source { start, end } = *p {
                copies.push((start, end, at));
            }
            at += p.len();
        }
        copies.sort_unstable();
        let mut pieces = Vec::new();
        let mut i = 0;
        for (start, end, target) in copies {
            if i < start {
                pieces.push(Piece::New {
                    words: source[i..start].to_vec(),
                });
            }
            pieces.push(Piece::Source {
                start: target,
                end: target + (end - start),
            });
            i = end;
        }
        if i < source.len() {
            pieces.push(Piece::New {
                words: source[i..].to_vec(),
            });
        }
        Transaction::from_pieces(self.target_len(), pieces)
    }

    /// `self` then `next`: applying the result equals applying `self`, then `next`.
    pub fn compose(&self, next: &Transaction) -> Result<Transaction, EditError> {
        next.check_len(self.target_len())?;
        // Target offset of each of self's pieces.
        let mut offsets = Vec::with_capacity(self.pieces.len());
        let mut at = 0;
        for p in &self.pieces {
            offsets.push(at);
            at += p.len();
        }
        let mut pieces = Vec::new();
        for p in &next.pieces {
            match p {
                Piece::New { words } => pieces.push(Piece::New {
                    words: words.clone(),
                }),
                Piece::Source { start, end } => {
                    let first = offsets.partition_point(|&o| o <= *start).saturating_sub(1);
                    for (k, mine) in self.pieces.iter().enumerate().skip(first) {
                        let lo = offsets[k];
                        let hi = lo + mine.len();
                        if lo >= *end {
                            break;
                        }
                        let (s, e) = ((*start).max(lo) - lo, (*end).min(hi) - lo);
                        if s >= e {
                            continue;
                        }
                        pieces.push(match mine {
                            Piece::Source { start: ms, .. } => Piece::Source {
                                start: ms + s,
                                end: ms + e,
                            },
                            Piece::New { words } => Piece::New {
                                words: words[s..e].to_vec(),
                            },
                        });
                    }
                }
            }
        }
        Transaction::from_pieces(self.source_len, pieces)
    }

    /// Indices of the copied pieces that count as kept (in order), the rest being moves.
    fn kept_pieces(&self) -> Vec<bool> {
        let copies: Vec<(usize, usize, usize)> = self
            .pieces
            .iter()
            .enumerate()
            .filter_map(|(k, p)| match *p {
                Piece::Source { start, end } => Some((k, start, end - start)),
                Piece::New { .. } => None,
            })
            .collect();
        // Maximum-weight subsequence with increasing source starts (O(n²), n = pieces);
        // weight = words kept, ties broken towards more kept pieces (fewer moves).
        let n = copies.len();
        let mut best = vec![(0usize, 0usize); n];
        let mut prev = vec![usize::MAX; n];
        for i in 0..n {
            best[i] = (copies[i].2, 1);
            for j in 0..i {
                let cand = (best[j].0 + copies[i].2, best[j].1 + 1);
                if copies[j].1 < copies[i].1 && cand > best[i] {
                    best[i] = cand;
                    prev[i] = j;
                }
            }
        }
        let mut kept = vec![false; self.pieces.len()];
        let mut cur = (0..n).max_by_key(|&i| (best[i], std::cmp::Reverse(i)));
        while let Some(i) = cur {
            kept[copies[i].0] = true;
            cur = (prev[i] != usize::MAX).then_some(prev[i]);
        }
        kept
    }

    /// The natural reading: keeps, deletes, moves and inserts in target order (a delete
    /// comes where its gap is, before the next kept run).
    pub fn ops(&self) -> Vec<EditOp> {
        let kept = self.kept_pieces();
        let mut used = vec![false; self.source_len];
        for p in &self.pieces {
            if let Piece::Source { start, end } = *p {
                used[start..end].iter_mut().for_each(|u| *u = true);
            }
        }
        let mut deleted: Vec<Range<usize>> = Vec::new();
        for (i, &u) in used.iter().enumerate() {
            if !u {
                match deleted.last_mut() {
                    Some(r) if r.end == i => r.end = i + 1,
                    _ => deleted.push(i..i + 1),
                }
            }
        }
        let mut deleted = deleted.into_iter().peekable();
        let mut ops = Vec::new();
        let mut at = 0;
        for (k, p) in self.pieces.iter().enumerate() {
            match p {
                Piece::Source { start, end } if kept[k] => {
                    while let Some(d) = deleted.next_if(|d| d.end <= *start) {
                        ops.push(EditOp::Delete { from: d, at });
                    }
                    ops.push(EditOp::Keep {
                        from: *start..*end,
                        to: at,
                    });
                }
                Piece::Source { start, end } => ops.push(EditOp::Move {
                    from: *start..*end,
                    to: at,
                }),
                Piece::New { words } => ops.push(EditOp::Insert {
                    at,
                    words: words.clone(),
                }),
            }
            at += p.len();
        }
        ops.extend(deleted.map(|d| EditOp::Delete { from: d, at }));
        ops
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn words(s: &str) -> Vec<Word> {
        s.split_whitespace().map(Word::untimed).collect()
    }

    fn text(ws: &[Word]) -> String {
        ws.iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    }

    #[test]
    fn apply_invert_compose_by_hand() {
        let a = words("a b c d e");
        // "d e" moved to the front, "b" deleted, "X" inserted.
        let t = Transaction::from_pieces(
            5,
            vec![
                Piece::Source { start: 3, end: 5 },
                Piece::Source { start: 0, end: 1 },
                Piece::New { words: words("X") },
                Piece::Source { start: 2, end: 3 },
            ],
        )
        .unwrap();
        let b = t.apply(&a).unwrap();
        assert_eq!(text(&b), "d e a X c");
        let inv = t.invert(&a).unwrap();
        assert_eq!(inv.apply(&b).unwrap(), a);
        let round = t.compose(&inv).unwrap();
        assert_eq!(round.apply(&a).unwrap(), a);
        // The deleted "b" comes back as a new word, so the round trip is not the identity
        // value; inverting twice is.
        assert!(!round.is_identity());
        assert_eq!(inv.invert(&b).unwrap(), t);
        assert_eq!(
            t.ops(),
            vec![
                EditOp::Move { from: 3..5, to: 0 },
                EditOp::Keep { from: 0..1, to: 2 },
                EditOp::Insert {
                    at: 3,
                    words: words("X")
                },
                EditOp::Delete { from: 1..2, at: 4 },
                EditOp::Keep { from: 2..3, to: 4 },
            ]
        );
    }

    #[test]
    fn construction_is_checked_and_canonical() {
        assert_eq!(
            Transaction::from_pieces(2, vec![Piece::Source { start: 1, end: 3 }]),
            Err(EditError::OutOfBounds {
                piece: 0,
                start: 1,
                end: 3,
                len: 2
            })
        );
        assert_eq!(
            Transaction::from_pieces(
                3,
                vec![
                    Piece::Source { start: 0, end: 2 },
                    Piece::Source { start: 1, end: 3 }
                ]
            ),
            Err(EditError::DuplicateSource { index: 1 })
        );
        let split = Transaction::from_pieces(
            3,
            vec![
                Piece::Source { start: 0, end: 1 },
                Piece::New { words: vec![] },
                Piece::Source { start: 1, end: 3 },
            ],
        )
        .unwrap();
        assert!(split.is_identity());
        assert_eq!(
            Transaction::identity(2).apply(&words("a")),
            Err(EditError::LengthMismatch {
                expected: 2,
                got: 1
            })
        );
        assert!(Transaction::identity(0).ops().is_empty());
    }
}
