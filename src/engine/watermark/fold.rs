//! The detector's view of a frame for the version-2 and -3 marks: luma sampled at half-cell steps for
//! every scale hypothesis of [`super::sync`], high-passed, normalized by its local RMS and
//! folded modulo the v3 tile period into one tile per scale (the v2 tile is its quadrants' sum).
//!
//! This is the detector's hot loop (every frame of `retake verify`, ~600 k samples a frame at
//! 512²), so the scales are folded in parallel, each worker thread reuses its buffers across
//! scales and frames, and the cell-spaced box means are direct sums over contiguous rows (the
//! vertical pass adds whole rows, so it vectorizes). The unit tests check the fast box mean
//! against its definition.
//!
//! Must not search or decide: pixels in, folded tiles out.

use std::cell::RefCell;

use rayon::prelude::*;

use super::sync::{cell_size, luma, Integral, FOLDED, FOLD_VALUES, MIN_SAMPLED_SIDE, TS3};

/// Floor of the local RMS (8-bit levels).
const RMS_FLOOR: f32 = 0.5;
/// Residuals below this (8-bit levels) are float rounding, not signal.
const DEAD_ZONE: f32 = 1e-3;
/// Normalized residuals are clipped to ±this.
const CLIP: f32 = 3.0;

/// Buffers of one scale's fold, kept per worker thread between scales and frames (a 512²
/// frame needs about 1 MB of them; allocating them anew per scale cost page faults).
#[derive(Default)]
struct Scratch {
    xs: Vec<f64>,
    ys: Vec<f64>,
    ex: Vec<f64>,
    ey: Vec<f64>,
    lattice: Vec<f64>,
    samples: Vec<f32>,
    mean: Vec<f32>,
    squares: Vec<f32>,
    energy: Vec<f32>,
    rows: Vec<f32>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Sample positions along one axis for cell size `c`: centres of cell-sized boxes at half-cell
/// steps, placed symmetrically about the frame's centre (so a scale error drifts least).
fn sample_centres(pixels: usize, c: f64, out: &mut Vec<f64>) {
    out.clear();
    let step = c / 2.0;
    if (pixels as f64) < c {
        return;
    }
    let count = ((pixels as f64 - c) / step).floor() as usize + 1;
    let first = pixels as f64 / 2.0 - (count - 1) as f64 * step / 2.0;
    out.extend((0..count).map(|i| first + i as f64 * step));
}

/// The detector's folded tiles of one frame: for every scale hypothesis, [`FOLD_VALUES`]
/// sums of normalized residuals modulo the v3 period (scale-major). `None` when the frame is too small.
pub(crate) fn fold_frame(rgba: &[u8], width: u32, height: u32) -> Option<Vec<f32>> {
    if width.min(height) < MIN_SAMPLED_SIDE {
        return None;
    }
    let (w, h) = (width as usize, height as usize);
    let integral = Integral::new(&luma(rgba), w, h);
    let short = w.min(h) as f64;
    let mut out = vec![0f32; FOLDED];
    out.par_chunks_exact_mut(FOLD_VALUES)
        .enumerate()
        .for_each(|(k, tile)| {
            SCRATCH.with(|s| {
                fold_scale(
                    &integral,
                    w,
                    h,
                    cell_size(k, short),
                    tile,
                    &mut s.borrow_mut(),
                )
            });
        });
    Some(out)
}

/// One scale's tile: box means of cell size `c` at half-cell steps, folded into `tile`.
fn fold_scale(integral: &Integral, w: usize, h: usize, c: f64, tile: &mut [f32], s: &mut Scratch) {
    if c < 1.5 {
        return;
    }
    sample_centres(w, c, &mut s.xs);
    sample_centres(h, c, &mut s.ys);
    let (nx, ny) = (s.xs.len(), s.ys.len());
    if nx < 5 || ny < 5 {
        return;
    }
    // Box edges lie on a lattice of half-cell steps: box (i, j) spans lattice points
    // i..i+2 and j..j+2, so the table is read once per lattice point.
    let half = c / 2.0;
    let (x0, y0) = (s.xs[0] - half, s.ys[0] - half);
    s.ex.clear();
    s.ex.extend((0..nx + 2).map(|i| x0 + i as f64 * half));
    s.ey.clear();
    s.ey.extend((0..ny + 2).map(|j| y0 + j as f64 * half));
    integral.lattice_into(&s.ex, &s.ey, &mut s.lattice);
    let lw = nx + 2;
    let area = c * c;
    let l = &s.lattice;
    s.samples.clear();
    for j in 0..ny {
        let (top, bottom) = (&l[j * lw..(j + 1) * lw], &l[(j + 2) * lw..(j + 3) * lw]);
        s.samples.extend(
            (0..nx).map(|i| ((bottom[i + 2] - top[i + 2] - bottom[i] + top[i]) / area) as f32),
        );
    }
    fold_residual(s, nx, ny, tile);
}

/// High-pass (sample minus its cell-spaced 3×3 mean), normalize by the cell-spaced 5×5 RMS,
/// clip, and add into the tile modulo [`TS3`].
fn fold_residual(s: &mut Scratch, nx: usize, ny: usize, tile: &mut [f32]) {
    cell_box_mean(&s.samples, nx, ny, 1, &mut s.rows, &mut s.mean);
    // The residual replaces the samples.
    for (v, m) in s.samples.iter_mut().zip(&s.mean) {
        *v -= m;
    }
    s.squares.clear();
    s.squares.extend(s.samples.iter().map(|v| v * v));
    cell_box_mean(&s.squares, nx, ny, 2, &mut s.rows, &mut s.energy);
    for (r, &e) in s.samples.iter_mut().zip(&s.energy) {
        // Float rounding of a flat area is no residual.
        *r = if r.abs() < DEAD_ZONE {
            0.0
        } else {
            let sigma = (e + RMS_FLOOR * RMS_FLOOR).sqrt();
            (*r / sigma).clamp(-CLIP, CLIP) / sigma
        };
    }
    for (j, row) in s.samples.chunks_exact(nx).enumerate() {
        let t = &mut tile[(j % TS3) * TS3..(j % TS3 + 1) * TS3];
        for chunk in row.chunks(TS3) {
            for (a, &v) in t.iter_mut().zip(chunk) {
                *a += v;
            }
        }
    }
}

/// Into `out`, the mean over the cell-spaced `(2k+1)²` neighbourhood of every sample (offsets
/// of 2 samples, clamped to the grid): along rows, then by adding whole rows.
fn cell_box_mean(
    v: &[f32],
    nx: usize,
    ny: usize,
    k: usize,
    rows: &mut Vec<f32>,
    out: &mut Vec<f32>,
) {
    rows.clear();
    rows.resize(nx * ny, 0.0);
    for (src, dst) in v.chunks_exact(nx).zip(rows.chunks_exact_mut(nx)) {
        row_box_mean(src, dst, k);
    }
    out.clear();
    out.resize(nx * ny, 0.0);
    for (j, dst) in out.chunks_exact_mut(nx).enumerate() {
        let below = k.min(j / 2);
        let above = k.min((ny - 1 - j) / 2);
        for t in (j - 2 * below..=j + 2 * above).step_by(2) {
            for (d, &x) in dst.iter_mut().zip(&rows[t * nx..(t + 1) * nx]) {
                *d += x;
            }
        }
        let inv = 1.0 / (below + above + 1) as f32;
        for d in dst.iter_mut() {
            *d *= inv;
        }
    }
}

/// One row of [`cell_box_mean`]: the mean of `src[i - 2t]..=src[i + 2t]` (every other value,
/// `t ≤ k`, clamped to the row) for every `i`.
fn row_box_mean(src: &[f32], dst: &mut [f32], k: usize) {
    let n = src.len();
    let edge = |i: usize| {
        let lo = i - 2 * k.min(i / 2);
        let hi = i + 2 * k.min((n - 1 - i) / 2);
        let sum: f32 = src[lo..=hi].iter().step_by(2).sum();
        sum / ((hi - lo) / 2 + 1) as f32
    };
    if n <= 4 * k {
        for (i, d) in dst.iter_mut().enumerate() {
            *d = edge(i);
        }
        return;
    }
    let (a, b) = (2 * k, n - 2 * k);
    for i in (0..a).chain(b..n) {
        dst[i] = edge(i);
    }
    let inner = &mut dst[a..b];
    inner.fill(0.0);
    for t in 0..=2 * k {
        let shifted = &src[2 * t..2 * t + (b - a)];
        for (d, &x) in inner.iter_mut().zip(shifted) {
            *d += x;
        }
    }
    let inv = 1.0 / (2 * k + 1) as f32;
    for d in inner.iter_mut() {
        *d *= inv;
    }
}

#[cfg(test)]
mod tests {
    use super::super::prng::SplitMix64;
    use super::super::sync::search;
    use super::super::testutil::synthetic_frame;
    use super::*;

