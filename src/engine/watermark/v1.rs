//! The version-1 invisible mark (every export before the synchronised v2 mark of
//! [`super::invisible`]): a keyed ±1 chip per cell of the [`super::grid`] grid laid over the
//! frame in normalized coordinates, smoothly interpolated to pixels and added equally to R, G
//! and B. Half of the cells carry a fixed pilot; the others the 140 convolutionally coded
//! payload bits, each bit spread over about `cells / 280` scattered cells, with informed
//! embedding of the code bits.
//!
//! New exports no longer embed it; it is kept so that the tests can make v1 files and check
//! that [`super::Detector`] still finds them (files exported before v2 must still verify).
//!
//! Must not exceed the energy budget (PSNR ≥ 40 dB against the frame it is given), change
//! alpha or chroma, or depend on anything but the frame, its size and the payload.

use std::sync::Arc;

use super::ecc::{self, CODED_BITS};
use super::grid::{cell_means, residual, taps, Grid, Layout, AMPLITUDE, PILOT};
use super::{Payload, WatermarkError};

/// Own-cell gain of a unit chip in the detector's high-passed cell means: the cosine bump's
/// mass inside its own cell, `(1/2 + 1/π)²`, less its share of the 3×3 mean, `1/9`.
const OWN_CELL_GAIN: f32 = 0.558;
/// Informed embedding aims every code bit at this margin (its detector soft value over the
/// RMS of its cells' values), as seen on the frame itself.
const BIT_MARGIN: f32 = 2.5;
/// Largest extra chip amplitude a code bit may get, in multiples of [`AMPLITUDE`].
const MAX_BOOST: f32 = 1.5;
/// The pattern's largest mean squared error per pixel before rounding (which adds about
/// 1/12): PSNR 40.4 dB. Clipping at 0/255 only lowers the error.
const MAX_MSE: f64 = 65025.0 / 10_964.782 - 1.0 / 12.0;
/// Frames larger than this many pixels get a weaker mark: each cell averages more pixels,
/// so the same detection margin needs less amplitude, and the mark's faint mottling on flat
/// areas (shirts, walls) is what a viewer would notice.
const FULL_STRENGTH_PIXELS: f64 = 500_000.0;
/// The weakest mark, as a fraction of full strength (1080×1920: PSNR ≈ 43.5 dB; measured on
/// clip-a after a half-scale CRF 28 re-encode: every range found, z min ≈ 10 vs 7.5).
const MIN_STRENGTH: f64 = 0.7;

/// Amplitude scale for a frame size: 1 up to [`FULL_STRENGTH_PIXELS`], then falling with
/// the square root of the area to [`MIN_STRENGTH`].
pub(crate) fn strength(width: u32, height: u32) -> f32 {
    let area = f64::from(width) * f64::from(height);
    (FULL_STRENGTH_PIXELS / area.max(1.0))
        .sqrt()
        .clamp(MIN_STRENGTH, 1.0) as f32
}

/// What one (size, payload) needs, computed once.
#[derive(Debug, Clone)]
struct Plan {
    grid: Grid,
    layout: Arc<Layout>,
    code: [i8; CODED_BITS],
    /// Interpolation taps per column and per row.
    tx: Vec<(usize, f32)>,
    ty: Vec<(usize, f32)>,
    /// Gram matrices of the interpolation kernels along x and y (tridiagonal: diagonal and
    /// next-cell term per cell), so the pattern's exact energy is a quadratic form in the
    /// cell amplitudes.
    gram_x: Vec<[f64; 2]>,
    gram_y: Vec<[f64; 2]>,
    /// [`AMPLITUDE`] × [`strength`] of this frame size, and the energy budget to match.
    amplitude: f32,
    max_mse: f64,
    /// Cell means of the plain pattern (every cell at ±`amplitude`); empty when the frame is
    /// smaller than the grid (then the mark is not informed).
    base_means: Vec<f32>,
}

/// Precomputed invisible mark for one frame size and payload.
///
/// Informed embedding: [`apply`](Self::apply) looks at the frame it marks the way the detector
/// will (cell means, weighted residual) and gives each code bit whose soft value the host
/// works against just enough extra amplitude to reach a fixed margin, within a fixed energy
/// budget (PSNR ≥ 40 dB). The host's own texture is static over a talking-head shot, so
/// without this some payloads would stay undecodable after a strong re-encode however many
/// frames are combined.
#[derive(Debug, Clone)]
pub(crate) struct MarkV1 {
    width: u32,
    height: u32,
    payload: Payload,
    plan: Option<Plan>,
}

