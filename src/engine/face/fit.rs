//! The per-person face model (sec. 3.2, second half), fitted once per video from the tracked
//! landmarks: identity α = the person's mean pose-normalized 468-point shape, expression
//! δ = coefficients on a PCA basis of the person's own pose-normalized deformations, rigid
//! pose T = a similarity per frame.
//!
//! # Camera model
//! Orthographic with uniform scale (weak perspective) in the source frame's pixels: a model
//! point `v` (model units, see below) lands at `p = s·R·v + t`; `(p.x, p.y)` is the pixel
//! position (x right, y down, pixel centres at `.5` as the tracker reports them) and `p.z` is
//! the depth on the x scale, smaller nearer the camera, exactly as [`FaceFrame`] landmarks.
//! A renderer reprojects a vertex by dropping `p.z` (keep it for the depth test).
//!
//! # Model space
//! Centred on the mean shape's centroid, x from the subject's right outer eye corner (33) to
//! the left (263), y down towards the chin (152) orthogonal to x, z = x × y (away from the
//! camera for a frontal face), scaled so the mean's inter-ocular distance 33–263 is 1.
//!
//! Pose is fitted by generalized Procrustes with per-landmark weights `1 / (σᵢ² + median σ²)`
//! from each landmark's deformation variance, so lips and jaw barely move the pose.

use super::linalg::{self, Similarity, Vec3};
use super::pca::pca;
use super::tracker::{FaceFrame, NUM_LANDMARKS};
use super::FaceError;

pub const RIGHT_EYE_OUTER: usize = 33;
pub const LEFT_EYE_OUTER: usize = 263;
pub const UPPER_LIP_INNER: usize = 13;
pub const LOWER_LIP_INNER: usize = 14;
const FOREHEAD: usize = 10;
const CHIN: usize = 152;
/// Values per shape (468 points × xyz).
pub const SHAPE_DIM: usize = NUM_LANDMARKS * 3;

/// Rigid pose T of one frame: `p = scale · R(rotation) · v + translation` (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// Rotation vector (axis × angle, radians) from model space to camera space.
    pub rotation: [f32; 3],
    /// Pixels per model unit (the face's inter-ocular distance in pixels, roughly).
    pub scale: f32,
    /// Pixels (x, y) and depth on the x scale (z).
    pub translation: [f32; 3],
}

impl Pose {
    pub fn from_similarity(s: &Similarity) -> Self {
        let r = linalg::rotvec_from_matrix(&s.rotation);
        Self {
            rotation: r.map(|x| x as f32),
            scale: s.scale as f32,
            translation: s.translation.map(|x| x as f32),
        }
    }

    pub fn similarity(&self) -> Similarity {
        Similarity {
            rotation: linalg::matrix_from_rotvec(self.rotation.map(f64::from)),
            scale: f64::from(self.scale),
            translation: self.translation.map(f64::from),
        }
    }

    /// Camera-space (source pixel) position of the model point `v`.
    pub fn apply(&self, v: Vec3) -> Vec3 {
        apply(&self.similarity(), v)
    }
}

fn apply(s: &Similarity, v: Vec3) -> Vec3 {
    let r = linalg::mat_vec(&s.rotation, v);
    [
        s.scale * r[0] + s.translation[0],
        s.scale * r[1] + s.translation[1],
        s.scale * r[2] + s.translation[2],
    ]
}

fn unapply(s: &Similarity, p: Vec3) -> Vec3 {
    let r = linalg::mat_t_vec(&s.rotation, linalg::sub(p, s.translation));
    [r[0] / s.scale, r[1] / s.scale, r[2] / s.scale]
}

/// The fitted per-person model: identity α, the expression basis, and the pose weights.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceModel {
    /// Identity α: the mean pose-normalized shape, 468 points in model units.
    pub mean: Vec<[f32; 3]>,
    /// Expression basis: `components()` orthonormal vectors of [`SHAPE_DIM`] values
    /// (point-major: x0 y0 z0 x1 …), most variance first.
    pub basis: Vec<Vec<f32>>,
    /// Variance of δ along each basis vector over the fitted frames (model units²).
    pub variances: Vec<f32>,
    /// Fraction of the deformation variance the basis explains.
    pub explained: f32,
    /// Per-landmark weight of the rigid fit (max 1).
    pub weights: Vec<f32>,
}

impl FaceModel {
    pub fn components(&self) -> usize {
        self.basis.len()
    }

