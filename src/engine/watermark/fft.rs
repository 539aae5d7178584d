//! The v3 pilot search: for one scale's fold, the pilot's cyclic cross-correlation with each
//! of the four half-cell parity classes (32 × 32 values each) at all 1024 cell shifts, by
//! 2-D FFT (a direct search would cost 16 times v2's: 4 times the shifts, each 4 times longer).
//!
//! Must not decide: a fold in, the best v3 hypothesis of that scale and its score out.

use std::sync::OnceLock;

use super::sync::{Hypothesis, TileLayout, Version, TILE3, TS3};

/// Points per FFT (one tile side in cells).
const N: usize = TILE3;

/// A complex number (re, im).
type C = (f64, f64);

/// Twiddle factors `exp(-2πi·k/N)`, `k < N/2`, and the bit-reversal permutation.
struct Plan {
    twiddle: Vec<C>,
    reversed: Vec<usize>,
    /// The 2-D transform of the v3 pilot, conjugated (correlation, not convolution).
    pilot: Vec<C>,
}

fn plan() -> &'static Plan {
    static P: OnceLock<Plan> = OnceLock::new();
    P.get_or_init(|| {
        let twiddle = (0..N / 2)
            .map(|k| {
                let a = -2.0 * std::f64::consts::PI * k as f64 / N as f64;
                (a.cos(), a.sin())
            })
            .collect();
        let bits = N.trailing_zeros();
        let reversed = (0..N)
            .map(|i| i.reverse_bits() >> (usize::BITS - bits))
            .collect();
        let mut plan = Plan {
            twiddle,
            reversed,
            pilot: Vec::new(),
        };
        let layout = TileLayout::get(Version::V3);
        let mut pilot: Vec<C> = layout.pilot.iter().map(|&p| (f64::from(p), 0.0)).collect();
        fft2(&plan, &mut pilot, false);
        for v in &mut pilot {
            v.1 = -v.1;
        }
        plan.pilot = pilot;
        plan
    })
}

/// In-place radix-2 FFT of `x` (`N` values); `inverse` conjugates the twiddles (unscaled).
fn fft(plan: &Plan, x: &mut [C], inverse: bool) {
    for i in 0..N {
        let j = plan.reversed[i];
        if j > i {
            x.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= N {
        let stride = N / len;
        for start in (0..N).step_by(len) {
            for k in 0..len / 2 {
                let (wr, wi) = plan.twiddle[k * stride];
                let wi = if inverse { -wi } else { wi };
                let (ar, ai) = x[start + k];
                let (br, bi) = x[start + k + len / 2];
                let (tr, ti) = (br * wr - bi * wi, br * wi + bi * wr);
                x[start + k] = (ar + tr, ai + ti);
                x[start + k + len / 2] = (ar - tr, ai - ti);
            }
        }
        len *= 2;
    }
}

/// In-place 2-D FFT of an `N`×`N` row-major array (rows, then columns; unscaled).
fn fft2(plan: &Plan, x: &mut [C], inverse: bool) {
    for row in x.chunks_exact_mut(N) {
        fft(plan, row, inverse);
    }
    let mut col = [(0.0, 0.0); N];
    for u in 0..N {
        for (v, c) in col.iter_mut().enumerate() {
            *c = x[v * N + u];
        }
        fft(plan, &mut col, inverse);
        for (v, c) in col.iter().enumerate() {
            x[v * N + u] = *c;
        }
    }
}

/// The best v3 shift of one scale's fold (`TS3`² values): for each parity class `(px, py)`,
/// `corr(a, b) = Σ_{u,v} p(u, v)·t(2(u+a)+px, 2(v+b)+py)` (cyclic) over `√Σ t²` of the class.
/// Ties go to the first parity class, then the first shift.
pub(crate) fn search_v3(scale: usize, fold: &[f32]) -> (Hypothesis, f32) {
    let plan = plan();
    let mut best = (
        Hypothesis {
            version: Version::V3,
            scale,
            sx: 0,
            sy: 0,
        },
        f32::NEG_INFINITY,
    );
    if fold.len() != TS3 * TS3 {
        return best;
    }
    let mut x = vec![(0.0, 0.0); N * N];
    for py in 0..2 {
        for px in 0..2 {
            let mut norm2 = 0f64;
            for (v, row) in x.chunks_exact_mut(N).enumerate() {
                for (u, c) in row.iter_mut().enumerate() {
                    let t = f64::from(fold[(2 * v + py) * TS3 + 2 * u + px]);
                    norm2 += t * t;
                    *c = (t, 0.0);
                }
            }
            if norm2 <= 1e-9 {
                continue;
            }
            fft2(plan, &mut x, false);
            for (c, p) in x.iter_mut().zip(&plan.pilot) {
                *c = (c.0 * p.0 - c.1 * p.1, c.0 * p.1 + c.1 * p.0);
            }
            fft2(plan, &mut x, true);
            let inv = 1.0 / ((N * N) as f64 * norm2.sqrt());
            for (i, c) in x.iter().enumerate() {
                let z = (c.0 * inv) as f32;
                if z > best.1 {
                    let (a, b) = (i % N, i / N);
                    best = (
                        Hypothesis {
                            version: Version::V3,
                            scale,
                            sx: 2 * a + px,
                            sy: 2 * b + py,
                        },
                        z,
                    );
                }
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::super::prng::SplitMix64;
    use super::super::sync::pilot_at;
    use super::*;

    #[test]
    fn fft_search_matches_the_direct_correlation() {
        let layout = TileLayout::get(Version::V3);
        let mut rng = SplitMix64::new(3);
        let mut fold: Vec<f32> = (0..TS3 * TS3)
            .map(|_| (rng.next_u64() % 2001) as f32 / 1000.0 - 1.0)
            .collect();
        // Plant the pilot at shift (sx, sy) = (2·5 + 1, 2·17 + 0), weakly.
        let (sx, sy) = (11usize, 34usize);
        for v in 0..TILE3 {
            for u in 0..TILE3 {
                let i = ((2 * v + sy) % TS3) * TS3 + (2 * u + sx) % TS3;
                fold[i] += 0.4 * f32::from(layout.pilot[v * TILE3 + u]);
            }
        }
        let (h, z) = search_v3(7, &fold);
        assert_eq!((h.version, h.scale, h.sx, h.sy), (Version::V3, 7, sx, sy));
        let (corr, norm2) = pilot_at(layout, &fold, sx, sy);
        let direct = corr / norm2.sqrt();
        assert!((f64::from(z) - direct).abs() < 1e-4, "{z} vs {direct}");
        // Every other shift, directly, scores below the best.
        for (tx, ty) in [(0, 0), (10, 34), (11, 35), (63, 63)] {
            let (c, n2) = pilot_at(layout, &fold, tx, ty);
            assert!(c / n2.sqrt() < direct, "({tx}, {ty})");
        }
        assert!(search_v3(0, &[0.0; TS3 * TS3]).1 == f32::NEG_INFINITY);
    }
}