impl MarkV1 {
    /// Prepares the mark for `width`×`height` frames carrying `payload` (a few ms for
    /// 1080×1920; keep it for every frame of the segment).
    pub(crate) fn new(width: u32, height: u32, payload: Payload) -> Self {
        let plan = Grid::for_frame(width, height).map(|grid| {
            let layout = Layout::get(grid);
            let code = ecc::encode(payload);
            let (w, h) = (width as usize, height as usize);
            let (tx, ty) = (taps(w, grid.nx), taps(h, grid.ny));
            let mut plan = Plan {
                grid,
                gram_x: gram(&tx, grid.nx),
                gram_y: gram(&ty, grid.ny),
                tx,
                ty,
                layout,
                code,
                amplitude: AMPLITUDE * strength(width, height),
                max_mse: MAX_MSE * f64::from(strength(width, height)).powi(2),
                base_means: Vec::new(),
            };
            if w >= grid.nx && h >= grid.ny {
                let amps = plan.base_amplitudes();
                let mut grey = vec![128u8; w * h * 4];
                add_pattern(&mut grey, w, &plan, &amps);
                let mut means = cell_means(&grey, w, h, grid);
                for m in &mut means {
                    *m -= 128.0;
                }
                plan.base_means = means;
            }
            plan
        });
        Self {
            width,
            height,
            payload,
            plan,
        }
    }

    /// The payload this mark carries.
    pub(crate) fn payload(&self) -> Payload {
        self.payload
    }

    /// The frame size this mark is for.
    #[allow(dead_code)]
    pub(crate) fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Adds the mark to an RGBA8 frame of that size (never panics; `Err` on size mismatch).
    /// Alpha is left alone; R, G and B get the same offset, saturating at 0 and 255.
    /// Deterministic: the same frame always gets the same mark.
    pub(crate) fn apply(&self, rgba: &mut [u8]) -> Result<(), WatermarkError> {
        super::check_size(rgba.len(), self.width, self.height)?;
        let Some(plan) = &self.plan else {
            return Ok(());
        };
        let amps = if plan.base_means.is_empty() {
            plan.base_amplitudes()
        } else {
            plan.informed_amplitudes(rgba, self.width as usize, self.height as usize)
        };
        add_pattern(rgba, self.width as usize, plan, &amps);
        Ok(())
    }
}

impl Plan {
    /// The ±1 modulation of every cell (pilot chip, or chip × code bit).
    fn sign(&self, cell: usize) -> f32 {
        let (role, chip) = (self.layout.role[cell], f32::from(self.layout.chip[cell]));
        if role == PILOT {
            chip
        } else {
            chip * f32::from(self.code[usize::from(role)])
        }
    }

    fn base_amplitudes(&self) -> Vec<f32> {
        (0..self.grid.cells())
            .map(|c| self.amplitude * self.sign(c))
            .collect()
    }

    /// Cell amplitudes with each code bit boosted towards [`BIT_MARGIN`] on this host.
    fn informed_amplitudes(&self, rgba: &[u8], w: usize, h: usize) -> Vec<f32> {
        let grid = self.grid;
        let mut cells = cell_means(rgba, w, h, grid);
        for (c, b) in cells.iter_mut().zip(&self.base_means) {
            *c += b;
        }
        let res = residual(&cells, grid);
        let mut margin = [0f32; CODED_BITS];
        let mut energy = [0f32; CODED_BITS];
        let mut gain = [0f32; CODED_BITS];
        for (c, &role) in self.layout.role.iter().enumerate() {
            if role == PILOT {
                continue;
            }
            let k = usize::from(role);
            margin[k] += res.value[c] * self.sign(c);
            energy[k] += res.value[c] * res.value[c];
            gain[k] += OWN_CELL_GAIN * res.gain[c];
        }
        let mut boost = [0f32; CODED_BITS];
        for k in 0..CODED_BITS {
            if gain[k] > 0.0 {
                let need = BIT_MARGIN * energy[k].sqrt() - margin[k];
                boost[k] = (need / gain[k]).clamp(0.0, MAX_BOOST * self.amplitude);
            }
        }
        // Scale the boosts by the largest s <= 1 that keeps the exact pattern energy
        // E(s) = Q(base) + 2s·B(base, boost) + s²·Q(boost) within the budget.
        let base = self.base_amplitudes();
        let boost_cells: Vec<f32> = (0..grid.cells())
            .map(|c| match self.layout.role[c] {
                PILOT => 0.0,
                role => boost[usize::from(role)] * self.sign(c),
            })
            .collect();
        let e0 = self.energy(&base, &base);
        let e1 = self.energy(&base, &boost_cells);
        let e2 = self.energy(&boost_cells, &boost_cells);
        let room = self.max_mse - e0;
        let scale = if e2 <= 0.0 || room <= 0.0 {
            0.0
        } else if e0 + 2.0 * e1 + e2 <= self.max_mse {
            1.0
        } else {
            // Positive root of e2·s² + 2·e1·s - room = 0.
            ((-e1 + (e1 * e1 + e2 * room).sqrt()) / e2).clamp(0.0, 1.0) as f32
        };
        base.iter()
            .zip(&boost_cells)
            .map(|(b, x)| b + scale * x)
            .collect()
    }