    /// [`cell_box_mean`] by its definition.
    fn box_mean_by_definition(v: &[f32], nx: usize, ny: usize, k: usize) -> Vec<f32> {
        let near = |i: usize, n: usize| {
            (0..n)
                .filter(move |&t| t % 2 == i % 2 && t.abs_diff(i) <= 2 * k)
                .collect::<Vec<_>>()
        };
        let mut out = vec![0f32; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let (cols, rows) = (near(i, nx), near(j, ny));
                // Clamping is per axis: the row's own count times the column's.
                let sum: f64 = rows
                    .iter()
                    .flat_map(|&b| cols.iter().map(move |&a| f64::from(v[b * nx + a])))
                    .sum();
                out[j * nx + i] = (sum / (cols.len() * rows.len()) as f64) as f32;
            }
        }
        out
    }

    #[test]
    fn box_mean_matches_its_definition() {
        let mut rng = SplitMix64::new(17);
        let (mut rows, mut out) = (Vec::new(), Vec::new());
        for (nx, ny) in [(1, 1), (2, 7), (5, 5), (8, 3), (9, 11), (13, 4), (40, 33)] {
            let v: Vec<f32> = (0..nx * ny)
                .map(|_| (rng.next_u64() % 2000) as f32 / 7.0 - 100.0)
                .collect();
            for k in [1, 2] {
                cell_box_mean(&v, nx, ny, k, &mut rows, &mut out);
                let want = box_mean_by_definition(&v, nx, ny, k);
                for (i, (a, b)) in out.iter().zip(&want).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-4 * b.abs().max(1.0),
                        "{nx}×{ny} k{k} @{i}: {a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn folding_in_parallel_gives_the_same_tiles_as_one_thread() {
        let (w, h) = (300u32, 200u32);
        let frame = synthetic_frame(w, h, 5);
        let parallel = fold_frame(&frame, w, h).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let single = pool.install(|| fold_frame(&frame, w, h)).unwrap();
        assert_eq!(parallel, single);
        assert!(parallel.iter().any(|v| v.abs() > 1e-3));
    }

    #[test]
    fn flat_and_tiny_frames_give_no_score() {
        let flat = vec![200u8; 320 * 240 * 4];
        let tiles = fold_frame(&flat, 320, 240).unwrap();
        assert!(tiles.iter().all(|v| v.abs() < 1e-3));
        assert_eq!(search(&tiles).1, 0.0);
        assert!(fold_frame(&[0u8; 63 * 63 * 4], 63, 63).is_none());
        let host = synthetic_frame(320, 240, 9);
        let z = search(&fold_frame(&host, 320, 240).unwrap()).1;
        assert!(z < 6.0, "unmarked best score {z}");
    }
}