    /// The shape `α + basis·δ` in model space (no pose).
    pub fn shape(&self, expression: &[f32]) -> Vec<Vec3> {
        let mut out: Vec<Vec3> = self.mean.iter().map(|p| p.map(f64::from)).collect();
        for (b, &d) in self.basis.iter().zip(expression) {
            let d = f64::from(d);
            for (p, v) in out.iter_mut().zip(b.chunks_exact(3)) {
                p[0] += d * f64::from(v[0]);
                p[1] += d * f64::from(v[1]);
                p[2] += d * f64::from(v[2]);
            }
        }
        out
    }

    /// The 468 landmarks of `pose` and `expression` in source pixels (as the tracker's).
    pub fn project(&self, pose: &Pose, expression: &[f32]) -> Vec<[f32; 3]> {
        let s = pose.similarity();
        self.shape(expression)
            .into_iter()
            .map(|v| apply(&s, v).map(|x| x as f32))
            .collect()
    }

    /// δ of a pose-normalized shape: its deformation from α projected on the basis.
    pub fn encode(&self, aligned: &[Vec3]) -> Vec<f32> {
        self.basis
            .iter()
            .map(|b| {
                let mut d = 0.0;
                for ((p, m), v) in aligned.iter().zip(&self.mean).zip(b.chunks_exact(3)) {
                    for k in 0..3 {
                        d += (p[k] - f64::from(m[k])) * f64::from(v[k]);
                    }
                }
                d as f32
            })
            .collect()
    }

    /// Inner-lip distance (landmarks 13–14) of `expression`, in model units.
    pub fn mouth_opening(&self, expression: &[f32]) -> f32 {
        let s = self.shape(expression);
        let d = linalg::sub(s[UPPER_LIP_INNER], s[LOWER_LIP_INNER]);
        linalg::dot(d, d).sqrt() as f32
    }

    fn weights_f64(&self) -> Vec<f64> {
        self.weights.iter().map(|&w| f64::from(w)).collect()
    }
}

/// Per-frame parameters and quality.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameFit {
    pub index: u32,
    /// The tracker found a face.
    pub face: bool,
    /// The tracker's face-presence score.
    pub score: f32,
    /// Good enough to synthesize from: a face, presence ≥ threshold, residual ≤ threshold.
    pub usable: bool,
    /// Mean 2D reprojection error of `pose(α + basis·δ)` against the tracked landmarks, as a
    /// fraction of the tracked inter-ocular distance; `f32::INFINITY` without a fit.
    pub residual: f32,
    pub pose: Pose,
    /// δ, `components()` values (zeros without a fit).
    pub expression: Vec<f32>,
}

/// Options of [`fit_model`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Frames with a lower presence score are not fitted.
    pub min_presence: f32,
    /// Frames reprojecting worse than this fraction of the inter-ocular distance are flagged.
    pub max_residual: f32,
    pub min_components: usize,
    pub max_components: usize,
    /// Keep the fewest components (within the bounds) explaining this fraction of variance.
    pub explained_variance: f64,
    /// Generalized Procrustes iterations.
    pub iterations: usize,
    /// At most this many evenly spaced frames feed the PCA.
    pub max_basis_frames: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            min_presence: 0.5,
            max_residual: 0.05,
            min_components: 32,
            max_components: 64,
            explained_variance: 0.98,
            iterations: 5,
            max_basis_frames: 4000,
        }
    }
}

/// Landmarks as `f64`, or `None` for a frame that cannot be fitted.
fn candidate(frame: &FaceFrame, min_presence: f32) -> Option<Vec<Vec3>> {
    let ok = frame.face
        && frame.score >= min_presence
        && frame.landmarks.len() == NUM_LANDMARKS
        && frame.landmarks.iter().flatten().all(|x| x.is_finite());
    ok.then(|| frame.landmarks.iter().map(|p| p.map(f64::from)).collect())
}

/// The shape moved into model space (see the module doc), or `None` when degenerate.
fn canonical(shape: &[Vec3]) -> Option<Vec<Vec3>> {
    let n = shape.len() as f64;
    let mut c = [0.0; 3];
    for p in shape {
        (0..3).for_each(|k| c[k] += p[k] / n);
    }
    let x = linalg::normalize(linalg::sub(shape[LEFT_EYE_OUTER], shape[RIGHT_EYE_OUTER]))?;
    let down = linalg::sub(shape[CHIN], shape[FOREHEAD]);
    let along = linalg::dot(down, x);
    let y = linalg::normalize([
        down[0] - along * x[0],
        down[1] - along * x[1],
        down[2] - along * x[2],
    ])?;
    let z = linalg::cross(x, y);
    let iod = {
        let d = linalg::sub(shape[LEFT_EYE_OUTER], shape[RIGHT_EYE_OUTER]);
        linalg::dot(d, d).sqrt()
    };
    Some(
        shape
            .iter()
            .map(|p| {
                let q = linalg::sub(*p, c);
                [
                    linalg::dot(x, q) / iod,
                    linalg::dot(y, q) / iod,
                    linalg::dot(z, q) / iod,
                ]
            })
            .collect(),
    )
}

