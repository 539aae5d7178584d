//! Where the spoken words an edit deleted belong in the edited text, for the editor's
//! "show deletions" view (deleted words struck through among the kept ones, as a reviewer
//! expects to see an edit). Each run of consecutive deleted original words is shown right
//! after the kept word that precedes it in the original (a replaced word's deletion then
//! sits just before its replacement); a run at the very start, before the first kept word.

use std::ops::Range;

use super::word_edit::Origin;

/// Original words `original`, deleted, shown before edited word `before` (the gap index:
/// `before == edited length` means after the last word).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeletedRun {
    pub before: usize,
    pub original: Range<usize>,
}

/// The deleted runs of an edit whose edited words come from `origins`, of `original_len`
/// original words, ordered by `before` and then by original position.
pub fn deleted_runs(origins: &[Origin], original_len: usize) -> Vec<DeletedRun> {
    // Edited position of each kept original word (its first occurrence).
    let mut at: Vec<Option<usize>> = vec![None; original_len];
    for (i, o) in origins.iter().enumerate() {
        if let Origin::Spoken(k) = o {
            if let Some(slot) = at.get_mut(*k) {
                slot.get_or_insert(i);
            }
        }
    }
    let mut runs = Vec::new();
    let mut k = 0;
    let mut anchor = None; // the edited position of the last kept original word so far
    while k < original_len {
        if let Some(i) = at[k] {
            anchor = Some(i);
            k += 1;
            continue;
        }
        let start = k;
        while k < original_len && at[k].is_none() {
            k += 1;
        }
        // Before everything when no kept word precedes: words typed at the start follow it.
        let before = anchor.map_or(0, |i| i + 1);
        runs.push(DeletedRun {
            before,
            original: start..k,
        });
    }
    runs.sort_by_key(|r| (r.before, r.original.start));
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::Word;
    use proptest::prelude::*;

    fn new(t: &str) -> Origin {
        Origin::New(Word::untimed(t.to_string()))
    }

    #[test]
    fn a_deleted_word_sits_where_it_was() {
        // a b c → a c
        let runs = deleted_runs(&[Origin::Spoken(0), Origin::Spoken(2)], 3);
        assert_eq!(
            runs,
            vec![DeletedRun {
                before: 1,
                original: 1..2
            }]
        );
    }

    #[test]
    fn a_replaced_word_is_shown_before_its_replacement() {
        // a b c → a x c: "a ~~b~~ x c"
        let runs = deleted_runs(&[Origin::Spoken(0), new("x"), Origin::Spoken(2)], 3);
        assert_eq!(runs[0].before, 1);
        assert_eq!(runs[0].original, 1..2);
    }

    #[test]
    fn deletions_at_the_start_and_the_end() {
        // a b c d → b c
        let runs = deleted_runs(&[Origin::Spoken(1), Origin::Spoken(2)], 4);
        assert_eq!(
            runs,
            vec![
                DeletedRun {
                    before: 0,
                    original: 0..1
                },
                DeletedRun {
                    before: 2,
                    original: 3..4
                }
            ]
        );
        // everything deleted
        let runs = deleted_runs(&[], 3);
        assert_eq!(
            runs,
            vec![DeletedRun {
                before: 0,
                original: 0..3
            }]
        );
    }

    #[test]
    fn a_moved_word_keeps_its_deleted_neighbours_next_to_it() {
        // a b c d → c a d (b deleted, c moved to the front): b follows a
        let runs = deleted_runs(
            &[Origin::Spoken(2), Origin::Spoken(0), Origin::Spoken(3)],
            4,
        );
        assert_eq!(
            runs,
            vec![DeletedRun {
                before: 2,
                original: 1..2
            }]
        );
    }

    proptest! {
        /// Every deleted original word is in exactly one run, no kept word is in any, and
        /// every gap is inside the edited text.
        #[test]
        fn runs_cover_exactly_the_deleted_words(
            keep in proptest::collection::vec(any::<bool>(), 0..30),
            news in proptest::collection::vec(0usize..31, 0..5),
            seed in any::<u64>(),
        ) {
            let n = keep.len();
            let mut origins: Vec<Origin> =
                (0..n).filter(|&k| keep[k]).map(Origin::Spoken).collect();
            // a deterministic shuffle of some kept words (moves), then new words
            if origins.len() > 1 {
                let i = (seed as usize) % origins.len();
                let o = origins.remove(i);
                let j = (seed as usize / 7) % (origins.len() + 1);
                origins.insert(j, o);
            }
            for p in news {
                origins.insert(p.min(origins.len()), new("x"));
            }
            let runs = deleted_runs(&origins, n);
            let mut covered = vec![0; n];
            for r in &runs {
                prop_assert!(r.before <= origins.len());
                prop_assert!(!r.original.is_empty());
                for k in r.original.clone() {
                    covered[k] += 1;
                }
            }
            for k in 0..n {
                prop_assert_eq!(covered[k], usize::from(!keep[k]), "word {}", k);
            }
            prop_assert!(runs.windows(2).all(|w| (w[0].before, w[0].original.start) <= (w[1].before, w[1].original.start)));
        }
    }
}
