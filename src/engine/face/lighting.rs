//! Reflectance β (a per-vertex RGB albedo, constant per video) and illumination γ (27
//! spherical-harmonic coefficients per frame: 9 per colour channel) fitted to the pixels
//! under the landmarks, as in sec. 3.2 (Lambertian surface, distant light, SH bands 0–2).
//!
//! Colour model (renderers must use the same): a vertex with albedo `β` and unit normal `n`
//! in camera space (x right, y down, z away from the camera; visible normals have n.z < 0)
//! has colour `β_c · Σ_k γ[9c + k] · Y_k(n)` for channel c ∈ {R, G, B}, in `[0, 1]`, with
//! `Y = [1, x, y, z, xy, xz, yz, x² − y², 3z² − 1]` ([`sh_basis`]; the usual SH constants and
//! the Lambertian convolution factors are absorbed into γ). β is estimated from frontal
//! frames by alternating least squares with γ; β and γ are defined up to a scale per
//! channel, fixed by making the mean albedo equal the mean observed colour.

use super::fit::FaceModel;
use super::linalg::{self, Vec3};
use super::warp::RgbView;

pub const SH_COEFFS: usize = 27;

/// The 9 SH basis values at unit normal `n` (see the module doc).
pub fn sh_basis(n: Vec3) -> [f64; 9] {
    let [x, y, z] = n;
    [
        1.0,
        x,
        y,
        z,
        x * y,
        x * z,
        y * z,
        x * x - y * y,
        3.0 * z * z - 1.0,
    ]
}

/// Unit vertex normals of `shape` (model or camera space) from `triangles` (oriented as
/// [`super::mesh::triangulate`] gives them), pointing towards the camera (−z) for a frontal
/// face; zero for a vertex in no triangle.
pub fn vertex_normals(shape: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![[0.0; 3]; shape.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| i as usize);
        let (Some(pa), Some(pb), Some(pc)) = (shape.get(a), shape.get(b), shape.get(c)) else {
            continue;
        };
        // Area-weighted face normal; triangles are positive in (x, y) with y down, so the
        // cross product points away from the camera: negate it.
        let f = linalg::cross(linalg::sub(*pb, *pa), linalg::sub(*pc, *pa));
        for v in [a, b, c] {
            (0..3).for_each(|k| n[v][k] -= f[k]);
        }
    }
    n.into_iter()
        .map(|v| linalg::normalize(v).unwrap_or([0.0; 3]))
        .collect()
}

/// Bilinear RGB in `[0, 1]` at the source-pixel position `(x, y)` (pixel centres at .5, as
/// the landmarks); `None` outside the picture.
pub fn sample_rgb(img: &RgbView, x: f32, y: f32) -> Option<[f32; 3]> {
    let (fx, fy) = (x - 0.5, y - 0.5);
    let (w, h) = (img.width as f32, img.height as f32);
    if !(fx >= 0.0 && fy >= 0.0 && fx <= w - 1.0 && fy <= h - 1.0) {
        return None;
    }
    let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
    let (x1, y1) = (
        (x0 + 1).min(img.width as usize - 1),
        (y0 + 1).min(img.height as usize - 1),
    );
    let (ax, ay) = (fx - x0 as f32, fy - y0 as f32);
    let px = |xx: usize, yy: usize, c: usize| -> Option<f32> {
        img.data
            .get(yy * img.stride + xx * 3 + c)
            .map(|&v| f32::from(v) / 255.0)
    };
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let top = px(x0, y0, c)? * (1.0 - ax) + px(x1, y0, c)? * ax;
        let bottom = px(x0, y1, c)? * (1.0 - ax) + px(x1, y1, c)? * ax;
        *o = top * (1.0 - ay) + bottom * ay;
    }
    Some(out)
}

/// What one frame shows of the face: colour under each vertex (`None` outside the picture)
/// and the vertex normals in camera space.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub colors: Vec<Option<[f32; 3]>>,
    pub normals: Vec<Vec3>,
}

impl Observation {
    /// The observation of `model` at `pose`/`expression` in the picture `img`.
    pub fn new(
        img: &RgbView,
        model: &FaceModel,
        triangles: &[[u32; 3]],
        pose: &super::fit::Pose,
        expression: &[f32],
    ) -> Self {
        let shape = model.shape(expression);
        let sim = pose.similarity();
        let normals = vertex_normals(&shape, triangles)
            .into_iter()
            .map(|n| linalg::mat_vec(&sim.rotation, n))
            .collect();
        let colors = model
            .project(pose, expression)
            .iter()
            .map(|p| sample_rgb(img, p[0], p[1]))
            .collect();
        Self { colors, normals }
    }

    /// Per-vertex weight: visible (facing the camera) and inside the picture.
    fn weight(&self, v: usize) -> f64 {
        match self.colors.get(v) {
            Some(Some(_)) => (-self.normals[v][2]).max(0.0),
            _ => 0.0,
        }
    }
}

