//! Small dense linear algebra for the face model, in plain `f64`: a cyclic Jacobi eigen-solver
//! for symmetric matrices, Horn's closed-form weighted similarity fit (rotation, uniform scale,
//! translation; never a reflection) and rotation-vector conversions.

pub type Vec3 = [f64; 3];
pub type Mat3 = [[f64; 3]; 3];

/// Eigen-decomposition of the symmetric `n`×`n` matrix `a` (row-major; only read):
/// eigenvalues in descending order with their unit eigenvectors (`vectors[k]` belongs to
/// `values[k]`).
pub fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut m = a.to_vec();
    m.resize(n * n, 0.0);
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let total: f64 = m.iter().map(|x| x * x).sum();
    for _sweep in 0..100 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += m[p * n + q] * m[p * n + q];
            }
        }
        if off <= 1e-30 * total.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (m[q * n + q] - m[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (m[k * n + p], m[k * n + q]);
                    m[k * n + p] = c * akp - s * akq;
                    m[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (m[p * n + k], m[q * n + k]);
                    m[p * n + k] = c * apk - s * aqk;
                    m[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| m[j * n + j].total_cmp(&m[i * n + i]));
    let values = order.iter().map(|&k| m[k * n + k]).collect();
    let vectors = order
        .iter()
        .map(|&k| (0..n).map(|i| v[i * n + k]).collect())
        .collect();
    (values, vectors)
}

/// A similarity transform `dst ≈ scale · rotation · src + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub rotation: Mat3,
    pub scale: f64,
    pub translation: Vec3,
}

/// The weighted least-squares similarity taking `src` onto `dst` (Horn 1987, unit
/// quaternions; Umeyama's solution without reflections). `None` when the points are
/// degenerate (fewer than three, zero total weight, or all at one place).
pub fn fit_similarity(src: &[Vec3], dst: &[Vec3], weights: &[f64]) -> Option<Similarity> {
    let n = src.len().min(dst.len()).min(weights.len());
    let wsum: f64 = weights[..n].iter().sum();
    if n < 3 || wsum <= 0.0 || !wsum.is_finite() {
        return None;
    }
    let mut cs = [0.0; 3];
    let mut cd = [0.0; 3];
    for i in 0..n {
        for k in 0..3 {
            cs[k] += weights[i] * src[i][k];
            cd[k] += weights[i] * dst[i][k];
        }
    }
    for k in 0..3 {
        cs[k] /= wsum;
        cd[k] /= wsum;
    }
    let mut s = [[0.0; 3]; 3];
    let mut var = 0.0;
    for i in 0..n {
        let a = sub(src[i], cs);
        let b = sub(dst[i], cd);
        for (r, row) in s.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell += weights[i] * a[r] * b[c];
            }
        }
        var += weights[i] * dot(a, a);
    }
    if var <= 1e-300 || !var.is_finite() {
        return None;
    }
    let (sxx, sxy, sxz) = (s[0][0], s[0][1], s[0][2]);
    let (syx, syy, syz) = (s[1][0], s[1][1], s[1][2]);
    let (szx, szy, szz) = (s[2][0], s[2][1], s[2][2]);
    #[rustfmt::skip]
    let nmat = [
        sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,
        syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,
        szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,
        sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz,
    ];
    let (_, vectors) = symmetric_eigen(&nmat, 4);
    let q = vectors.first()?;
    let rotation = quat_to_matrix([q[0], q[1], q[2], q[3]]);
    let mut num = 0.0;
    for i in 0..n {
        let a = mat_vec(&rotation, sub(src[i], cs));
        num += weights[i] * dot(a, sub(dst[i], cd));
    }
    let scale = num / var;
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let rc = mat_vec(&rotation, cs);
    let translation = [
        cd[0] - scale * rc[0],
        cd[1] - scale * rc[1],
        cd[2] - scale * rc[2],
    ];
    Some(Similarity {
        rotation,
        scale,
        translation,
    })
}

