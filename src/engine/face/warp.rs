//! Model input sampled as MediaPipe's `ImageToTensorCalculator` (OpenCV back end) does it:
//! the rotated ROI's corners (`cv::boxPoints`) are mapped onto the tensor's corners and the
//! picture is resampled with `cv::warpPerspective(INTER_LINEAR)` — OpenCV's fixed-point
//! arithmetic included (coordinates on a 1/32-pixel grid, integer bilinear weights, rounding
//! to 8 bits) — then scaled to the model's value range.
//!
//! A plain resize samples half a pixel away from this and shifts landmarks by ~0.5 px, so the
//! exact arithmetic matters. Pure computation: no I/O, no models.

use super::rect::PixelRect;

/// An RGB picture, 3 bytes a pixel, rows `stride` bytes apart.
#[derive(Debug, Clone, Copy)]
pub struct RgbView<'a> {
    pub width: u32,
    pub height: u32,
    pub stride: usize,
    pub data: &'a [u8],
}

impl<'a> RgbView<'a> {
    /// A view of tightly packed RGB rows; `None` when `data` is too short.
    pub fn packed(width: u32, height: u32, data: &'a [u8]) -> Option<Self> {
        let stride = width as usize * 3;
        (data.len() >= stride * height as usize).then_some(Self {
            width,
            height,
            stride,
            data,
        })
    }

    fn valid(&self) -> bool {
        self.width > 0
            && self.height > 0
            && self.stride >= self.width as usize * 3
            && self.data.len() >= self.stride * (self.height as usize - 1) + self.width as usize * 3
    }
}

/// What the warp puts where the ROI leaves the picture (`BORDER_ZERO` / `BORDER_REPLICATE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Border {
    Zero,
    Replicate,
}

/// OpenCV's `INTER_BITS`: sub-pixel positions are multiples of 1/32.
const INTER_BITS: u32 = 5;
const INTER_TAB_SIZE: i32 = 1 << INTER_BITS;

/// `cv::RotatedRect::points` (bottom-left, top-left, top-right, bottom-right for an
/// unrotated rect), in `f32` as OpenCV computes them.
fn box_points(r: &PixelRect) -> [[f32; 2]; 4] {
    let degrees = r.rotation * 180.0 / std::f32::consts::PI;
    let angle = f64::from(degrees) * std::f64::consts::PI / 180.0;
    let b = angle.cos() as f32 * 0.5;
    let a = angle.sin() as f32 * 0.5;
    let (cx, cy, w, h) = (r.center_x, r.center_y, r.width, r.height);
    let p0 = [cx - a * h - b * w, cy + b * h - a * w];
    let p1 = [cx + a * h - b * w, cy - b * h - a * w];
    let p2 = [2.0 * cx - p0[0], 2.0 * cy - p0[1]];
    let p3 = [2.0 * cx - p1[0], 2.0 * cy - p1[1]];
    [p0, p1, p2, p3]
}

/// Fill `out` (`out_h × out_w × 3`, row-major, HWC) with the ROI of `img`, each 8-bit sample
/// `v` written as `v * (max - min) / 255 + min`. Returns `false` (and leaves `out` alone)
/// when the picture or the output buffer is malformed.
pub fn warp_to_tensor(
    img: &RgbView,
    roi: &PixelRect,
    out_w: u32,
    out_h: u32,
    border: Border,
    range: (f32, f32),
    out: &mut [f32],
) -> bool {
    let (ow, oh) = (out_w as usize, out_h as usize);
    if !img.valid() || out.len() != ow * oh * 3 || ow == 0 || oh == 0 {
        return false;
    }
    // The tensor's corners (0,H), (0,0), (W,0) come from box points 0, 1, 2; this is the
    // inverse of the map `getPerspectiveTransform` builds, which `warpPerspective` applies.
    let [p0, p1, p2, _] = box_points(roi);
    let (fw, fh) = (f64::from(out_w), f64::from(out_h));
    let ux = (f64::from(p2[0]) - f64::from(p1[0])) / fw;
    let uy = (f64::from(p2[1]) - f64::from(p1[1])) / fw;
    let vx = (f64::from(p0[0]) - f64::from(p1[0])) / fh;
    let vy = (f64::from(p0[1]) - f64::from(p1[1])) / fh;
    let (ox, oy) = (f64::from(p1[0]), f64::from(p1[1]));

    let scale = (range.1 - range.0) / 255.0;
    let offset = range.0;
    let (iw, ih) = (img.width as i32, img.height as i32);
    let tab = f64::from(INTER_TAB_SIZE);
    for v in 0..oh {
        let row = &mut out[v * ow * 3..(v + 1) * ow * 3];
        let (fv, mut px) = (v as f64, [0u8; 3]);
        for (u, dst) in row.chunks_exact_mut(3).enumerate() {
            let fu = u as f64;
            let x = (ox + ux * fu + vx * fv) * tab;
            let y = (oy + uy * fu + vy * fv) * tab;
            let fx = fixed(x);
            let fy = fixed(y);
            let sx = (fx >> INTER_BITS).clamp(i16::MIN.into(), i16::MAX.into());
            let sy = (fy >> INTER_BITS).clamp(i16::MIN.into(), i16::MAX.into());
            let ax = fx & (INTER_TAB_SIZE - 1);
            let ay = fy & (INTER_TAB_SIZE - 1);
            sample(img, iw, ih, sx, sy, ax, ay, border, &mut px);
            for k in 0..3 {
                dst[k] = f32::from(px[k]) * scale + offset;
            }
        }
    }
    true
}

