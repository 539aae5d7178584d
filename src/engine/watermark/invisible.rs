//! The invisible mark (version 3; version 2 for tests of older exports): a periodic tile of
//! keyed cells ([`super::sync`]) smoothly interpolated to pixels, shaped by a perceptual mask
//! and added equally to R, G and B (so only luma changes).
//!
//! The cell is the frame's short side / 64 (under 512 px) or / 80 and the pattern repeats
//! every 32 cells (v3; 16 for v2), so crops shift it cyclically and the detector can find it again; every cell
//! carries the pilot and a share of the payload's code bits. The mask follows the host's local
//! luma RMS over about one cell ([`super::sync::mask_amplitude`]): flat areas (walls, shirts,
//! sky) get a low amplitude, so no mottling shows there, textured ones up to about twice it. The
//! per-frame amplitude is set so that the mark's mean squared error is exactly the budget
//! ([`TARGET_PSNR_DB`]), whatever the host.
//!
//! Must not exceed the energy budget (PSNR ≥ 42 dB against the frame it is given), change
//! alpha or chroma, or depend on anything but the frame, its size and the payload (marking is
//! deterministic).

use std::sync::Arc;

use rayon::prelude::*;

use super::ecc;
use super::sync::{
    cells_short, luma, mask_amplitude, Integral, TileLayout, Version, Weights, MIN_SHORT_SIDE,
};
use super::{Payload, WatermarkError};

/// The mark's PSNR against the frame it is added to, before rounding and clipping (rounding
/// adds 1/12 level² of error; clipping at 0/255 only removes error).
pub(crate) const TARGET_PSNR_DB: f64 = 42.15;
/// The mark's mean squared error target before rounding.
fn target_mse() -> f64 {
    65025.0 / 10f64.powf(TARGET_PSNR_DB / 10.0) - 1.0 / 12.0
}

/// What one (size, payload) needs, computed once.
#[derive(Debug)]
struct Plan {
    /// The interpolated tile pattern per pixel (row-major), about ±1.
    field: Vec<f32>,
    /// Half the side of the mask's local-RMS box, in pixels.
    radius: usize,
    /// Flat-area peak amplitude of the mask.
    flat: f32,
}

/// Precomputed invisible mark for one frame size and payload (cheap to clone).
#[derive(Debug, Clone)]
pub struct InvisibleMark {
    width: u32,
    height: u32,
    payload: Payload,
    plan: Option<Arc<Plan>>,
}

impl InvisibleMark {
    /// Prepares the mark for `width`×`height` frames carrying `payload` (a few ms for
    /// 1080×1920; keep it for every frame of the segment).
    pub fn new(width: u32, height: u32, payload: Payload) -> Self {
        Self::with_weights(width, height, payload, Weights::NOW, Version::V3)
    }

    /// The mark of `version` with amplitudes `weights` (`new` uses today's v3; tests also make
    /// the v2 exports' to check that they still verify).
    pub(crate) fn with_weights(
        width: u32,
        height: u32,
        payload: Payload,
        weights: Weights,
        version: Version,
    ) -> Self {
        let plan = (width.min(height) >= MIN_SHORT_SIDE).then(|| {
            let (w, h) = (width as usize, height as usize);
            let c = w.min(h) as f64 / cells_short(width.min(height)) as f64;
            let layout = TileLayout::get(version);
            let tile = layout.side;
            let code = ecc::encode(payload);
            let values: Vec<f32> = (0..tile * tile)
                .map(|k| layout.value(k, &code, weights))
                .collect();
            let taps = |pixels: usize| -> Vec<(usize, f32)> {
                (0..pixels)
                    .map(|p| {
                        let u = (p as f64 + 0.5) / c - 0.5;
                        let i0 = u.floor();
                        let f = u - i0;
                        let wgt = (std::f64::consts::FRAC_PI_2 * f).cos().powi(2);
                        ((i0 as i64).rem_euclid(tile as i64) as usize, wgt as f32)
                    })
                    .collect()
            };
            let (tx, ty) = (taps(w), taps(h));
            let mut field = vec![0f32; w * h];
            for (row, &(j0, wy)) in field.chunks_exact_mut(w).zip(&ty) {
                let j1 = (j0 + 1) % tile;
                for (v, &(i0, wx)) in row.iter_mut().zip(&tx) {
                    let i1 = (i0 + 1) % tile;
                    let top = values[j0 * tile + i0] * wx + values[j0 * tile + i1] * (1.0 - wx);
                    let bottom = values[j1 * tile + i0] * wx + values[j1 * tile + i1] * (1.0 - wx);
                    *v = top * wy + bottom * (1.0 - wy);
                }
            }
            Arc::new(Plan {
                field,
                radius: ((c / 2.0).round() as usize).max(1),
                flat: weights.flat,
            })
        });
        Self {
            width,
            height,
            payload,
            plan,
        }
    }

