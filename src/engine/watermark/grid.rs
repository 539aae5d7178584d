//! The shared grid and signal of the version-1 mark (exports before the synchronised v2 mark;
//! still detected): a grid of [`CELLS_SHORT`] cells across the frame's short side laid over the
//! frame in normalized coordinates, the keyed cell layout, cosine interpolation taps, exact
//! area averaging of luma onto the grid and the detector's weighted high-pass residual. Both
//! the v1 embedder ([`super::v1`]) and the detector ([`super::detect`]) use it, so neither
//! imports the other.
//!
//! Must not embed or decide: it maps pixels to cell values and keys to layouts, nothing else.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use super::ecc::CODED_BITS;
use super::prng::SplitMix64;

/// Cells across the frame's short side.
pub(crate) const CELLS_SHORT: usize = 64;
/// Base chip level in 8-bit RGB units. The interpolated pattern's RMS is about 0.75 of this,
/// 2.2 levels (PSNR 41.2 dB); informed boosts of the code bits take it to at most
/// [`MAX_MSE`] (PSNR 40.4 dB).
#[cfg(test)]
pub(crate) const AMPLITUDE: f32 = 2.9;
/// The key: every retake export carries the same pilot and chip layout.
const KEY: u64 = 0x7265_7461_6B65_574D; // "retakeWM"
/// Role of a pilot cell in [`Layout::role`].
pub(crate) const PILOT: u16 = u16::MAX;

/// The chip grid for one frame aspect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) struct Grid {
    pub(crate) nx: usize,
    pub(crate) ny: usize,
}

impl Grid {
    /// [`CELLS_SHORT`] across the short side, the long side rounded to the nearest count.
    /// `None` for a zero-sized frame.
    pub(crate) fn for_frame(width: u32, height: u32) -> Option<Grid> {
        let (w, h) = (u64::from(width), u64::from(height));
        if w == 0 || h == 0 {
            return None;
        }
        let (short, long) = (w.min(h), w.max(h));
        let n = CELLS_SHORT as u64;
        let n_long = ((2 * n * long + short) / (2 * short)).max(n) as usize;
        Some(if w <= h {
            Grid {
                nx: CELLS_SHORT,
                ny: n_long,
            }
        } else {
            Grid {
                nx: n_long,
                ny: CELLS_SHORT,
            }
        })
    }

    pub(crate) fn cells(&self) -> usize {
        self.nx * self.ny
    }
}

/// Which cell carries what, for one grid (derived from [`KEY`] and the grid only).
#[derive(Debug)]
pub(crate) struct Layout {
    /// Per cell (row-major): [`PILOT`] or the code bit index it carries.
    pub(crate) role: Vec<u16>,
    /// Per cell: its key chip, ±1.
    pub(crate) chip: Vec<i8>,
}

impl Layout {
    fn build(grid: Grid) -> Layout {
        let n = grid.cells();
        let seed = KEY ^ ((grid.nx as u64) << 32) ^ (grid.ny as u64);
        let mut rng = SplitMix64::new(seed);
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let pilot_cells = n / 2;
        let mut role = vec![PILOT; n];
        for (k, &cell) in order[pilot_cells..].iter().enumerate() {
            role[cell] = (k % CODED_BITS) as u16;
        }
        let chip = (0..n).map(|_| rng.chip()).collect();
        Layout { role, chip }
    }

    /// The cached layout for a grid.
    pub(crate) fn get(grid: Grid) -> Arc<Layout> {
        static CACHE: OnceLock<Mutex<HashMap<Grid, Arc<Layout>>>> = OnceLock::new();
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
        map.entry(grid)
            .or_insert_with(|| Arc::new(Layout::build(grid)))
            .clone()
    }
}

