//! Principal components of a set of centred sample vectors by randomized subspace iteration
//! (Halko, Martinsson & Tropp 2011): a seeded random range, a few power iterations, then an
//! exact Rayleigh–Ritz step with the Jacobi solver. Costs `O(samples · dim · rank)` per pass,
//! so an hour of video (after subsampling) stays in seconds.

use super::linalg::symmetric_eigen;

/// The leading principal directions of the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    /// Orthonormal directions, most variance first (each `dim` long).
    pub components: Vec<Vec<f64>>,
    /// Variance along each component (per sample, i.e. eigenvalues of the covariance).
    pub variances: Vec<f64>,
    /// Total variance of the samples (trace of the covariance).
    pub total_variance: f64,
}

impl Pca {
    /// Fraction of the total variance explained by the first `k` components.
    pub fn explained(&self, k: usize) -> f64 {
        if self.total_variance <= 0.0 {
            return 1.0;
        }
        self.variances.iter().take(k).sum::<f64>() / self.total_variance
    }
}

/// PCA of `samples` (rows of length `dim`, already centred) keeping at most `rank`
/// components, computed in a subspace `oversample` wider, with `power` power iterations.
pub fn pca(samples: &[Vec<f64>], dim: usize, rank: usize, oversample: usize, power: usize) -> Pca {
    let n = samples.len();
    let total_variance = if n == 0 {
        0.0
    } else {
        samples
            .iter()
            .map(|s| s.iter().map(|x| x * x).sum::<f64>())
            .sum::<f64>()
            / n as f64
    };
    let width = (rank + oversample).min(n).min(dim);
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut z: Vec<Vec<f64>> = (0..width)
        .map(|_| (0..dim).map(|_| uniform(&mut rng)).collect())
        .collect();
    orthonormalize(&mut z);
    for _ in 0..power {
        let mut y = times(samples, &z);
        orthonormalize(&mut y);
        z = times_transposed(samples, &y, dim);
        orthonormalize(&mut z);
    }
    // Rayleigh–Ritz: the Gram matrix of X·Z is Zᵀ XᵀX Z.
    let y = times(samples, &z);
    let l = z.len();
    let mut gram = vec![0.0; l * l];
    for a in 0..l {
        for b in a..l {
            let g: f64 = y[a].iter().zip(&y[b]).map(|(p, q)| p * q).sum();
            gram[a * l + b] = g;
            gram[b * l + a] = g;
        }
    }
    let (values, vectors) = symmetric_eigen(&gram, l);
    let keep = rank.min(l);
    let mut components = Vec::with_capacity(keep);
    let mut variances = Vec::with_capacity(keep);
    for (value, u) in values.iter().zip(&vectors).take(keep) {
        if *value <= 1e-18 * total_variance.max(f64::MIN_POSITIVE) * n as f64 {
            break;
        }
        let mut c = vec![0.0; dim];
        for (coef, zj) in u.iter().zip(&z) {
            for (ci, zi) in c.iter_mut().zip(zj) {
                *ci += coef * zi;
            }
        }
        let norm = c.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 0.0 {
            c.iter_mut().for_each(|x| *x /= norm);
        }
        components.push(c);
        variances.push(value / n as f64);
    }
    Pca {
        components,
        variances,
        total_variance,
    }
}

/// `X · zⱼ` for each column `zⱼ`: vectors of length `samples.len()`.
fn times(samples: &[Vec<f64>], z: &[Vec<f64>]) -> Vec<Vec<f64>> {
    z.iter()
        .map(|zj| {
            samples
                .iter()
                .map(|s| s.iter().zip(zj).map(|(a, b)| a * b).sum())
                .collect()
        })
        .collect()
}

/// `Xᵀ · yⱼ` for each column `yⱼ`: vectors of length `dim`.
fn times_transposed(samples: &[Vec<f64>], y: &[Vec<f64>], dim: usize) -> Vec<Vec<f64>> {
    y.iter()
        .map(|yj| {
            let mut out = vec![0.0; dim];
            for (s, w) in samples.iter().zip(yj) {
                for (o, x) in out.iter_mut().zip(s) {
                    *o += w * x;
                }
            }
            out
        })
        .collect()
}

/// Modified Gram–Schmidt, twice for stability; drops vectors that are (numerically) in the
/// span of the previous ones.
fn orthonormalize(v: &mut Vec<Vec<f64>>) {
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(v.len());
    for mut x in v.drain(..) {
        let start = x.iter().map(|a| a * a).sum::<f64>().sqrt();
        for _ in 0..2 {
            for q in &out {
                let d: f64 = x.iter().zip(q).map(|(a, b)| a * b).sum();
                x.iter_mut().zip(q).for_each(|(a, b)| *a -= d * b);
            }
        }
        let norm = x.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 1e-10 * start && norm > 0.0 {
            x.iter_mut().for_each(|a| *a /= norm);
            out.push(x);
        }
    }
    *v = out;
}

/// A deterministic uniform number in `[-1, 1)` (xorshift64*).
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    let r = state.wrapping_mul(0x2545_F491_4F6C_DD1D);
    (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_planted_directions_and_variances() {
        // Samples = 3·a·u + 1·b·v + small noise, with u, v orthonormal in 10-D.
        let dim = 10;
        let mut u = vec![0.0; dim];
        let mut v = vec![0.0; dim];
        u[0] = 0.6;
        u[1] = 0.8;
        v[2] = 1.0;
        let mut rng = 7u64;
        let samples: Vec<Vec<f64>> = (0..400)
            .map(|i| {
                let a = if i % 2 == 0 { 1.0 } else { -1.0 };
                let b = uniform(&mut rng) * 3f64.sqrt();
                (0..dim)
                    .map(|k| 3.0 * a * u[k] + b * v[k] + 1e-3 * uniform(&mut rng))
                    .collect()
            })
            .collect();
        let p = pca(&samples, dim, 4, 4, 3);
        assert!((p.variances[0] - 9.0).abs() < 0.05, "{:?}", p.variances);
        assert!((p.variances[1] - 1.0).abs() < 0.2, "{:?}", p.variances);
        let align: f64 = p.components[0].iter().zip(&u).map(|(a, b)| a * b).sum();
        assert!(align.abs() > 0.9999, "{align}");
        assert!(p.explained(2) > 0.999);
    }
}