/// `saturate_cast<int>(double)`: round half to even, clamp to `i32`.
fn fixed(v: f64) -> i32 {
    let r = v.round_ties_even();
    if r.is_nan() {
        0
    } else {
        r.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    }
}

/// `remapBilinear` for 8-bit pixels: weights are products of 1/32 steps scaled to 2^15, the
/// sum rounded by `+ 2^14 >> 15` (equivalently `+ 512 >> 10` on the 1/1024 weights).
#[allow(clippy::too_many_arguments)]
fn sample(
    img: &RgbView,
    iw: i32,
    ih: i32,
    sx: i32,
    sy: i32,
    ax: i32,
    ay: i32,
    border: Border,
    out: &mut [u8; 3],
) {
    let w = [
        (INTER_TAB_SIZE - ax) * (INTER_TAB_SIZE - ay),
        ax * (INTER_TAB_SIZE - ay),
        (INTER_TAB_SIZE - ax) * ay,
        ax * ay,
    ];
    let inside = sx >= 0 && sy >= 0 && sx + 1 < iw && sy + 1 < ih;
    let pixel = |x: i32, y: i32| -> Option<&[u8]> {
        let (x, y) = match border {
            Border::Replicate => (x.clamp(0, iw - 1), y.clamp(0, ih - 1)),
            Border::Zero if x < 0 || y < 0 || x >= iw || y >= ih => return None,
            Border::Zero => (x, y),
        };
        let at = y as usize * img.stride + x as usize * 3;
        img.data.get(at..at + 3)
    };
    if !inside && border == Border::Zero && (sx >= iw || sx + 1 < 0 || sy >= ih || sy + 1 < 0) {
        *out = [0; 3];
        return;
    }
    let taps = [
        pixel(sx, sy),
        pixel(sx + 1, sy),
        pixel(sx, sy + 1),
        pixel(sx + 1, sy + 1),
    ];
    for (k, o) in out.iter_mut().enumerate() {
        let mut acc = 0i32;
        for (tap, wt) in taps.iter().zip(w) {
            if let Some(p) = tap {
                acc += i32::from(p[k]) * wt;
            }
        }
        *o = ((acc + 512) >> 10).clamp(0, 255) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> Vec<u8> {
        let mut v = Vec::new();
        for y in 0..h {
            for x in 0..w {
                v.extend_from_slice(&[(x * 10) as u8, (y * 10) as u8, 7]);
            }
        }
        v
    }

    #[test]
    fn identity_roi_samples_pixel_corners_like_opencv() {
        // A 4x4 ROI covering the 4x4 picture, sampled to 4x4: tensor pixel u reads source
        // pixel u exactly (corner-to-corner mapping at pixel centres).
        let data = gradient(4, 4);
        let img = RgbView::packed(4, 4, &data).unwrap();
        let roi = PixelRect {
            center_x: 2.0,
            center_y: 2.0,
            width: 4.0,
            height: 4.0,
            rotation: 0.0,
        };
        let mut out = vec![0.0; 4 * 4 * 3];
        assert!(warp_to_tensor(
            &img,
            &roi,
            4,
            4,
            Border::Zero,
            (0.0, 255.0),
            &mut out
        ));
        for y in 0..4 {
            for x in 0..4 {
                let i = (y * 4 + x) * 3;
                assert_eq!(out[i], (x * 10) as f32, "x at {x},{y}");
                assert_eq!(out[i + 1], (y * 10) as f32, "y at {x},{y}");
            }
        }
    }

    #[test]
    fn half_scale_interpolates_and_zero_border_darkens_outside() {
        let data = gradient(4, 4);
        let img = RgbView::packed(4, 4, &data).unwrap();
        // 8 px wide ROI into 2 px: u=0 → x=0, u=1 → x=4 (outside: border).
        let roi = PixelRect {
            center_x: 4.0,
            center_y: 2.0,
            width: 8.0,
            height: 4.0,
            rotation: 0.0,
        };
        let mut out = vec![0.0; 2 * 2 * 3];
        assert!(warp_to_tensor(
            &img,
            &roi,
            2,
            2,
            Border::Zero,
            (0.0, 255.0),
            &mut out
        ));
        assert_eq!(out[2], 7.0);
        assert_eq!(out[5], 0.0, "outside the picture is zero");
        assert!(warp_to_tensor(
            &img,
            &roi,
            2,
            2,
            Border::Replicate,
            (0.0, 255.0),
            &mut out
        ));
        assert_eq!(out[3], 30.0, "replicate repeats the last column");
    }

    #[test]
    fn malformed_input_is_refused() {
        let data = vec![0u8; 5];
        let img = RgbView {
            width: 4,
            height: 4,
            stride: 12,
            data: &data,
        };
        let roi = PixelRect {
            center_x: 0.0,
            center_y: 0.0,
            width: 1.0,
            height: 1.0,
            rotation: 0.0,
        };
        let mut out = vec![0.0; 12];
        assert!(!warp_to_tensor(
            &img,
            &roi,
            2,
            2,
            Border::Zero,
            (0.0, 1.0),
            &mut out
        ));
    }
}
