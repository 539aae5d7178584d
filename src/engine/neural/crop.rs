//! The aligned crop around the lower face that the neural renderer works on: a square box
//! placed from the frame's (smoothed) pose and the person's mean shape — never from the
//! expression, so the crop does not jump when the mouth opens — sampled to `C × C` with an
//! area filter, and the renderer's output pasted back through the feathered mask.
//!
//! The same functions make the training set and run at synthesis time, so the network sees
//! the same crops in both.

use serde::{Deserialize, Serialize};

/// Landmarks under the nose (top edge of the lower-face mask).
const UNDER_NOSE: [usize; 4] = [327, 2, 98, 1];
/// The box is this much larger than the lower face (ring beyond the jaw, under the nose).
const MARGIN: f64 = 1.08;

/// A square crop in source pixels: crop pixel `(u, v)` samples the source at
/// `x0 + (u + 0.5) * size / C - 0.5` (and the same for y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CropBox {
    pub x0: f64,
    pub y0: f64,
    pub size: f64,
}

impl CropBox {
    /// The box around a posed shape's ring beyond the jaw and the points under its nose;
    /// `pixels` are the shape's target pixels, landmarks then ring (`compose::Posed::pixels`;
    /// `compose::FaceRig::crop_box` gives a source frame's box).
    pub fn around(pixels: &[[f64; 3]]) -> Option<Self> {
        let ring = pixels
            .get(crate::engine::face::NUM_LANDMARKS..)
            .unwrap_or(&[]);
        let nose = UNDER_NOSE.iter().filter_map(|&i| pixels.get(i));
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in ring.iter().chain(nose) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let size = (hi[0] - lo[0]).max(hi[1] - lo[1]) * MARGIN;
        if !(size.is_finite() && size >= 8.0) {
            return None;
        }
        let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        Some(Self {
            x0: cx - size / 2.0,
            y0: cy - size / 2.0,
            size,
        })
    }

    /// Source position of crop pixel centre `(u, v)` for a crop of `c` pixels.
    pub fn to_source(&self, u: f64, v: f64, c: u32) -> [f64; 2] {
        let s = self.size / f64::from(c);
        [self.x0 + (u + 0.5) * s - 0.5, self.y0 + (v + 0.5) * s - 0.5]
    }

    /// The same box on a frame `scale` × the source's size (per axis; the box stays square,
    /// sized by the horizontal scale).
    pub fn scaled(&self, scale: [f32; 2]) -> Self {
        let [sx, sy] = scale.map(f64::from);
        Self {
            x0: self.x0 * sx,
            y0: self.y0 * sy,
            size: self.size * sx,
        }
    }

    /// Crop position of source pixel `(x, y)`, in the same convention (the inverse).
    pub fn to_crop(&self, x: f64, y: f64, c: u32) -> [f64; 2] {
        let s = f64::from(c) / self.size;
        [(x + 0.5 - self.x0) * s - 0.5, (y + 0.5 - self.y0) * s - 0.5]
    }
}

