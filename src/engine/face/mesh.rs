//! Triangles for the 468 landmarks: a Delaunay triangulation (Bowyer–Watson) of the frontal
//! mean shape's (x, y), with the triangles inside the inner-lip contour and the two eye
//! contours removed so the mouth and eyes stay open. MediaPipe's wheel ships no triangles.

use super::fit::FaceModel;

/// Inner-lip contour of MediaPipe's face mesh, in order around the mouth.
pub const INNER_LIPS: [usize; 20] = [
    78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191,
];
/// The subject's right eye contour (image left), in order.
pub const RIGHT_EYE: [usize; 16] = [
    33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246,
];
/// The subject's left eye contour (image right), in order.
pub const LEFT_EYE: [usize; 16] = [
    263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466,
];

/// Counter-clockwise (in x right, y down: clockwise on screen) triangles of `model`'s mean.
pub fn triangulate(model: &FaceModel) -> Vec<[u32; 3]> {
    let pts: Vec<[f64; 2]> = model
        .mean
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let holes: Vec<Vec<[f64; 2]>> = [&INNER_LIPS[..], &RIGHT_EYE[..], &LEFT_EYE[..]]
        .iter()
        .map(|c| c.iter().filter_map(|&i| pts.get(i).copied()).collect())
        .collect();
    delaunay(&pts)
        .into_iter()
        .filter(|t| {
            let c = centroid(&pts, t);
            !holes.iter().any(|h| inside(h, c))
        })
        .map(|t| t.map(|i| i as u32))
        .collect()
}

/// Delaunay triangles of arbitrary 2D points (positively oriented in x right, y down).
pub fn triangulate_points(pts: &[[f64; 2]]) -> Vec<[u32; 3]> {
    delaunay(pts)
        .into_iter()
        .map(|t| t.map(|i| i as u32))
        .collect()
}

fn centroid(p: &[[f64; 2]], t: &[usize; 3]) -> [f64; 2] {
    let [a, b, c] = t.map(|i| p[i]);
    [(a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0]
}

/// Point in polygon (even–odd rule).
fn inside(poly: &[[f64; 2]], q: [f64; 2]) -> bool {
    let mut c = false;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        if (a[1] > q[1]) != (b[1] > q[1]) {
            let x = a[0] + (q[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if q[0] < x {
                c = !c;
            }
        }
    }
    c
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether `d` lies strictly inside the circumcircle of the positively oriented `a b c`.
pub(crate) fn in_circle(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (ax, ay) = (a[0] - d[0], a[1] - d[1]);
    let (bx, by) = (b[0] - d[0], b[1] - d[1]);
    let (cx, cy) = (c[0] - d[0], c[1] - d[1]);
    let det = (ax * ax + ay * ay) * (bx * cy - cx * by) - (bx * bx + by * by) * (ax * cy - cx * ay)
        + (cx * cx + cy * cy) * (ax * by - bx * ay);
    det > 1e-12
}

/// Bowyer–Watson Delaunay triangulation of `pts`; triangles positively oriented.
pub(crate) fn delaunay(pts: &[[f64; 2]]) -> Vec<[usize; 3]> {
    let n = pts.len();
    if n < 3 {
        return Vec::new();
    }
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in pts {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9) * 20.0;
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let mut all = pts.to_vec();
    all.push([mid[0] - span, mid[1] - span]);
    all.push([mid[0] + span, mid[1] - span]);
    all.push([mid[0], mid[1] + span]);
    let fix = |t: [usize; 3], p: &[[f64; 2]]| {
        if orient(p[t[0]], p[t[1]], p[t[2]]) < 0.0 {
            [t[0], t[2], t[1]]
        } else {
            t
        }
    };
    let mut tris = vec![fix([n, n + 1, n + 2], &all)];
    for i in 0..n {
        let p = all[i];
        let (bad, keep): (Vec<[usize; 3]>, Vec<[usize; 3]>) = tris
            .into_iter()
            .partition(|t| in_circle(all[t[0]], all[t[1]], all[t[2]], p));
        tris = keep;
        // The boundary of the cavity: edges of bad triangles not shared by two of them.
        let mut edges: Vec<[usize; 2]> = Vec::new();
        for t in &bad {
            for e in [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]] {
                if let Some(k) = edges.iter().position(|f| f[0] == e[1] && f[1] == e[0]) {
                    edges.swap_remove(k);
                } else {
                    edges.push(e);
                }
            }
        }
        for e in edges {
            if orient(all[e[0]], all[e[1]], p).abs() > 1e-15 {
                tris.push(fix([e[0], e[1], i], &all));
            }
        }
    }
    tris.retain(|t| t.iter().all(|&v| v < n));
    tris
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delaunay_of_a_grid_is_complete_and_empty_circled() {
        let pts: Vec<[f64; 2]> = (0..60)
            .map(|i| {
                let (x, y) = ((i % 8) as f64, (i / 8) as f64);
                [
                    x + 0.01 * (i as f64 * 1.7).sin(),
                    y + 0.01 * (i as f64 * 2.3).cos(),
                ]
            })
            .collect();
        let tris = delaunay(&pts);
        let area: f64 = tris
            .iter()
            .map(|t| orient(pts[t[0]], pts[t[1]], pts[t[2]]) / 2.0)
            .sum();
        // A jittered 8 × 7.5 grid: the hull area is close to 7 × 6.5 (last row partial).
        assert!(tris
            .iter()
            .all(|t| orient(pts[t[0]], pts[t[1]], pts[t[2]]) > 0.0));
        for t in &tris {
            for (i, p) in pts.iter().enumerate() {
                if !t.contains(&i) {
                    assert!(!in_circle(pts[t[0]], pts[t[1]], pts[t[2]], *p), "{t:?} {i}");
                }
            }
        }
        assert!(area > 6.9 * 6.0 && area < 7.1 * 7.1, "{area}");
        assert!((0..60).all(|i| tris.iter().any(|t| t.contains(&i))));
    }

    #[test]
    fn inside_follows_the_even_odd_rule() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(inside(&sq, [0.5, 0.5]));
        assert!(!inside(&sq, [1.5, 0.5]));
    }
}