/// β and per-frame γ with the mean absolute colour error of the fit per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Lighting {
    /// β: RGB albedo per vertex.
    pub albedo: Vec<[f32; 3]>,
    /// γ per frame (`None` where the frame had no observation).
    pub gamma: Vec<Option<[f32; SH_COEFFS]>>,
    /// Mean absolute difference (in `[0, 1]` units) between model and pixel colours over the
    /// visible vertices, per frame (`f32::INFINITY` without γ).
    pub error: Vec<f32>,
}

/// Fit β on the `frontal` observations and γ on all of them.
pub fn fit_lighting(obs: &[Option<Observation>], frontal: &[bool]) -> Option<Lighting> {
    let front: Vec<&Observation> = obs
        .iter()
        .zip(frontal)
        .filter_map(|(o, &f)| o.as_ref().filter(|_| f))
        .collect();
    let albedo = fit_albedo(&front)?;
    let mut gamma = Vec::with_capacity(obs.len());
    let mut error = Vec::with_capacity(obs.len());
    for o in obs {
        let (g, e) = o
            .as_ref()
            .map_or((None, f32::INFINITY), |o| gamma_of(&albedo, o));
        gamma.push(g);
        error.push(e);
    }
    Some(Lighting {
        albedo: albedo_f32(&albedo),
        gamma,
        error,
    })
}

/// β from frontal observations `front` (alternating least squares with their γ, scale fixed
/// by the mean observed colour); `None` without any.
pub fn fit_albedo(front: &[&Observation]) -> Option<Vec<[f64; 3]>> {
    let n = front.first()?.colors.len();
    // Start from the mean colour (flat shading), then alternate γ and β.
    let mut albedo = vec![[0.5f64; 3]; n];
    for (v, a) in albedo.iter_mut().enumerate() {
        let (mut s, mut w) = ([0.0; 3], 0.0);
        for o in front {
            let wv = o.weight(v);
            if let Some(Some(c)) = o.colors.get(v) {
                (0..3).for_each(|k| s[k] += wv * f64::from(c[k]));
                w += wv;
            }
        }
        if w > 0.0 {
            *a = s.map(|x| x / w);
        }
    }
    let target = mean_color(front);
    for _ in 0..4 {
        let gammas: Vec<[f64; SH_COEFFS]> = front.iter().map(|o| solve_gamma(&albedo, o)).collect();
        for (v, a) in albedo.iter_mut().enumerate() {
            for c in 0..3 {
                let (mut num, mut den) = (0.0, 0.0);
                for (o, g) in front.iter().zip(&gammas) {
                    let Some(Some(col)) = o.colors.get(v) else {
                        continue;
                    };
                    let s = shading(g, c, o.normals[v]);
                    let w = o.weight(v);
                    num += w * s * f64::from(col[c]);
                    den += w * s * s;
                }
                if den > 1e-12 {
                    a[c] = num / den;
                }
            }
        }
        // Fix the scale: mean albedo = mean observed colour, per channel.
        for c in 0..3 {
            let m = albedo.iter().map(|a| a[c]).sum::<f64>() / n as f64;
            if m > 1e-9 {
                albedo.iter_mut().for_each(|a| a[c] *= target[c] / m);
            }
        }
    }
    Some(albedo)
}

/// γ of one observed frame under albedo β, and the frame's colour error.
pub fn gamma_of(albedo: &[[f64; 3]], o: &Observation) -> (Option<[f32; SH_COEFFS]>, f32) {
    let g = solve_gamma(albedo, o);
    (Some(g.map(|x| x as f32)), color_error(albedo, &g, o) as f32)
}

/// β as stored.
pub fn albedo_f32(albedo: &[[f64; 3]]) -> Vec<[f32; 3]> {
    albedo.iter().map(|a| a.map(|x| x as f32)).collect()
}

fn mean_color(obs: &[&Observation]) -> [f64; 3] {
    let (mut s, mut w) = ([0.0; 3], 0.0);
    for o in obs {
        for (v, c) in o.colors.iter().enumerate() {
            if let Some(c) = c {
                let wv = o.weight(v);
                (0..3).for_each(|k| s[k] += wv * f64::from(c[k]));
                w += wv;
            }
        }
    }
    s.map(|x| x / w.max(1e-12))
}

/// Σ_k γ[9c + k] Y_k(n).
pub fn shading(gamma: &[f64; SH_COEFFS], channel: usize, n: Vec3) -> f64 {
    let y = sh_basis(n);
    (0..9).map(|k| gamma[9 * channel + k] * y[k]).sum()
}

