//! The pieces of the paper's objective (sec. 3.3): the swap cost of Eq. 1, insertion and
//! deletion costs, and `C_len` of Eq. 3, with the silence rule of this crate.
//!
//! Pure arithmetic on codes and durations; must not know about positions or search order.

use serde::{Deserialize, Serialize};

use super::corpus::Code;

/// Cost of a move the objective forbids (a corpus silence skipped, or matched to speech).
pub(crate) const FORBIDDEN: f64 = f64::INFINITY;

/// Weights of the objective; defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchParams {
    /// χ of Eq. 1: weight of the length difference in the swap cost (paper: 1e-4).
    pub chi: f64,
    /// φ of Eq. 3: `C_len = φ / |W_i|` (paper: 0.001).
    pub phi: f64,
    /// When true (default), a corpus silence (`sp`) can only be matched to a query silence:
    /// it can be neither skipped (deleted) nor swapped with speech, so a match never spans
    /// a pause unless the query has one there. When false, `sp` is the 17th viseme of
    /// Table 1 and costs like any other phone (the paper's literal objective).
    pub silence_barrier: bool,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            chi: 1e-4,
            phi: 0.001,
            silence_barrier: true,
        }
    }
}

/// Insertion cost (a query phone with no corpus partner).
pub(crate) const INSERT: f64 = 1.0;

impl SearchParams {
    /// Whether the parameters are usable (finite, non-negative).
    pub fn is_valid(&self) -> bool {
        self.chi.is_finite() && self.chi >= 0.0 && self.phi.is_finite() && self.phi >= 0.0
    }

    /// `C_vis` of Eq. 1 on codes: 0 same phoneme, 0.5 same viseme, 1 otherwise.
    #[inline(always)]
    pub(crate) fn c_vis(q: Code, v: Code) -> f64 {
        if q.phoneme == v.phoneme {
            0.0
        } else if q.viseme == v.viseme {
            0.5
        } else {
            1.0
        }
    }

    /// Eq. 1: `C_vis(v, w)(|v| + |w|) + χ||v| − |w||`; forbidden for speech against a corpus
    /// silence under the silence barrier.
    #[inline(always)]
    pub(crate) fn swap(&self, q: Code, dq: f64, v: Code, dv: f64) -> f64 {
        if self.silence_barrier && v.is_silence() && !q.is_silence() {
            return FORBIDDEN;
        }
        Self::c_vis(q, v) * (dq + dv) + self.chi * (dq - dv).abs()
    }

    /// Deletion cost of corpus phone `v` (skipped inside a match).
    #[inline(always)]
    pub(crate) fn delete(&self, v: Code) -> f64 {
        if self.silence_barrier && v.is_silence() {
            FORBIDDEN
        } else {
            1.0
        }
    }

    /// Eq. 3: `C_len = φ / |W_i|`.
    pub fn c_len(&self, len: usize) -> f64 {
        self.phi / len.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::super::corpus::Codes;
    use super::*;
    use crate::transcript::viseme::{c_vis, is_arpabet_vowel, ARPABET};

    #[test]
    fn code_c_vis_equals_the_transcript_table() {
        let mut codes = Codes::new();
        let mut symbols: Vec<String> = vec!["sp".into()];
        for b in ARPABET {
            if is_arpabet_vowel(b) {
                symbols.extend((0..=2).map(|s| format!("{b}{s}")));
            } else {
                symbols.push(b.to_string());
            }
        }
        for a in &symbols {
            for b in &symbols {
                let (ca, cb) = (codes.code(a), codes.code(b));
                assert_eq!(SearchParams::c_vis(ca, cb), c_vis(a, b), "{a} {b}");
            }
        }
    }

    #[test]
    fn swap_cost_is_eq_1() {
        let mut codes = Codes::new();
        let p = SearchParams::default();
        let (m, b, f) = (codes.code("M"), codes.code("B"), codes.code("F"));
        let (aa1, aa0) = (codes.code("AA1"), codes.code("AA0"));
        // Same phoneme, stress ignored: only the length term.
        assert!((p.swap(aa1, 0.10, aa0, 0.14) - 1e-4 * 0.04).abs() < 1e-15);
        // Same viseme v13: 0.5 × (sum of lengths) + χ × difference.
        assert!((p.swap(m, 0.05, b, 0.07) - (0.5 * 0.12 + 1e-4 * 0.02)).abs() < 1e-15);
        // Different visemes: the full sum.
        assert!((p.swap(m, 0.05, f, 0.09) - (0.14 + 1e-4 * 0.04)).abs() < 1e-15);
        assert_eq!(p.swap(m, 0.05, m, 0.05), 0.0);
    }

    #[test]
    fn silence_rule() {
        let mut codes = Codes::new();
        let (sp, m) = (codes.code("sp"), codes.code("M"));
        let barrier = SearchParams::default();
        assert_eq!(barrier.swap(m, 0.1, sp, 0.3), FORBIDDEN);
        assert_eq!(barrier.delete(sp), FORBIDDEN);
        assert_eq!(barrier.delete(m), 1.0);
        assert!((barrier.swap(sp, 0.2, sp, 0.3) - 1e-5).abs() < 1e-15);
        // A query silence against speech is an ordinary different-viseme swap.
        assert!((barrier.swap(sp, 0.2, m, 0.1) - (0.3 + 1e-5)).abs() < 1e-15);
        let literal = SearchParams {
            silence_barrier: false,
            ..barrier
        };
        assert!((literal.swap(m, 0.1, sp, 0.3) - (0.4 + 2e-5)).abs() < 1e-15);
        assert_eq!(literal.delete(sp), 1.0);
    }

    #[test]
    fn c_len_is_eq_3() {
        let p = SearchParams::default();
        assert_eq!(p.c_len(1), 0.001);
        assert_eq!(p.c_len(4), 0.00025);
    }
}