    /// Mean over pixels of the product of the interpolated fields of `a` and `b`.
    fn energy(&self, a: &[f32], b: &[f32]) -> f64 {
        let (nx, ny) = (self.grid.nx, self.grid.ny);
        let along = |g: &[[f64; 2]], v: &dyn Fn(usize) -> f64, i: usize, n: usize| {
            let mut s = g[i][0] * v(i);
            if i + 1 < n {
                s += g[i][1] * v(i + 1);
            }
            if i > 0 {
                s += g[i - 1][1] * v(i - 1);
            }
            s
        };
        // c = Gy · b · Gx, then <a, c>.
        let mut bx = vec![0f64; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                bx[j * nx + i] = along(&self.gram_x, &|k| f64::from(b[j * nx + k]), i, nx);
            }
        }
        let mut total = 0f64;
        for j in 0..ny {
            for i in 0..nx {
                let c = along(&self.gram_y, &|k| bx[k * nx + i], j, ny);
                total += f64::from(a[j * nx + i]) * c;
            }
        }
        total / (self.tx.len() * self.ty.len()) as f64
    }
}

/// Gram matrix `Σ_p φ_i(p)·φ_k(p)` of the interpolation kernels along one axis (tridiagonal).
fn gram(taps: &[(usize, f32)], cells: usize) -> Vec<[f64; 2]> {
    let mut g = vec![[0f64; 2]; cells];
    for &(i, w) in taps {
        let w = f64::from(w);
        g[i][0] += w * w;
        if i + 1 < cells {
            g[i + 1][0] += (1.0 - w) * (1.0 - w);
            g[i][1] += w * (1.0 - w);
        }
    }
    g
}