    /// The payload this mark carries.
    pub fn payload(&self) -> Payload {
        self.payload
    }

    /// The frame size this mark is for.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Adds the mark to an RGBA8 frame of that size (never panics; `Err` on size mismatch).
    /// Alpha is left alone; R, G and B get the same offset, saturating at 0 and 255.
    /// Deterministic: the same frame always gets the same mark (rows are worked on in
    /// parallel, and the energy is summed in row order).
    pub fn apply(&self, rgba: &mut [u8]) -> Result<(), WatermarkError> {
        super::check_size(rgba.len(), self.width, self.height)?;
        let Some(plan) = &self.plan else {
            return Ok(());
        };
        let w = self.width as usize;
        let (shaped, gain) = self.shaped(rgba, plan);
        rgba.par_chunks_exact_mut(4 * w)
            .zip(shaped.par_chunks_exact(w))
            .for_each(|(row, shaped)| {
                for (px, &d) in row.chunks_exact_mut(4).zip(shaped) {
                    let d = (d * gain).round().clamp(-60.0, 60.0) as i16;
                    for c in &mut px[..3] {
                        *c = (i16::from(*c) + d).clamp(0, 255) as u8;
                    }
                }
            });
        Ok(())
    }

    /// The mark shaped by this host's mask, and the gain that brings it to the energy budget.
    fn shaped(&self, rgba: &[u8], plan: &Plan) -> (Vec<f32>, f32) {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut shaped = local_rms(&luma(rgba), w, h, plan.radius);
        let mut row_energy = vec![0f64; h];
        shaped
            .par_chunks_exact_mut(w)
            .zip(plan.field.par_chunks_exact(w))
            .zip(row_energy.par_iter_mut())
            .for_each(|((row, field), energy)| {
                for (m, &g) in row.iter_mut().zip(field) {
                    let d = mask_amplitude(plan.flat, *m) * g;
                    *energy += f64::from(d * d);
                    *m = d;
                }
            });
        let mean = row_energy.iter().sum::<f64>() / shaped.len().max(1) as f64;
        let gain = if mean > target_mse() {
            (target_mse() / mean).sqrt() as f32
        } else {
            1.0
        };
        (shaped, gain)
    }
}