/// Per-landmark rigid weights from the spread of the aligned shapes about their mean.
fn spread_weights(sum: &[Vec3], sum_sq: &[f64], count: usize) -> Vec<f64> {
    let n = count.max(1) as f64;
    let var: Vec<f64> = sum
        .iter()
        .zip(sum_sq)
        .map(|(s, sq)| (sq / n - linalg::dot(*s, *s) / (n * n)).max(0.0))
        .collect();
    let mut sorted = var.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2].max(1e-12);
    let w: Vec<f64> = var.iter().map(|v| 1.0 / (v + median)).collect();
    let max = w.iter().copied().fold(0.0, f64::max);
    w.into_iter().map(|x| x / max).collect()
}

/// Mean 2D distance between `fitted` and `tracked` over the tracked inter-ocular distance.
pub fn residual_iod(fitted: &[[f32; 3]], tracked: &[[f32; 3]]) -> f32 {
    let Some((a, b)) = tracked
        .get(RIGHT_EYE_OUTER)
        .zip(tracked.get(LEFT_EYE_OUTER))
    else {
        return f32::INFINITY;
    };
    let iod = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    if fitted.len() != tracked.len() || tracked.is_empty() || iod <= 0.0 {
        return f32::INFINITY;
    }
    let sum: f32 = fitted
        .iter()
        .zip(tracked)
        .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
        .sum();
    sum / tracked.len() as f32 / iod
}

/// Fit the model to all frames and every frame to the model. Frames without a usable face
/// are kept and flagged (`usable: false`); fails only when no frame has a face.
pub fn fit_model(
    frames: &[FaceFrame],
    options: &FitOptions,
) -> Result<(FaceModel, Vec<FrameFit>), FaceError> {
    let shapes: Vec<Option<Vec<Vec3>>> = frames
        .iter()
        .map(|f| candidate(f, options.min_presence))
        .collect();
    let no_face = || FaceError::NoUsableFace {
        path: std::path::PathBuf::from("<frames>"),
        frames: frames.len(),
    };
    let first = shapes.iter().flatten().next().ok_or_else(no_face)?;
    let mut reference = canonical(first).ok_or_else(no_face)?;
    let mut weights = vec![1.0; NUM_LANDMARKS];
    let mut poses: Vec<Option<Similarity>> = vec![None; frames.len()];
    // Generalized Procrustes, streaming: each pass needs only the mean and the spread.
    for iteration in 0..=options.iterations {
        let mut sum = vec![[0.0; 3]; NUM_LANDMARKS];
        let mut sum_sq = vec![0.0; NUM_LANDMARKS];
        let mut count = 0;
        for (shape, pose) in shapes.iter().zip(poses.iter_mut()) {
            *pose = shape
                .as_ref()
                .and_then(|s| linalg::fit_similarity(&reference, s, &weights));
            let (Some(s), Some(sim)) = (shape, pose.as_ref()) else {
                continue;
            };
            for (i, p) in s.iter().enumerate() {
                let a = unapply(sim, *p);
                (0..3).for_each(|k| sum[i][k] += a[k]);
                sum_sq[i] += linalg::dot(a, a);
            }
            count += 1;
        }
        if count == 0 {
            return Err(no_face());
        }
        if iteration == options.iterations {
            break;
        }
        let mean: Vec<Vec3> = sum.iter().map(|s| s.map(|x| x / count as f64)).collect();
        reference = canonical(&mean).ok_or_else(no_face)?;
        if iteration >= 1 {
            weights = spread_weights(&sum, &sum_sq, count);
        }
    }
    let aligned = |i: usize| -> Option<Vec<Vec3>> {
        let (s, sim) = (shapes[i].as_ref()?, poses[i].as_ref()?);
        Some(s.iter().map(|p| unapply(sim, *p)).collect())
    };
    // α = mean of the final aligned shapes (the reference up to the last, tiny update).
    let fitted: Vec<usize> = (0..frames.len()).filter(|&i| poses[i].is_some()).collect();
    let mut mean = vec![[0.0; 3]; NUM_LANDMARKS];
    for &i in &fitted {
        for (m, a) in mean.iter_mut().zip(aligned(i).unwrap_or_default()) {
            (0..3).for_each(|k| m[k] += a[k] / fitted.len() as f64);
        }
    }
    let step = fitted
        .len()
        .div_ceil(options.max_basis_frames.max(1))
        .max(1);
    let samples: Vec<Vec<f64>> = fitted
        .iter()
        .step_by(step)
        .filter_map(|&i| aligned(i))
        .map(|a| {
            a.iter()
                .zip(&mean)
                .flat_map(|(p, m)| [p[0] - m[0], p[1] - m[1], p[2] - m[2]])
                .collect()
        })
        .collect();
    let max_k = options.max_components.max(options.min_components);
    let p = pca(&samples, SHAPE_DIM, max_k, 16, 4);
    let mut k = (1..=p.components.len())
        .find(|&k| p.explained(k) >= options.explained_variance)
        .unwrap_or(p.components.len());
    k = k.max(options.min_components).min(p.components.len());
    let model = FaceModel {
        mean: mean.iter().map(|m| m.map(|x| x as f32)).collect(),
        basis: p.components[..k]
            .iter()
            .map(|c| c.iter().map(|&x| x as f32).collect())
            .collect(),
        variances: p.variances[..k].iter().map(|&v| v as f32).collect(),
        explained: p.explained(k) as f32,
        weights: weights.iter().map(|&w| w as f32).collect(),
    };
    let fits = frames
        .iter()
        .enumerate()
        .map(|(i, frame)| {
            let mut fit = FrameFit {
                index: frame.index,
                face: frame.face,
                score: frame.score,
                usable: false,
                residual: f32::INFINITY,
                pose: Pose::default(),
                expression: vec![0.0; k],
            };
            if let (Some(sim), Some(a)) = (poses[i].as_ref(), aligned(i)) {
                fit.pose = Pose::from_similarity(sim);
                fit.expression = model.encode(&a);
                let projected = model.project(&fit.pose, &fit.expression);
                fit.residual = residual_iod(&projected, &frame.landmarks);
                fit.usable = fit.residual <= options.max_residual;
            }
            fit
        })
        .collect();
    Ok((model, fits))
}