/// Adds the cosine-interpolated cell amplitudes `amps` to R, G and B of every pixel
/// (rounded, saturating). Per row: interpolate down the columns of cells, then across, one
/// run of pixels between two cell centres at a time into a 4-lane offset row (alpha lane 0),
/// then a byte-wise saturating add that vectorizes. About 2.5 ms for 1080×1920.
fn add_pattern(rgba: &mut [u8], width: usize, plan: &Plan, amps: &[f32]) {
    let (nx, ny) = (plan.grid.nx, plan.grid.ny);
    // Runs of consecutive pixels sharing their left cell: (cell, first x, end x).
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (x, &(i0, _)) in plan.tx.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if run.0 == i0 => run.2 = x + 1,
            _ => runs.push((i0, x, x + 1)),
        }
    }
    let wx: Vec<f32> = plan.tx.iter().map(|t| t.1).collect();
    let mut row_vals = vec![0f32; nx + 1];
    let mut offsets = vec![0i8; width * 4];
    for (row, &(j0, wy)) in rgba.chunks_exact_mut(width * 4).zip(&plan.ty) {
        let j1 = (j0 + 1).min(ny - 1);
        let (top, bottom) = (&amps[j0 * nx..(j0 + 1) * nx], &amps[j1 * nx..(j1 + 1) * nx]);
        for ((v, &a), &b) in row_vals.iter_mut().zip(top).zip(bottom) {
            *v = b + (a - b) * wy;
        }
        row_vals[nx] = row_vals[nx - 1];
        for &(i0, xs, xe) in &runs {
            let (a, b) = (row_vals[i0], row_vals[i0 + 1]);
            for (px, &w) in offsets[xs * 4..xe * 4].chunks_exact_mut(4).zip(&wx[xs..xe]) {
                // Round half up; the pattern stays well inside ±127.
                let d = ((b + (a - b) * w + 128.5) as i32 - 128) as i8;
                px[0] = d;
                px[1] = d;
                px[2] = d;
            }
        }
        for (c, &d) in row.iter_mut().zip(&offsets) {
            *c = if d >= 0 {
                c.saturating_add(d.unsigned_abs())
            } else {
                c.saturating_sub(d.unsigned_abs())
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::prng::SplitMix64;
    use super::super::testutil::{psnr_rgb, synthetic_frame};
    use super::*;

    #[test]
    fn grid_is_scale_invariant() {
        let g = Grid::for_frame(1080, 1920).unwrap();
        assert_eq!(g, Grid { nx: 64, ny: 114 });
        assert_eq!(Grid::for_frame(540, 960), Some(g));
        assert_eq!(Grid::for_frame(1920, 1080), Some(Grid { nx: 114, ny: 64 }));
        assert_eq!(Grid::for_frame(1280, 720), Grid::for_frame(640, 360));
        assert_eq!(Grid::for_frame(512, 512), Some(Grid { nx: 64, ny: 64 }));
        assert_eq!(Grid::for_frame(0, 10), None);
    }

    #[test]
    fn layout_splits_cells_evenly() {
        let layout = Layout::get(Grid { nx: 64, ny: 114 });
        let pilots = layout.role.iter().filter(|&&r| r == PILOT).count();
        assert_eq!(pilots, 64 * 114 / 2);
        let mut per_bit = [0usize; CODED_BITS];
        for &r in layout.role.iter().filter(|&&r| r != PILOT) {
            per_bit[usize::from(r)] += 1;
        }
        let (lo, hi) = (per_bit.iter().min().unwrap(), per_bit.iter().max().unwrap());
        assert!(*lo >= 26 && hi - lo <= 1, "{lo}..{hi}");
    }

    #[test]
    fn informed_mark_keeps_psnr_and_is_deterministic() {
        let (w, h) = (480u32, 270u32);
        let p = Payload {
            project_id: 99,
            segment: 1,
        };
        let mark = MarkV1::new(w, h, p);
        let mut rng = SplitMix64::new(4);
        let noise: Vec<u8> = (0..w * h * 4).map(|_| rng.next_u64() as u8).collect();
        let flat = vec![90u8; (w * h * 4) as usize];
        let mut dark = synthetic_frame(w, h, 8);
        for v in &mut dark {
            *v /= 8;
        }
        for host in [synthetic_frame(w, h, 1), noise, flat, dark] {
            let mut a = host.clone();
            mark.apply(&mut a).unwrap();
            let psnr = psnr_rgb(&host, &a);
            assert!(psnr >= 40.0, "PSNR {psnr:.2} dB");
            let mut b = host.clone();
            mark.apply(&mut b).unwrap();
            assert_eq!(a, b);
            // Only luma: R, G and B move together (up to clipping), alpha never.
            for (o, m) in host.chunks_exact(4).zip(a.chunks_exact(4)) {
                assert_eq!(o[3], m[3]);
                let d: Vec<i16> = (0..3).map(|c| i16::from(m[c]) - i16::from(o[c])).collect();
                if o[..3].iter().all(|&v| (8..248).contains(&v)) {
                    assert!(d[0] == d[1] && d[1] == d[2], "{d:?}");
                }
            }
        }
    }

    #[test]
    fn psnr_on_mid_grey_and_size_check() {
        let (w, h) = (640u32, 360u32);
        let mark = MarkV1::new(
            w,
            h,
            Payload {
                project_id: 1,
                segment: 2,
            },
        );
        let orig = vec![128u8; (w * h * 4) as usize];
        let mut frame = orig.clone();
        mark.apply(&mut frame).unwrap();
        let psnr = psnr_rgb(&orig, &frame);
        assert!(psnr >= 40.0, "PSNR {psnr:.2} dB");
        assert!(
            frame.chunks_exact(4).all(|p| p[3] == 128),
            "alpha untouched"
        );
        assert!(mark.apply(&mut frame[..100]).is_err());
        let mut empty = MarkV1::new(0, 0, mark.payload());
        assert!(empty.apply(&mut []).is_ok());
        empty = MarkV1::new(7, 3, mark.payload());
        assert!(empty.apply(&mut [0u8; 84]).is_ok());
    }
}
