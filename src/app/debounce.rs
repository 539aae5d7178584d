//! When to re-plan after document changes: a leading-edge debounce. A change after a quiet
//! spell (a single keystroke, the Enter that commits new words) is planned at once; changes
//! closer together than the spell (held Delete, repeated undo) are one burst, planned once
//! it pauses. Waiting on every change would only add latency: at typing speed keystrokes
//! are further apart than the spell anyway.

use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy)]
pub struct Debounce {
    spell: Duration,
    /// The newest revision, when it appeared, and whether a quiet spell came before it.
    revision: u64,
    changed_at: Instant,
    after_quiet: bool,
}

impl Debounce {
    /// No change seen yet; `now` counts as the last change (opening a document).
    pub fn new(spell: Duration, now: Instant) -> Self {
        Self {
            spell,
            revision: 0,
            changed_at: now,
            after_quiet: true,
        }
    }

    /// Note the document's revision at `now` (a no-op if it has not changed).
    pub fn observe(&mut self, revision: u64, now: Instant) {
        if revision != self.revision {
            self.after_quiet = now.duration_since(self.changed_at) >= self.spell;
            self.revision = revision;
            self.changed_at = now;
        }
    }

    /// Whether the newest revision may be planned at `now`.
    pub fn due(&self, now: Instant) -> bool {
        self.after_quiet || now.duration_since(self.changed_at) >= self.spell
    }

    pub fn spell(&self) -> Duration {
        self.spell
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPELL: Duration = Duration::from_millis(50);

    #[test]
    fn a_change_after_a_quiet_spell_is_due_at_once() {
        let t0 = Instant::now();
        let mut d = Debounce::new(SPELL, t0);
        let t1 = t0 + Duration::from_secs(2);
        d.observe(1, t1);
        assert!(d.due(t1));
    }

    #[test]
    fn a_burst_is_due_only_once_it_pauses() {
        let t0 = Instant::now();
        let mut d = Debounce::new(SPELL, t0);
        let t1 = t0 + Duration::from_secs(2);
        d.observe(1, t1);
        // The second change 20 ms after the first: a burst.
        let t2 = t1 + Duration::from_millis(20);
        d.observe(2, t2);
        assert!(!d.due(t2));
        assert!(!d.due(t2 + Duration::from_millis(49)));
        assert!(d.due(t2 + SPELL));
        // The same revision seen again does not restart the wait.
        d.observe(2, t2 + Duration::from_millis(40));
        assert!(d.due(t2 + SPELL));
    }

    #[test]
    fn a_change_right_after_opening_waits_for_the_spell() {
        let t0 = Instant::now();
        let mut d = Debounce::new(SPELL, t0);
        d.observe(1, t0 + Duration::from_millis(10));
        assert!(!d.due(t0 + Duration::from_millis(10)));
        assert!(d.due(t0 + Duration::from_millis(60)));
    }
}