/// Per pixel, the RMS of luma about its mean over the `(2r+1)²` box (clamped to the frame).
pub(crate) fn local_rms(y: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let sq: Vec<f32> = y.iter().map(|v| v * v).collect();
    let (s1, s2) = rayon::join(|| Integral::new(y, w, h), || Integral::new(&sq, w, h));
    let columns: Vec<(usize, usize, f64)> = (0..w)
        .map(|xx| {
            let (x0, x1) = (xx.saturating_sub(r), (xx + r + 1).min(w));
            (x0, x1, 1.0 / (x1 - x0) as f64)
        })
        .collect();
    let mut out = vec![0f32; w * h];
    out.par_chunks_exact_mut(w.max(1))
        .enumerate()
        .for_each(|(yy, row)| {
            let (y0, y1) = (yy.saturating_sub(r), (yy + r + 1).min(h));
            let per_row = 1.0 / (y1 - y0) as f64;
            let (a0, a1, b0, b1) = (s1.row(y0), s1.row(y1), s2.row(y0), s2.row(y1));
            for (v, &(x0, x1, per_column)) in row.iter_mut().zip(&columns) {
                let inv = per_row * per_column;
                let m = (a1[x1] - a0[x1] - a1[x0] + a0[x0]) * inv;
                let m2 = (b1[x1] - b0[x1] - b1[x0] + b0[x0]) * inv;
                *v = (m2 - m * m).max(0.0).sqrt() as f32;
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::super::prng::SplitMix64;
    use super::super::testutil::{clip_frames, jitter, psnr_rgb, rms_where, synthetic_frame};
    use super::*;

    const P: Payload = Payload {
        project_id: 99,
        segment: 1,
    };

    #[test]
    fn psnr_is_at_least_42_db_and_marking_is_deterministic() {
        let (w, h) = (480u32, 270u32);
        let mark = InvisibleMark::new(w, h, P);
        let mut rng = SplitMix64::new(4);
        let noise: Vec<u8> = (0..w * h * 4).map(|_| rng.next_u64() as u8).collect();
        let flat = vec![90u8; (w * h * 4) as usize];
        let white = vec![250u8; (w * h * 4) as usize];
        let mut dark = synthetic_frame(w, h, 8);
        for v in &mut dark {
            *v /= 8;
        }
        for host in [synthetic_frame(w, h, 1), noise, flat, white, dark] {
            let mut a = host.clone();
            mark.apply(&mut a).unwrap();
            let psnr = psnr_rgb(&host, &a);
            assert!(psnr >= 42.0, "PSNR {psnr:.2} dB");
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
    fn psnr_on_real_frames() {
        for (clip, w, h) in [
            ("clip-a.mp4", 540, 960),
            ("clip-b.mp4", 256, 256),
            ("clip-c.mp4", 512, 512),
            ("clip-f.mp4", 512, 512),
        ] {
            let Some(frames) = clip_frames(clip, 1.0, 2, w, h) else {
                continue;
            };
            let mark = InvisibleMark::new(w, h, P);
            for f in &frames {
                let mut m = f.clone();
                mark.apply(&mut m).unwrap();
                let psnr = psnr_rgb(f, &m);
                assert!(psnr >= 42.0, "{clip}: PSNR {psnr:.2} dB");
            }
        }
    }

    #[test]
    fn flat_areas_get_little_of_the_mark() {
        // Left half flat bright, right half textured (a scene plus strong grain).
        let (w, h) = (512u32, 512u32);
        let mut host = synthetic_frame(w, h, 3);
        jitter(&mut host, 5, 24);
        for (i, p) in host.chunks_exact_mut(4).enumerate() {
            if (i % w as usize) < (w / 2) as usize {
                p[..3].copy_from_slice(&[225, 225, 225]);
            }
        }
        let mut m = host.clone();
        InvisibleMark::new(w, h, P).apply(&mut m).unwrap();
        // Away from the boundary (one cell of 8 px plus the mask's box).
        let flat = rms_where(&host, &m, |i| (i % w as usize) < 200);
        let textured = rms_where(&host, &m, |i| (i % w as usize) > 312);
        assert!(flat <= 1.7, "flat RMS {flat:.2}");
        assert!(
            textured > 1.3 * flat,
            "flat {flat:.2} vs textured {textured:.2}"
        );
    }

    #[test]
    fn size_errors_and_tiny_frames() {
        let mark = InvisibleMark::new(64, 64, P);
        assert_eq!(mark.size(), (64, 64));
        assert_eq!(mark.payload(), P);
        assert!(mark.apply(&mut [0u8; 100]).is_err());
        let empty = InvisibleMark::new(0, 0, P);
        assert!(empty.apply(&mut []).is_ok());
        let tiny = InvisibleMark::new(7, 3, P);
        let mut f = [5u8; 84];
        assert!(tiny.apply(&mut f).is_ok());
        assert!(f.iter().all(|&v| v == 5), "too small to mark: untouched");
    }
}
