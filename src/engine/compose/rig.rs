//! The per-person render rig: the mesh topologies and the lower-face mask built once from the
//! fitted model, and the per-frame geometry (vertices in target pixels, mask polygon) that
//! `gpu::Compositor` draws.
//!
//! Two meshes share the 468 landmarks: `open` (mouth and eyes open, the shaded face of the
//! conditioning image) and `filled` (mouth filled, plus a ring of points pushed out beyond the
//! jaw line, so a donor's lips, teeth and chin can be warped over the whole mask). The mask
//! is a polygon from the cheeks below the nose around the jaw, pushed out over part of the
//! neck, feathered: alpha 1 on an inner polygon, falling to 0 on the outer one.

use crate::engine::face::{self, FaceModel, Pose};
use crate::gpu::{MaskVertex, MeshVertex};

type V3 = [f64; 3];

/// Jaw and chin, from the subject's right cheek (image left) to the left, at nose height.
const JAW: [usize; 19] = [
    93, 132, 58, 172, 136, 150, 149, 176, 148, 152, 377, 400, 378, 379, 365, 397, 288, 361, 323,
];
/// Under the nose, from the left alar base back to the right one (closing the polygon).
const UNDER_NOSE: [usize; 3] = [327, 2, 98];
/// Outer lip contour (mouth region for measurements).
pub const OUTER_LIPS: [usize; 20] = [
    61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37, 39, 40, 185,
];
/// How far (× distance from the mask centre) the donor ring lies beyond the jaw.
const RING: f64 = 1.4;
/// Mask polygon: (inner, outer) scale from the centre, for jaw points and under-nose points.
const JAW_MASK: (f64, f64) = (0.92, 1.18);
const CHEEK_MASK: (f64, f64) = (0.8, 1.04);
const NOSE_MASK: (f64, f64) = (0.72, 1.0);

/// Topologies of one person's mesh.
#[derive(Debug, Clone)]
pub struct FaceTopology {
    pub open: Vec<[u32; 3]>,
    pub filled: Vec<[u32; 3]>,
    /// Mask polygon landmarks in order, with their (inner, outer) scales.
    mask: Vec<(usize, (f64, f64))>,
}

impl FaceTopology {
    pub fn new(model: &FaceModel) -> Self {
        let open = face::triangulate(model);
        let mean = model.shape(&[]);
        let pts: Vec<[f64; 2]> = with_ring(&mean).iter().map(|p| [p[0], p[1]]).collect();
        let filled = face::triangulate_points(&pts);
        let mut mask: Vec<(usize, (f64, f64))> = JAW
            .iter()
            .enumerate()
            .map(|(i, &l)| {
                let side = i < 2 || i + 2 >= JAW.len();
                (l, if side { CHEEK_MASK } else { JAW_MASK })
            })
            .collect();
        mask.extend(UNDER_NOSE.iter().map(|&l| (l, NOSE_MASK)));
        Self { open, filled, mask }
    }
}

fn centre(shape: &[V3]) -> V3 {
    let mut c = [0.0; 3];
    let idx = JAW.iter().chain(UNDER_NOSE.iter());
    let n = (JAW.len() + UNDER_NOSE.len()) as f64;
    for &i in idx {
        (0..3).for_each(|k| c[k] += shape[i][k] / n);
    }
    c
}

fn scaled(c: V3, p: V3, s: f64) -> V3 {
    [
        c[0] + (p[0] - c[0]) * s,
        c[1] + (p[1] - c[1]) * s,
        c[2] + (p[2] - c[2]) * s,
    ]
}

/// The shape's 468 points followed by the ring beyond the jaw.
pub fn with_ring(shape: &[V3]) -> Vec<V3> {
    let c = centre(shape);
    let mut out = shape.to_vec();
    out.extend(JAW.iter().map(|&i| scaled(c, shape[i], RING)));
    out
}

/// Camera-space normals of the posed shape (ring points take their jaw point's normal).
fn normals(posed: &[V3], topo: &[[u32; 3]]) -> Vec<V3> {
    let mut n = face::vertex_normals(posed, topo);
    n.truncate(face::NUM_LANDMARKS);
    for &i in &JAW {
        n.push(n.get(i).copied().unwrap_or([0.0, 0.0, -1.0]));
    }
    n
}

/// One frame's posed shape (with the ring) and normals.
#[derive(Debug, Clone)]
pub struct Posed {
    /// Model space, with ring.
    pub model: Vec<V3>,
    /// Target pixels, with ring.
    pub pixels: Vec<V3>,
    pub normals: Vec<V3>,
}

impl Posed {
    pub fn new(
        model: &FaceModel,
        topology: &FaceTopology,
        pose: &Pose,
        expression: &[f32],
    ) -> Self {
        let m = with_ring(&model.shape(expression));
        let pixels: Vec<V3> = m.iter().map(|&v| pose.apply(v)).collect();
        let n = normals(&pixels[..face::NUM_LANDMARKS], &topology.open);
        Self {
            model: m,
            pixels,
            normals: n,
        }
    }
}

