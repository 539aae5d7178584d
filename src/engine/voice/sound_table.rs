//! The corpus's phones as the own voice's unit selection reads them — phoneme and source
//! samples — indexed by phoneme once. A planner keeps one ([`super::units::select`] takes
//! it), so a keystroke's selection neither rebuilds an hour's 100 k phones nor scans them
//! for each wanted phoneme. Pure data.

use std::collections::HashMap;
use std::ops::Range;

use super::units::Sound;

/// The phoneme a silence is labelled with.
const SILENCE: &str = "sp";

/// Corpus phones in recording order: phoneme (stress removed; `sp` for silence) and source
/// sample range, with the phones of each phoneme listed.
#[derive(Debug, Default, Clone)]
pub struct SoundTable {
    /// Distinct phonemes; `ids` index it.
    names: Vec<String>,
    ids: Vec<u32>,
    ranges: Vec<Range<u64>>,
    /// Per phoneme (as `names`): its phones with a non-empty range, in corpus order.
    of_name: Vec<Vec<usize>>,
    by_name: HashMap<String, u32>,
}

impl SoundTable {
    /// The table of `sounds`, in recording order (ranges ascending).
    pub fn new<'a>(sounds: impl IntoIterator<Item = Sound<'a>>) -> Self {
        let mut t = Self::default();
        for s in sounds {
            let id = match t.by_name.get(s.phoneme) {
                Some(&id) => id,
                None => {
                    let id = t.names.len() as u32;
                    t.names.push(s.phoneme.to_string());
                    t.of_name.push(Vec::new());
                    t.by_name.insert(s.phoneme.to_string(), id);
                    id
                }
            };
            if s.range.end > s.range.start {
                t.of_name[id as usize].push(t.ids.len());
            }
            t.ids.push(id);
            t.ranges.push(s.range);
        }
        t
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Phone `i`'s phoneme.
    pub fn phoneme(&self, i: usize) -> Option<&str> {
        let id = *self.ids.get(i)?;
        self.names.get(id as usize).map(String::as_str)
    }

    /// Phone `i`'s source samples.
    pub fn range(&self, i: usize) -> Option<&Range<u64>> {
        self.ranges.get(i)
    }

    /// Phone `i` as a [`Sound`].
    pub fn sound(&self, i: usize) -> Option<Sound<'_>> {
        Some(Sound {
            phoneme: self.phoneme(i)?,
            range: self.range(i)?.clone(),
        })
    }

    /// The phones of `phoneme` that have samples, in corpus order.
    pub fn of_phoneme(&self, phoneme: &str) -> &[usize] {
        self.by_name
            .get(phoneme)
            .and_then(|&id| self.of_name.get(id as usize))
            .map_or(&[], Vec::as_slice)
    }

    /// Whether phone `b` follows phone `a` in the recording without a gap.
    pub fn touching(&self, a: usize, b: usize) -> bool {
        self.range(a)
            .zip(self.range(b))
            .is_some_and(|(x, y)| x.end == y.start)
    }

    /// The speech phones (not silence) said just before and just after sample `at`: the
    /// last that ends by `at + slack` and the first that starts at or after `at - slack`.
    pub fn around(&self, at: u64, slack: u64) -> (Option<usize>, Option<usize>) {
        let speech = |i: &usize| self.phoneme(*i).is_some_and(|p| p != SILENCE);
        let ended = self.ranges.partition_point(|r| r.end <= at + slack);
        let left = (0..ended).rev().find(speech);
        let started = self.ranges.partition_point(|r| r.start + slack < at);
        let right = (started..self.len()).find(speech);
        (left, right)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn table(names: &[&'static str], len: u64) -> SoundTable {
        SoundTable::new(names.iter().enumerate().map(|(i, p)| Sound {
            phoneme: p,
            range: i as u64 * len..(i as u64 + 1) * len,
        }))
    }

    #[test]
    fn phones_listed_by_phoneme() {
        let t = table(&["sp", "B", "AA", "B", "sp"], 100);
        assert_eq!(t.len(), 5);
        assert_eq!(t.of_phoneme("B"), &[1, 3]);
        assert_eq!(t.of_phoneme("AA"), &[2]);
        assert!(t.of_phoneme("Z").is_empty());
        assert_eq!(t.phoneme(2), Some("AA"));
        assert_eq!(t.phoneme(9), None);
        assert!(t.touching(1, 2) && !t.touching(2, 1));
        // A phone without samples is not a candidate.
        let t = SoundTable::new([Sound {
            phoneme: "B",
            range: 5..5,
        }]);
        assert!(t.of_phoneme("B").is_empty());
    }

    proptest! {
        /// `around` finds what a scan of every phone finds (the selection's old way).
        #[test]
        fn around_equals_a_scan(
            kinds in proptest::collection::vec(0usize..3, 0..40),
            at in 0u64..5000,
            slack in 0u64..200,
        ) {
            let names: Vec<&'static str> = kinds.iter().map(|&k| ["sp", "AA", "T"][k]).collect();
            let t = table(&names, 100);
            let sounds: Vec<Sound> = (0..t.len()).map(|i| t.sound(i).unwrap()).collect();
            let speech = |s: &&Sound| s.phoneme != "sp";
            let idx = |s: &Sound| sounds.iter().position(|x| x == s);
            let left = sounds.iter().filter(speech).take_while(|s| s.range.end <= at + slack).last();
            let right = sounds.iter().filter(speech).find(|s| s.range.start + slack >= at);
            prop_assert_eq!(t.around(at, slack), (left.and_then(idx), right.and_then(idx)));
        }
    }
}
