//! The mouth re-weighting mask m_i of Eq. 6 in crop pixels: 1 on the mouth (an ellipse
//! around the frame's own tracked outer lips, grown a little), 0 away from it, with a
//! smooth fall-off in between. The training loss weight is `1 + 9 m` (1 away from the
//! mouth, 10 on it), as in the paper.

use super::CropBox;

/// The ellipse is the lips' box grown by this factor…
const GROW: f64 = 1.25;
/// …and m falls from 1 at the ellipse to 0 at this multiple of its radius.
const FALLOFF: f64 = 1.9;

fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// m (0–255) for a `c × c` crop, from the outer-lip points in source pixels; all zeros
/// when there are none.
pub fn mouth_mask(lips: &[[f64; 2]], crop: &CropBox, c: u32) -> Vec<u8> {
    let n = (c * c) as usize;
    if lips.is_empty() {
        return vec![0; n];
    }
    let pts: Vec<[f64; 2]> = lips.iter().map(|p| crop.to_crop(p[0], p[1], c)).collect();
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in &pts {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let rx = ((hi[0] - lo[0]) / 2.0 * GROW).max(1.0);
    let ry = ((hi[1] - lo[1]) / 2.0 * GROW).max(1.0);
    let mut out = Vec::with_capacity(n);
    for v in 0..c {
        for u in 0..c {
            let dx = (f64::from(u) - centre[0]) / rx;
            let dy = (f64::from(v) - centre[1]) / ry;
            let r = (dx * dx + dy * dy).sqrt();
            let m = 1.0 - smoothstep(1.0, FALLOFF, r);
            out.push((m * 255.0).round() as u8);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_on_the_mouth_zero_far_away_smooth_between() {
        let crop = CropBox {
            x0: 0.0,
            y0: 0.0,
            size: 64.0,
        };
        let lips = [[24.0, 30.0], [40.0, 30.0], [32.0, 26.0], [32.0, 34.0]];
        let m = mouth_mask(&lips, &crop, 64);
        assert_eq!(m[30 * 64 + 32], 255, "centre of the mouth");
        assert_eq!(m[2 * 64 + 2], 0, "corner of the crop");
        // Along a row from the centre outwards m never increases and takes values between.
        let row: Vec<u8> = (32..64).map(|u| m[30 * 64 + u]).collect();
        assert!(row.windows(2).all(|w| w[1] <= w[0]));
        assert!(row.iter().any(|&x| x > 20 && x < 235), "smooth transition");
        assert!(mouth_mask(&[], &crop, 8).iter().all(|&x| x == 0));
    }
}
