//! Property tests for transcript diff and edit transactions: applying a diff yields the
//! edited text, inverting restores the original, composition is associative, and simple
//! edits read as a single operation. Test-only; no I/O.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;

use crate::timeline::Word;

use super::diff::diff;
use super::edit::{EditOp, Transaction};

fn words(v: &[String]) -> Vec<Word> {
    v.iter().map(Word::untimed).collect()
}

fn texts(ws: &[Word]) -> Vec<String> {
    ws.iter().map(|w| w.text.clone()).collect()
}

/// Short transcripts over a small vocabulary, so repeated words are common.
fn transcript() -> impl Strategy<Value = Vec<String>> {
    prop::collection::vec(
        prop::sample::select(vec!["a", "b", "c", "d", "the", "and", "e"]).prop_map(String::from),
        0..24,
    )
}

#[derive(Debug, Clone)]
enum Edit {
    Delete(usize, usize),
    Move(usize, usize, usize),
    Insert(usize, Vec<String>),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1..5usize).prop_map(|(p, n)| Edit::Delete(p, n)),
        (any::<usize>(), 1..6usize, any::<usize>()).prop_map(|(p, n, q)| Edit::Move(p, n, q)),
        (any::<usize>(), transcript()).prop_map(|(p, w)| Edit::Insert(p, w)),
    ]
}

fn apply_edit(mut v: Vec<String>, e: &Edit) -> Vec<String> {
    let len = v.len();
    match e {
        Edit::Delete(p, n) if len > 0 => {
            let p = p % len;
            v.drain(p..(p + n).min(len));
        }
        Edit::Move(p, n, q) if len > 0 => {
            let p = p % len;
            let run: Vec<String> = v.drain(p..(p + n).min(len)).collect();
            let q = q % (v.len() + 1);
            v.splice(q..q, run);
        }
        Edit::Insert(p, w) => {
            let p = p % (len + 1);
            v.splice(p..p, w.iter().cloned());
        }
        _ => {}
    }
    v
}

/// An original and an edited transcript: either unrelated, or a few random edits apart.
fn pair() -> impl Strategy<Value = (Vec<String>, Vec<String>)> {
    prop_oneof![
        (transcript(), transcript()),
        (transcript(), prop::collection::vec(edit(), 0..4)).prop_map(|(a, edits)| {
            let b = edits.iter().fold(a.clone(), apply_edit);
            (a, b)
        }),
    ]
}

/// Rebuilds the target from the ops alone, checking every source word is accounted for once.
fn target_from_ops(ops: &[EditOp], source: &[Word]) -> Vec<Word> {
    let mut placed: Vec<(usize, Vec<Word>)> = Vec::new();
    let mut seen = vec![0u32; source.len()];
    for op in ops {
        match op {
            EditOp::Keep { from, to } | EditOp::Move { from, to } => {
                from.clone().for_each(|i| seen[i] += 1);
                placed.push((*to, source[from.clone()].to_vec()));
            }
            EditOp::Delete { from, .. } => from.clone().for_each(|i| seen[i] += 1),
            EditOp::Insert { at, words } => placed.push((*at, words.clone())),
        }
    }
    assert!(
        seen.iter().all(|&n| n == 1),
        "each source word once: {seen:?}"
    );
    placed.sort_by_key(|(at, _)| *at);
    placed.into_iter().flat_map(|(_, w)| w).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn applying_the_diff_gives_the_edited_text((a, b) in pair()) {
        let (wa, wb) = (words(&a), words(&b));
        let t = diff(&wa, &wb);
        prop_assert_eq!(texts(&t.apply(&wa).unwrap()), b.clone());
        prop_assert_eq!(texts(&target_from_ops(&t.ops(), &wa)), b);
    }

    #[test]
    fn invert_restores_the_original((a, b) in pair()) {
        let (wa, wb) = (words(&a), words(&b));
        let t = diff(&wa, &wb);
        let edited = t.apply(&wa).unwrap();
        let inv = t.invert(&wa).unwrap();
        prop_assert_eq!(inv.apply(&edited).unwrap(), wa.clone());
        prop_assert_eq!(inv.invert(&edited).unwrap(), t.clone());
        prop_assert_eq!(t.compose(&inv).unwrap().apply(&wa).unwrap(), wa);
    }

    #[test]
    fn compose_is_associative_and_means_sequencing(
        a in transcript(),
        e1 in prop::collection::vec(edit(), 0..3),
        e2 in prop::collection::vec(edit(), 0..3),
        e3 in prop::collection::vec(edit(), 0..3),
    ) {
        let b = e1.iter().fold(a.clone(), apply_edit);
        let c = e2.iter().fold(b.clone(), apply_edit);
        let d = e3.iter().fold(c.clone(), apply_edit);
        let (wa, wb, wc, wd) = (words(&a), words(&b), words(&c), words(&d));
        let (t1, t2, t3) = (diff(&wa, &wb), diff(&wb, &wc), diff(&wc, &wd));
        let left = t1.compose(&t2).unwrap().compose(&t3).unwrap();
        let right = t1.compose(&t2.compose(&t3).unwrap()).unwrap();
        prop_assert_eq!(&left, &right);
        prop_assert_eq!(texts(&left.apply(&wa).unwrap()), d);
        prop_assert_eq!(t1.compose(&Transaction::identity(wb.len())).unwrap(), t1.clone());
        prop_assert_eq!(Transaction::identity(wa.len()).compose(&t1).unwrap(), t1);
    }

    #[test]
    fn one_edit_of_distinct_words_reads_as_one_op(n in 1..20usize, e in edit()) {
        let a: Vec<String> = (0..n).map(|i| format!("w{i}")).collect();
        // Inserted words are new words, never copies of the original's.
        let e = match e {
            Edit::Insert(p, w) => Edit::Insert(p, w.iter().enumerate().map(|(i, x)| format!("{x}{i}new")).collect()),
            other => other,
        };
        let b = apply_edit(a.clone(), &e);
        let ops = diff(&words(&a), &words(&b)).ops();
        let changes: Vec<&EditOp> = ops.iter().filter(|o| !matches!(o, EditOp::Keep { .. })).collect();
        prop_assert!(changes.len() <= 1, "{:?} → {:?}", e, ops);
        if a != b {
            prop_assert_eq!(changes.len(), 1);
            let kind_ok = matches!(
                (&e, changes[0]),
                (Edit::Delete(..), EditOp::Delete { .. })
                    | (Edit::Move(..), EditOp::Move { .. })
                    | (Edit::Insert(..), EditOp::Insert { .. })
            );
            prop_assert!(kind_ok, "{:?} → {:?}", e, ops);
        }
    }
}