/// Rotation matrix of the quaternion `(w, x, y, z)` (normalized here).
pub fn quat_to_matrix(q: [f64; 4]) -> Mat3 {
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
    let [w, x, y, z] = q.map(|c| c / norm);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Rotation vector (axis × angle in radians) of a rotation matrix.
pub fn rotvec_from_matrix(r: &Mat3) -> Vec3 {
    // Shepperd's method for the quaternion, then its log.
    let tr = r[0][0] + r[1][1] + r[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [
            (r[2][1] - r[1][2]) / s,
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [
            (r[0][2] - r[2][0]) / s,
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
        ]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [
            (r[1][0] - r[0][1]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
        ]
    };
    let [mut w, mut x, mut y, mut z] = q;
    if w < 0.0 {
        (w, x, y, z) = (-w, -x, -y, -z);
    }
    let sin_half = (x * x + y * y + z * z).sqrt();
    if sin_half < 1e-12 {
        return [2.0 * x, 2.0 * y, 2.0 * z];
    }
    let angle = 2.0 * sin_half.atan2(w);
    [
        x / sin_half * angle,
        y / sin_half * angle,
        z / sin_half * angle,
    ]
}

/// Rotation matrix of a rotation vector (Rodrigues).
pub fn matrix_from_rotvec(v: Vec3) -> Mat3 {
    let angle = dot(v, v).sqrt();
    let half = 0.5 * angle;
    let k = if angle < 1e-12 {
        0.5
    } else {
        half.sin() / angle
    };
    quat_to_matrix([half.cos(), v[0] * k, v[1] * k, v[2] * k])
}

pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// `mᵀ v`.
pub fn mat_t_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub fn normalize(a: Vec3) -> Option<Vec3> {
    let n = dot(a, a).sqrt();
    (n > 1e-300 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_reconstructs_a_symmetric_matrix() {
        let a = [4.0, 1.0, 2.0, 1.0, 3.0, 0.5, 2.0, 0.5, 1.0];
        let (vals, vecs) = symmetric_eigen(&a, 3);
        assert!(vals[0] >= vals[1] && vals[1] >= vals[2]);
        for r in 0..3 {
            for c in 0..3 {
                let s: f64 = (0..3).map(|k| vals[k] * vecs[k][r] * vecs[k][c]).sum();
                assert!((s - a[r * 3 + c]).abs() < 1e-10, "{r},{c}: {s}");
            }
        }
        let trace: f64 = vals.iter().sum();
        assert!((trace - 8.0).abs() < 1e-10);
    }

    #[test]
    fn similarity_recovers_a_known_transform() {
        let rot = matrix_from_rotvec([0.3, -0.2, 0.5]);
        let src: Vec<Vec3> = (0..20)
            .map(|i| {
                let f = i as f64;
                [f.sin() * 3.0, (f * 0.7).cos() * 2.0, (f * 1.3).sin()]
            })
            .collect();
        let dst: Vec<Vec3> = src
            .iter()
            .map(|&p| {
                let q = mat_vec(&rot, p);
                [2.5 * q[0] + 10.0, 2.5 * q[1] - 4.0, 2.5 * q[2] + 1.0]
            })
            .collect();
        let fit = fit_similarity(&src, &dst, &[1.0; 20]).unwrap();
        assert!((fit.scale - 2.5).abs() < 1e-9);
        let rv = rotvec_from_matrix(&fit.rotation);
        for (a, b) in rv.iter().zip([0.3, -0.2, 0.5]) {
            assert!((a - b).abs() < 1e-9, "{rv:?}");
        }
        assert!((fit.translation[0] - 10.0).abs() < 1e-9);
        assert!(fit_similarity(&src[..2], &dst[..2], &[1.0; 2]).is_none());
    }

    #[test]
    fn rotvec_round_trips_large_angles() {
        for v in [
            [0.0, 0.0, 0.0],
            [3.0, 0.1, 0.0],
            [0.0, -2.9, 0.4],
            [1e-9, 0.0, 0.0],
        ] {
            let back = rotvec_from_matrix(&matrix_from_rotvec(v));
            for k in 0..3 {
                assert!((back[k] - v[k]).abs() < 1e-9, "{v:?} -> {back:?}");
            }
        }
    }
}