/// Least-squares γ of one frame given β (9 unknowns per channel; a small ridge keeps the
/// higher bands bounded when few normals are visible).
fn solve_gamma(albedo: &[[f64; 3]], o: &Observation) -> [f64; SH_COEFFS] {
    let mut out = [0.0; SH_COEFFS];
    for c in 0..3 {
        let mut a = [0.0; 81];
        let mut b = [0.0; 9];
        for (v, col) in o.colors.iter().enumerate() {
            let Some(col) = col else { continue };
            let w = o.weight(v);
            if w <= 0.0 {
                continue;
            }
            let y = sh_basis(o.normals[v]).map(|x| x * albedo[v][c]);
            for i in 0..9 {
                b[i] += w * y[i] * f64::from(col[c]);
                for j in 0..9 {
                    a[i * 9 + j] += w * y[i] * y[j];
                }
            }
        }
        let ridge = 1e-4 * (0..9).map(|i| a[i * 9 + i]).sum::<f64>() / 9.0 + 1e-12;
        (0..9).for_each(|i| a[i * 9 + i] += ridge);
        let x = solve9(a, b);
        out[9 * c..9 * c + 9].copy_from_slice(&x);
    }
    out
}

/// Gaussian elimination with partial pivoting (the matrix is symmetric positive definite).
fn solve9(mut a: [f64; 81], mut b: [f64; 9]) -> [f64; 9] {
    for col in 0..9 {
        let p = (col..9)
            .max_by(|&i, &j| a[i * 9 + col].abs().total_cmp(&a[j * 9 + col].abs()))
            .unwrap_or(col);
        if a[p * 9 + col].abs() < 1e-300 {
            continue;
        }
        for k in 0..9 {
            a.swap(col * 9 + k, p * 9 + k);
        }
        b.swap(col, p);
        for r in col + 1..9 {
            let f = a[r * 9 + col] / a[col * 9 + col];
            for k in col..9 {
                a[r * 9 + k] -= f * a[col * 9 + k];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 9];
    for r in (0..9).rev() {
        let s: f64 = (r + 1..9).map(|k| a[r * 9 + k] * x[k]).sum();
        let d = a[r * 9 + r];
        x[r] = if d.abs() < 1e-300 {
            0.0
        } else {
            (b[r] - s) / d
        };
    }
    x
}

/// Mean absolute colour error over visible vertices and channels.
fn color_error(albedo: &[[f64; 3]], g: &[f64; SH_COEFFS], o: &Observation) -> f64 {
    let (mut e, mut n) = (0.0, 0usize);
    for (v, col) in o.colors.iter().enumerate() {
        let Some(col) = col else { continue };
        if o.weight(v) <= 0.0 {
            continue;
        }
        for c in 0..3 {
            e += (albedo[v][c] * shading(g, c, o.normals[v]) - f64::from(col[c])).abs();
            n += 1;
        }
    }
    if n == 0 {
        f64::INFINITY
    } else {
        e / n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_synthetic_shading() {
        // Vertices on the camera-facing hemisphere, albedo varying, light from the upper left.
        let normals: Vec<Vec3> = (0..300)
            .map(|i| {
                let (a, b) = (i as f64 * 0.37, (i as f64 * 0.11).sin() * 1.2);
                linalg::normalize([a.cos() * b.sin(), a.sin() * b.sin(), -b.cos().abs() - 0.2])
                    .unwrap()
            })
            .collect();
        let albedo: Vec<[f64; 3]> = (0..300)
            .map(|i| {
                let t = (i as f64 * 0.7).sin() * 0.2;
                [0.6 + t, 0.45 + t, 0.35 + t]
            })
            .collect();
        let mut gamma = [0.0; SH_COEFFS];
        for c in 0..3 {
            gamma[9 * c] = 0.8;
            gamma[9 * c + 1] = -0.2;
            gamma[9 * c + 2] = -0.15;
            gamma[9 * c + 3] = -0.3;
        }
        let obs: Vec<Option<Observation>> = (0..5)
            .map(|f| {
                let mut g = gamma;
                g[1] += 0.05 * f as f64; // the light moves a little
                Some(Observation {
                    colors: (0..300)
                        .map(|v| {
                            Some(
                                [0, 1, 2]
                                    .map(|c| (albedo[v][c] * shading(&g, c, normals[v])) as f32),
                            )
                        })
                        .collect(),
                    normals: normals.clone(),
                })
            })
            .collect();
        let fit = fit_lighting(&obs, &[true; 5]).unwrap();
        let worst = fit.error.iter().copied().fold(0.0, f32::max);
        assert!(worst < 2e-3, "error {worst}");
        assert!(fit.gamma.iter().all(|g| g.is_some()));
        let none = fit_lighting(&[None, None], &[true, true]);
        assert!(none.is_none());
    }

    #[test]
    fn samples_pixels_bilinearly_at_pixel_centres() {
        let data = [0u8, 0, 0, 255, 255, 255, 0, 0, 0, 255, 255, 255];
        let img = RgbView::packed(2, 2, &data).unwrap();
        assert_eq!(sample_rgb(&img, 0.5, 0.5), Some([0.0; 3]));
        assert_eq!(sample_rgb(&img, 1.5, 0.5), Some([1.0; 3]));
        assert_eq!(sample_rgb(&img, 1.0, 1.0), Some([0.5; 3]));
        assert_eq!(sample_rgb(&img, 0.2, 0.5), None);
    }
}
