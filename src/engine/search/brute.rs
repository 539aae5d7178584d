//! Test-only brute force of Eq. 2, written from the paper's text and independent of the
//! search code: phone labels compared with `transcript::c_vis`, every split of the query
//! enumerated by bit mask, every corpus range `[s, e)` scored by a plain global Levenshtein
//! distance (one DP per start `s`, read at every end `e`).

use crate::transcript::viseme::c_vis;

/// Labels and lengths of phones.
pub(crate) type Phones = [(String, f64)];

fn is_sp(l: &str) -> bool {
    l == "sp"
}

/// Global edit distance of `q` against every `v[s..e]`, `e = s..=n`, for one start `s`.
fn from_start(q: &Phones, v: &Phones, s: usize, chi: f64, barrier: bool) -> Vec<f64> {
    let w = v.len() - s;
    let mut d = vec![vec![0.0f64; w + 1]; q.len() + 1];
    for j in 1..=w {
        let del = if barrier && is_sp(&v[s + j - 1].0) {
            f64::INFINITY
        } else {
            1.0
        };
        d[0][j] = d[0][j - 1] + del;
    }
    for i in 1..=q.len() {
        d[i][0] = i as f64;
        for j in 1..=w {
            let (vl, vd) = (&v[s + j - 1].0, v[s + j - 1].1);
            let (ql, qd) = (&q[i - 1].0, q[i - 1].1);
            let swap = if barrier && is_sp(vl) && !is_sp(ql) {
                f64::INFINITY
            } else {
                c_vis(vl, ql) * (vd + qd) + chi * (vd - qd).abs()
            };
            let del = if barrier && is_sp(vl) {
                f64::INFINITY
            } else {
                1.0
            };
            d[i][j] = (d[i - 1][j - 1] + swap)
                .min(d[i - 1][j] + 1.0)
                .min(d[i][j - 1] + del);
        }
    }
    d.pop().unwrap_or_default()
}

/// `C_match` by enumerating every corpus range.
pub(crate) fn c_match(q: &Phones, v: &Phones, chi: f64, barrier: bool) -> f64 {
    let mut best = q.len() as f64; // the empty range
    for s in 0..=v.len() {
        for c in from_start(q, v, s, chi, barrier) {
            best = best.min(c);
        }
    }
    best
}

/// Eq. 2 by enumerating every split (2^(m−1) of them).
pub(crate) fn total(q: &Phones, v: &Phones, chi: f64, phi: f64, barrier: bool) -> f64 {
    let m = q.len();
    let mut memo = vec![vec![None; m + 1]; m + 1];
    let mut best = f64::INFINITY;
    for mask in 0u32..(1 << (m - 1)) {
        let mut cuts = vec![0];
        cuts.extend((1..m).filter(|c| mask & (1 << (c - 1)) != 0));
        cuts.push(m);
        let mut sum = 0.0;
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let c = *memo[a][b].get_or_insert_with(|| c_match(&q[a..b], v, chi, barrier));
            sum += c + phi / (b - a) as f64;
        }
        best = best.min(sum);
    }
    best
}