/// Interpolation taps along one axis: for each pixel, the first of the two cells it lies
/// between and the weight of that cell (the second gets `1 - w`; at the frame's edges the
/// second is the first again). Cosine interpolation between cell centres: a smooth field whose
/// cell centres take the chip values exactly.
#[cfg(test)]
pub(crate) fn taps(pixels: usize, cells: usize) -> Vec<(usize, f32)> {
    (0..pixels)
        .map(|p| {
            let u = (p as f64 + 0.5) * cells as f64 / pixels as f64 - 0.5;
            if u <= 0.0 {
                return (0, 1.0);
            }
            let i0 = u.floor() as usize;
            if i0 + 1 >= cells {
                return (cells - 1, 1.0);
            }
            let f = u - i0 as f64;
            let w = (std::f64::consts::FRAC_PI_2 * f).cos().powi(2);
            (i0, w as f32)
        })
        .collect()
}

/// Floor of the local RMS (8-bit levels), so flat areas do not amplify quantization noise.
pub(crate) const RMS_FLOOR: f32 = 0.5;
/// Normalized residuals are clipped to ±this.
pub(crate) const CLIP: f32 = 3.0;
/// Smallest pilot norm per pilot cell: a weighted residual of 0.01 levels. A larger
/// denominator only makes `z` more conservative; this one keeps float rounding on flat frames
/// from being scaled up into a score.
pub(crate) const NORM_FLOOR_PER_CELL: f64 = 0.01 / (RMS_FLOOR as f64 * RMS_FLOOR as f64);

/// The pixels one cell covers along an axis: whole pixels `full`, and the pixels cut by its
/// left/right edge with the fraction of each inside the cell.
#[derive(Debug, Clone)]
pub(crate) struct Span {
    pub(crate) full: std::ops::Range<usize>,
    pub(crate) edges: [Option<(usize, f32)>; 2],
}

/// Spans of `cells` equal cells over `pixels` pixels (needs `cells <= pixels`).
pub(crate) fn spans(pixels: usize, cells: usize) -> Vec<Span> {
    (0..cells)
        .map(|i| {
            // Cell i covers [a, b) in units of 1/cells pixel.
            let (a, b) = (i * pixels, (i + 1) * pixels);
            let (start, end) = (a.div_ceil(cells), b / cells);
            let left =
                (a % cells != 0).then(|| (a / cells, (start * cells - a) as f32 / cells as f32));
            let right = (b % cells != 0).then(|| (end, (b - end * cells) as f32 / cells as f32));
            Span {
                full: start..end,
                edges: [left, right],
            }
        })
        .collect()
}

/// Adds, per cell column, the luma sum of one RGBA row (`u8`) or of summed rows (`u16`).
fn reduce_row<T: Copy + Into<u32>>(row: &[T], cols: &[Span], weight: f32, out: &mut [f32]) {
    let luma = |px: &[T]| {
        0.299 * px[0].into() as f32 + 0.587 * px[1].into() as f32 + 0.114 * px[2].into() as f32
    };
    for (o, span) in out.iter_mut().zip(cols) {
        let mut acc = [0u32; 4];
        for px in row[span.full.start * 4..span.full.end * 4].chunks_exact(4) {
            for (a, &v) in acc.iter_mut().zip(px) {
                *a += v.into();
            }
        }
        let mut sum = 0.299 * acc[0] as f32 + 0.587 * acc[1] as f32 + 0.114 * acc[2] as f32;
        for (x, w) in span.edges.iter().flatten() {
            sum += w * luma(&row[x * 4..x * 4 + 4]);
        }
        *o += weight * sum;
    }
}