/// Bilinear sample of channel-interleaved `img` (`ch` channels) at `(x, y)`, clamped to the
/// image edge.
fn bilinear(img: &[u8], w: u32, h: u32, ch: usize, x: f64, y: f64, out: &mut [f64]) {
    let xc = x.clamp(0.0, f64::from(w - 1));
    let yc = y.clamp(0.0, f64::from(h - 1));
    let (x0, y0) = (xc.floor() as u32, yc.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (xc - f64::from(x0), yc - f64::from(y0));
    let at = |x: u32, y: u32, k: usize| f64::from(img[(y * w + x) as usize * ch + k]);
    for (k, o) in out.iter_mut().enumerate().take(ch) {
        let top = at(x0, y0, k) * (1.0 - fx) + at(x1, y0, k) * fx;
        let bottom = at(x0, y1, k) * (1.0 - fx) + at(x1, y1, k) * fx;
        *o = top * (1.0 - fy) + bottom * fy;
    }
}

/// The `c × c` crop of an image with `ch` interleaved channels (`ch` ≤ 4), keeping the first
/// `keep` channels: each crop pixel averages `k × k` bilinear samples over its footprint
/// (k = ⌈size / c⌉), so downscaling does not alias.
pub fn sample(
    img: &[u8],
    w: u32,
    h: u32,
    ch: usize,
    keep: usize,
    crop: &CropBox,
    c: u32,
) -> Vec<u8> {
    let step = crop.size / f64::from(c);
    let k = step.ceil().max(1.0) as u32;
    let mut out = Vec::with_capacity((c * c) as usize * keep);
    let mut px = [0.0f64; 4];
    for v in 0..c {
        for u in 0..c {
            let mut acc = [0.0f64; 4];
            for sy in 0..k {
                for sx in 0..k {
                    let du = (f64::from(sx) + 0.5) / f64::from(k) - 0.5;
                    let dv = (f64::from(sy) + 0.5) / f64::from(k) - 0.5;
                    let [x, y] = crop.to_source(f64::from(u) + du, f64::from(v) + dv, c);
                    bilinear(img, w, h, ch, x, y, &mut px);
                    for j in 0..keep {
                        acc[j] += px[j];
                    }
                }
            }
            let n = f64::from(k * k);
            out.extend((0..keep).map(|j| (acc[j] / n).round().clamp(0.0, 255.0) as u8));
        }
    }
    out
}

/// Paste an RGB `c × c` crop back into the RGBA frame `frame` (size `w × h`) over `background`:
/// `frame = background × (1 − a) + crop × a` with `a` the feathered mask (one byte per pixel).
/// Pixels where the mask is 0 are left as they are. Returns how many masked pixels fell
/// outside the crop (kept from `frame`).
#[allow(clippy::too_many_arguments)]
pub fn paste(
    frame: &mut [u8],
    background: &[u8],
    mask: &[u8],
    w: u32,
    h: u32,
    crop_rgb: &[u8],
    crop: &CropBox,
    c: u32,
) -> usize {
    let mut outside = 0;
    let mut px = [0.0f64; 4];
    let limit = f64::from(c) - 0.5;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let a = f64::from(mask[i]) / 255.0;
            if a <= 0.0 {
                continue;
            }
            let [u, v] = crop.to_crop(f64::from(x), f64::from(y), c);
            if u < -0.5 || v < -0.5 || u > limit || v > limit {
                outside += 1;
                continue;
            }
            bilinear(crop_rgb, c, c, 3, u, v, &mut px);
            for k in 0..3 {
                let b = f64::from(background[i * 4 + k]);
                frame[i * 4 + k] = (b * (1.0 - a) + px[k] * a).round().clamp(0.0, 255.0) as u8;
            }
            frame[i * 4 + 3] = 255;
        }
    }
    outside
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> Vec<u8> {
        let mut img = Vec::new();
        for y in 0..h {
            for x in 0..w {
                img.extend([(x * 2) as u8, (y * 2) as u8, 100, 255]);
            }
        }
        img
    }

    #[test]
    fn crop_maps_pixels_both_ways() {
        let b = CropBox {
            x0: 10.0,
            y0: 20.0,
            size: 64.0,
        };
        let [x, y] = b.to_source(3.0, 7.0, 32);
        let [u, v] = b.to_crop(x, y, 32);
        assert!((u - 3.0).abs() < 1e-9 && (v - 7.0).abs() < 1e-9);
        // The crop's first pixel centre covers source pixels 10 and 11: centre 10.5.
        assert!((b.to_source(0.0, 0.0, 32)[0] - 10.5).abs() < 1e-9);
    }

    #[test]
    fn sampling_a_gradient_averages_the_footprint() {
        let img = gradient(100, 100);
        let b = CropBox {
            x0: 10.0,
            y0: 20.0,
            size: 64.0,
        };
        let crop = sample(&img, 100, 100, 4, 3, &b, 32);
        assert_eq!(crop.len(), 32 * 32 * 3);
        // Crop pixel (0, 0) covers source x 10..12, y 20..22: means 10.5 and 20.5, × 2.
        assert_eq!(crop[0], 21);
        assert_eq!(crop[1], 41);
        assert_eq!(crop[2], 100);
        // Pixel (31, 31) covers x 72..74: mean 72.5, × 2.
        let last = (31 * 32 + 31) * 3;
        assert_eq!(crop[last], 145);
    }

    #[test]
    fn paste_writes_only_inside_the_mask_and_blends_by_alpha() {
        let (w, h) = (40u32, 40u32);
        let background = vec![50u8; (w * h * 4) as usize];
        let mut frame = vec![7u8; (w * h * 4) as usize];
        let mut mask = vec![0u8; (w * h) as usize];
        mask[(20 * w + 20) as usize] = 255;
        mask[(20 * w + 21) as usize] = 128;
        let b = CropBox {
            x0: 10.0,
            y0: 10.0,
            size: 20.0,
        };
        let crop = vec![250u8; 16 * 16 * 3];
        let outside = paste(&mut frame, &background, &mask, w, h, &crop, &b, 16);
        assert_eq!(outside, 0);
        assert_eq!(frame[((20 * w + 20) * 4) as usize], 250);
        let half = frame[((20 * w + 21) * 4) as usize];
        assert!((148..=152).contains(&half), "{half}");
        assert_eq!(frame[0], 7, "pixels outside the mask are untouched");
        // A masked pixel outside the box is counted and left alone.
        mask[0] = 255;
        let outside = paste(&mut frame, &background, &mask, w, h, &crop, &b, 16);
        assert_eq!(outside, 1);
        assert_eq!(frame[0], 7);
    }
}