/// The feathered mask covering the lower face of both the target and the background
/// (so no lips of the background show when the target's mouth is smaller), posed by `pose`.
pub fn mask_geometry(
    topology: &FaceTopology,
    target: &Posed,
    background: Option<&Posed>,
    pose: &Pose,
) -> (Vec<MaskVertex>, Vec<[u32; 3]>) {
    let c = centre(&target.model);
    let farther = |i: usize| -> V3 {
        let t = target.model[i];
        match background {
            Some(b) => {
                let bp = b.model[i];
                let d = |p: V3| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2);
                if d(bp) > d(t) {
                    bp
                } else {
                    t
                }
            }
            None => t,
        }
    };
    let to_px = |v: V3| {
        let p = pose.apply(v);
        [p[0] as f32, p[1] as f32]
    };
    let n = topology.mask.len() as u32;
    let mut verts = vec![MaskVertex {
        pos: to_px(c),
        alpha: 1.0,
    }];
    for &(l, (inner, _)) in &topology.mask {
        verts.push(MaskVertex {
            pos: to_px(scaled(c, farther(l), inner)),
            alpha: 1.0,
        });
    }
    for &(l, (_, outer)) in &topology.mask {
        verts.push(MaskVertex {
            pos: to_px(scaled(c, farther(l), outer)),
            alpha: 0.0,
        });
    }
    let mut tris = Vec::with_capacity(3 * n as usize);
    for i in 0..n {
        let j = (i + 1) % n;
        let (ii, ij) = (1 + i, 1 + j);
        let (oi, oj) = (1 + n + i, 1 + n + j);
        tris.push([0, ii, ij]);
        tris.push([ii, oi, oj]);
        tris.push([ii, oj, ij]);
    }
    (verts, tris)
}

/// Vertices of the shaded mesh (`topology.open`, 468 points).
pub fn shaded_vertices(target: &Posed, albedo: &[[f32; 3]]) -> Vec<MeshVertex> {
    (0..face::NUM_LANDMARKS)
        .map(|i| MeshVertex {
            pos: target.pixels[i].map(|x| x as f32),
            normal: target.normals[i].map(|x| x as f32),
            albedo: albedo.get(i).copied().unwrap_or([0.5; 3]),
            uv: [0.0; 2],
            gain: [1.0; 3],
        })
        .collect()
}

/// Lighting of one frame for the transfer gain: γ per channel.
pub type Gamma = [f32; face::SH_COEFFS];

fn shade(gamma: &Gamma, c: usize, n: V3) -> f64 {
    let y = face::sh_basis(n);
    (0..9).map(|k| f64::from(gamma[9 * c + k]) * y[k]).sum()
}

/// Vertices of the transfer mesh (`topology.filled`): target positions, donor image
/// coordinates (normalized to the donor crop `origin`, `size`), and the ratio of the
/// target's to the donor's shading per channel (so the donor's lips take the target light).
pub fn transfer_vertices(
    target: &Posed,
    donor: &Posed,
    lights: Option<(&Gamma, &Gamma)>,
    origin: [f32; 2],
    size: [u32; 2],
) -> Vec<MeshVertex> {
    (0..target.pixels.len())
        .map(|i| {
            let d = donor.pixels[i];
            let gain = match lights {
                Some((gt, gd)) => [0, 1, 2].map(|c| {
                    let (a, b) = (
                        shade(gt, c, target.normals[i]),
                        shade(gd, c, donor.normals[i]),
                    );
                    if b > 1e-3 {
                        (a / b).clamp(0.6, 1.6) as f32
                    } else {
                        1.0
                    }
                }),
                None => [1.0; 3],
            };
            MeshVertex {
                pos: target.pixels[i].map(|x| x as f32),
                normal: target.normals[i].map(|x| x as f32),
                albedo: [0.5; 3],
                uv: [
                    (d[0] as f32 - origin[0]) / size[0].max(1) as f32,
                    (d[1] as f32 - origin[1]) / size[1].max(1) as f32,
                ],
                gain,
            }
        })
        .collect()
}

/// Pixel box `[x0, y0, x1, y1]` around `pts`, grown by `margin` (× the box size), clamped to
/// the frame; `None` when it is empty.
pub fn bounds(
    pts: impl Iterator<Item = [f64; 2]>,
    margin: f64,
    w: u32,
    h: u32,
) -> Option<[u32; 4]> {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in pts {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if lo[0] > hi[0] {
        return None;
    }
    let (mx, my) = ((hi[0] - lo[0]) * margin, (hi[1] - lo[1]) * margin);
    let x0 = (lo[0] - mx).floor().clamp(0.0, f64::from(w)) as u32;
    let y0 = (lo[1] - my).floor().clamp(0.0, f64::from(h)) as u32;
    let x1 = (hi[0] + mx).ceil().clamp(0.0, f64::from(w)) as u32;
    let y1 = (hi[1] + my).ceil().clamp(0.0, f64::from(h)) as u32;
    (x1 > x0 && y1 > y0).then_some([x0, y0, x1, y1])
}