/// Mean luma (BT.601 weights) of every grid cell, row-major, by exact area averaging
/// (needs `grid.nx <= width` and `grid.ny <= height`). Whole rows of a cell row are first
/// summed into 16-bit lanes (vectorizes), then reduced per cell column.
pub(crate) fn cell_means(rgba: &[u8], width: usize, height: usize, grid: Grid) -> Vec<f32> {
    let (nx, ny) = (grid.nx, grid.ny);
    let cols = spans(width, nx);
    let rows = spans(height, ny);
    let stride = width * 4;
    let mut out = vec![0f32; nx * ny];
    let mut acc = vec![0u16; stride];
    for (j, span) in rows.iter().enumerate() {
        let cell_row = &mut out[j * nx..(j + 1) * nx];
        let mut y = span.full.start;
        while y < span.full.end {
            // 257 rows of 255 still fit in 16 bits.
            let stop = (y + 257).min(span.full.end);
            acc.fill(0);
            for row in rgba[y * stride..stop * stride].chunks_exact(stride) {
                for (a, &v) in acc.iter_mut().zip(row) {
                    *a += u16::from(v);
                }
            }
            reduce_row(&acc, &cols, 1.0, cell_row);
            y = stop;
        }
        for &(py, w) in span.edges.iter().flatten() {
            reduce_row(&rgba[py * stride..(py + 1) * stride], &cols, w, cell_row);
        }
    }
    let area = (width as f32 / nx as f32) * (height as f32 / ny as f32);
    for v in &mut out {
        *v /= area;
    }
    out
}

/// Mean over a (2k+1)² window clamped to the grid.
pub(crate) fn box_mean(values: &[f32], nx: usize, ny: usize, k: usize) -> Vec<f32> {
    let mut horiz = vec![0f32; nx * ny];
    for j in 0..ny {
        let row = &values[j * nx..(j + 1) * nx];
        for i in 0..nx {
            let (lo, hi) = (i.saturating_sub(k), (i + k).min(nx - 1));
            let s: f32 = row[lo..=hi].iter().sum();
            horiz[j * nx + i] = s / (hi - lo + 1) as f32;
        }
    }
    let mut out = vec![0f32; nx * ny];
    for j in 0..ny {
        let (lo, hi) = (j.saturating_sub(k), (j + k).min(ny - 1));
        let n = (hi - lo + 1) as f32;
        for i in 0..nx {
            let s: f32 = (lo..=hi).map(|jj| horiz[jj * nx + i]).sum();
            out[j * nx + i] = s / n;
        }
    }
    out
}

/// The detector's view of one frame's cells.
pub(crate) struct Residual {
    /// Per cell: the weighted residual `clip(r/σ)/σ` that is correlated with the chips.
    pub(crate) value: Vec<f32>,
    /// Per cell: `dvalue/dr` (`1/σ²`, 0 where clipped), for informed embedding.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) gain: Vec<f32>,
}

/// High-pass (cell minus its 3×3 mean), then weights `1/σ²` with σ the 5×5 local RMS of the
/// high-passed cells (maximal-ratio combining: flat areas, where the mark dominates, count
/// most; edges least), the normalized part clipped to ±[`CLIP`].
pub(crate) fn residual(cells: &[f32], grid: Grid) -> Residual {
    let (nx, ny) = (grid.nx, grid.ny);
    let mean = box_mean(cells, nx, ny, 1);
    let r: Vec<f32> = cells.iter().zip(&mean).map(|(c, m)| c - m).collect();
    let sq: Vec<f32> = r.iter().map(|v| v * v).collect();
    let energy = box_mean(&sq, nx, ny, 2);
    let mut value = Vec::with_capacity(r.len());
    let mut gain = Vec::with_capacity(r.len());
    for (v, e) in r.iter().zip(&energy) {
        let sigma = (e + RMS_FLOOR * RMS_FLOOR).sqrt();
        let n = v / sigma;
        value.push(n.clamp(-CLIP, CLIP) / sigma);
        gain.push(if n.abs() < CLIP {
            1.0 / (sigma * sigma)
        } else {
            0.0
        });
    }
    Residual { value, gain }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_spans_cover_every_pixel_once() {
        for (pixels, cells) in [(540, 64), (1920, 114), (100, 64), (64, 64), (257, 3)] {
            let mut cover = vec![0f32; pixels];
            for s in spans(pixels, cells) {
                for p in s.full.clone() {
                    cover[p] += 1.0;
                }
                for (p, w) in s.edges.iter().flatten() {
                    cover[*p] += w;
                }
            }
            assert!(
                cover.iter().all(|c| (c - 1.0).abs() < 1e-5),
                "{pixels}/{cells}"
            );
        }
    }
}