/// Re-fit the pose of `landmarks` to `model` with expression `expression` (weighted like the
/// model fit); `None` for a degenerate or incomplete frame.
pub fn fit_pose(model: &FaceModel, landmarks: &[[f32; 3]], expression: &[f32]) -> Option<Pose> {
    if landmarks.len() != NUM_LANDMARKS {
        return None;
    }
    let dst: Vec<Vec3> = landmarks.iter().map(|p| p.map(f64::from)).collect();
    let src = model.shape(expression);
    linalg::fit_similarity(&src, &dst, &model.weights_f64()).map(|s| Pose::from_similarity(&s))
}

/// Per-frame parameters of `frames` (e.g. temporally filtered landmarks) against an already
/// fitted `model`; quality flags come from `quality` (the fit of the raw frames), the
/// residual is measured against `frames`.
pub fn refit_frames(
    model: &FaceModel,
    frames: &[FaceFrame],
    quality: &[FrameFit],
) -> Vec<FrameFit> {
    let weights = model.weights_f64();
    let mean: Vec<Vec3> = model.mean.iter().map(|p| p.map(f64::from)).collect();
    frames
        .iter()
        .zip(quality)
        .map(|(frame, q)| {
            let mut fit = q.clone();
            if !q.usable || frame.landmarks.len() != NUM_LANDMARKS {
                return fit;
            }
            let dst: Vec<Vec3> = frame.landmarks.iter().map(|p| p.map(f64::from)).collect();
            let Some(sim) = linalg::fit_similarity(&mean, &dst, &weights) else {
                fit.usable = false;
                return fit;
            };
            let aligned: Vec<Vec3> = dst.iter().map(|p| unapply(&sim, *p)).collect();
            fit.pose = Pose::from_similarity(&sim);
            fit.expression = model.encode(&aligned);
            fit.residual =
                residual_iod(&model.project(&fit.pose, &fit.expression), &frame.landmarks);
            fit
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face-like point cloud, deformed by `open` on a "mouth" subset, moved by `pose`.
    fn frame(index: u32, open: f64, pose: &Pose) -> FaceFrame {
        let s = pose.similarity();
        let landmarks = (0..NUM_LANDMARKS)
            .map(|k| {
                let a = k as f64 * 0.61;
                let mut v = [a.cos(), 1.2 * a.sin(), 0.4 * (a * 2.3).sin()];
                if k == LOWER_LIP_INNER || k % 7 == 0 {
                    v[1] += open;
                }
                apply(&s, v).map(|x| x as f32)
            })
            .collect();
        FaceFrame {
            index,
            face: true,
            score: 0.9,
            landmarks,
            detected: false,
            roi: None,
        }
    }

    #[test]
    fn recovers_relative_pose_and_expression_and_flags_missing_faces() {
        let poses: Vec<Pose> = (0..50)
            .map(|i| {
                let t = i as f32 * 0.1;
                Pose {
                    rotation: [0.2 * t.sin(), 0.3 * t.cos(), 0.1 * t],
                    scale: 100.0 + 10.0 * t,
                    translation: [300.0 + 5.0 * t, 200.0, -3.0],
                }
            })
            .collect();
        let opens: Vec<f64> = (0..50)
            .map(|i| 0.2 * (i as f64 * 0.37).sin().abs())
            .collect();
        let mut frames: Vec<FaceFrame> = (0..50)
            .map(|i| frame(i as u32, opens[i], &poses[i]))
            .collect();
        frames[20].face = false;
        frames[20].landmarks.clear();
        frames[21].score = 0.1;
        let options = FitOptions {
            min_components: 1,
            max_components: 4,
            ..FitOptions::default()
        };
        let (model, fits) = fit_model(&frames, &options).unwrap();
        assert!(!fits[20].usable && !fits[21].usable && fits[21].residual.is_infinite());
        let r0 = fits[0].pose.similarity();
        for (i, fit) in fits.iter().enumerate().filter(|(_, f)| f.usable) {
            assert!(fit.residual < 1e-4, "frame {i}: {}", fit.residual);
            // The model frame is arbitrary, but poses relative to frame 0 are not.
            let truth = |p: &Pose| p.similarity();
            let ratio = fit.pose.scale / fits[0].pose.scale;
            let want = poses[i].scale / poses[0].scale;
            assert!(
                (ratio - want).abs() < 1e-3 * want,
                "frame {i}: {ratio} vs {want}"
            );
            let rel = mul_t(&fit.pose.similarity().rotation, &r0.rotation);
            let rel_true = mul_t(&truth(&poses[i]).rotation, &truth(&poses[0]).rotation);
            for (a, b) in rel.iter().flatten().zip(rel_true.iter().flatten()) {
                assert!((a - b).abs() < 1e-3, "frame {i}: {rel:?} vs {rel_true:?}");
            }
        }
        // Mouth opening from δ alone is proportional to the planted one (model units).
        let got: Vec<f64> = fits
            .iter()
            .filter(|f| f.usable)
            .map(|f| f64::from(model.mouth_opening(&f.expression)))
            .collect();
        let unposed = Pose {
            rotation: [0.0; 3],
            scale: 1.0,
            translation: [0.0; 3],
        };
        let want: Vec<f64> = (0..50)
            .filter(|&i| fits[i].usable)
            .map(|i| {
                let l = frame(0, opens[i], &unposed).landmarks;
                let (a, b) = (l[UPPER_LIP_INNER], l[LOWER_LIP_INNER]);
                let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                f64::from((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
            })
            .collect();
        let (gm, wm) = (
            got.iter().sum::<f64>() / got.len() as f64,
            want.iter().sum::<f64>() / want.len() as f64,
        );
        let cov: f64 = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (g - gm) * (w - wm))
            .sum();
        let vg: f64 = got.iter().map(|g| (g - gm).powi(2)).sum();
        let vw: f64 = want.iter().map(|w| (w - wm).powi(2)).sum();
        let r = cov / (vg * vw).sqrt();
        assert!(r > 0.999, "r = {r}");
        let none = vec![frames[20].clone(); 3];
        assert!(matches!(
            fit_model(&none, &options),
            Err(FaceError::NoUsableFace { frames: 3, .. })
        ));
    }

    /// `a · bᵀ`.
    fn mul_t(a: &linalg::Mat3, b: &linalg::Mat3) -> linalg::Mat3 {
        let mut m = [[0.0; 3]; 3];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = (0..3).map(|k| a[r][k] * b[c][k]).sum();
            }
        }
        m
    }
}
