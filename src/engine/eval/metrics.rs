//! Image and lip measures of self-reenactment: PSNR from a mean squared error, SSIM on luma
//! over a pixel box, sharpness (the variance of the luma's Laplacian over a box: blur, which
//! RMSE rewards, lowers it), and the lip aperture (inner-lip gap over the eye-corner
//! distance) of a set of 468 landmarks.

/// Rec. 601 luma of RGBA pixel `i`.
fn luma(img: &[u8], i: usize) -> f64 {
    0.299 * f64::from(img[i * 4])
        + 0.587 * f64::from(img[i * 4 + 1])
        + 0.114 * f64::from(img[i * 4 + 2])
}

/// PSNR in dB of a mean squared error of values in [0, 1]; infinite for 0.
pub fn psnr(mse: f64) -> f64 {
    if mse <= 0.0 {
        f64::INFINITY
    } else {
        -10.0 * mse.log10()
    }
}

/// Window side and stride of [`ssim`].
const WIN: u32 = 8;
const STRIDE: u32 = 4;

/// Mean SSIM (Wang et al. 2004, uniform 8×8 windows every 4 pixels, on luma in 0–255) of two
/// RGBA frames of width `w` inside `[x0, y0, x1, y1]`; `None` when the box holds no window.
pub fn ssim(a: &[u8], b: &[u8], w: u32, bbox: [u32; 4]) -> Option<f64> {
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let [x0, y0, x1, y1] = bbox;
    let (mut sum, mut n) = (0.0, 0u32);
    let mut y = y0;
    while y + WIN <= y1 {
        let mut x = x0;
        while x + WIN <= x1 {
            let (mut ma, mut mb, mut vaa, mut vbb, mut vab) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for dy in 0..WIN {
                for dx in 0..WIN {
                    let i = ((y + dy) * w + x + dx) as usize;
                    let (p, q) = (luma(a, i), luma(b, i));
                    ma += p;
                    mb += q;
                    vaa += p * p;
                    vbb += q * q;
                    vab += p * q;
                }
            }
            let k = f64::from(WIN * WIN);
            let (ma, mb) = (ma / k, mb / k);
            let (saa, sbb, sab) = (vaa / k - ma * ma, vbb / k - mb * mb, vab / k - ma * mb);
            sum += ((2.0 * ma * mb + c1) * (2.0 * sab + c2))
                / ((ma * ma + mb * mb + c1) * (saa + sbb + c2));
            n += 1;
            x += STRIDE;
        }
        y += STRIDE;
    }
    (n > 0).then(|| sum / f64::from(n))
}

/// Sharpness of an RGBA frame of width `w` inside `[x0, y0, x1, y1]`: the variance of the
/// 4-neighbour Laplacian of luma (0–255) over the box's inner pixels. Teeth, braces and lip
/// edges give it its value; a blurred mouth has a fraction of the real one's. `None` when
/// the box has no inner pixel.
pub fn sharpness(img: &[u8], w: u32, bbox: [u32; 4]) -> Option<f64> {
    let [x0, y0, x1, y1] = bbox;
    let h = (img.len() / 4) as u32 / w.max(1);
    let (x1, y1) = (x1.min(w), y1.min(h));
    let (mut sum, mut sq, mut n) = (0.0, 0.0, 0u32);
    for y in y0.max(1)..y1.saturating_sub(1) {
        for x in x0.max(1)..x1.saturating_sub(1) {
            let at = |x: u32, y: u32| luma(img, (y * w + x) as usize);
            let lap = at(x - 1, y) + at(x + 1, y) + at(x, y - 1) + at(x, y + 1) - 4.0 * at(x, y);
            sum += lap;
            sq += lap * lap;
            n += 1;
        }
    }
    (n > 0).then(|| {
        let k = f64::from(n);
        sq / k - (sum / k).powi(2)
    })
}

/// Upper and lower inner-lip midpoints, and the outer eye corners, of the 468-point mesh.
const INNER_UPPER: usize = 13;
const INNER_LOWER: usize = 14;
const EYE_OUTER: [usize; 2] = [33, 263];

/// The mouth opening of a face: inner-lip gap / eye-corner distance.
pub fn lip_aperture(landmarks: &[[f32; 3]]) -> Option<f64> {
    let at = |i: usize| landmarks.get(i).map(|p| [f64::from(p[0]), f64::from(p[1])]);
    let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let eyes = d(at(EYE_OUTER[0])?, at(EYE_OUTER[1])?);
    let gap = d(at(INNER_UPPER)?, at(INNER_LOWER)?);
    (eyes > 1.0).then_some(gap / eyes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ssim_is_one_for_equal_images_and_drops_with_noise() {
        let (w, h) = (32u32, 32u32);
        let a: Vec<u8> = (0..w * h * 4).map(|i| ((i * 7) % 251) as u8).collect();
        let same = ssim(&a, &a, w, [0, 0, w, h]).unwrap();
        assert!((same - 1.0).abs() < 1e-9);
        let b: Vec<u8> = a
            .iter()
            .enumerate()
            .map(|(i, &v)| v.wrapping_add((i % 13) as u8 * 9))
            .collect();
        let worse = ssim(&a, &b, w, [0, 0, w, h]).unwrap();
        assert!(worse < 0.9, "{worse}");
        assert!(ssim(&a, &a, w, [0, 0, 4, 4]).is_none());
    }

    #[test]
    fn sharpness_drops_when_an_image_is_blurred() {
        let (w, h) = (40u32, 40u32);
        // A checkerboard of 2-pixel squares, and the same averaged over 3×3.
        let px = |x: u32, y: u32| {
            if (x / 2 + y / 2).is_multiple_of(2) {
                40u8
            } else {
                220
            }
        };
        let mut sharp = Vec::new();
        let mut soft = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let v = px(x, y);
                sharp.extend([v, v, v, 255]);
                let mut acc = 0u32;
                for dy in 0..3 {
                    for dx in 0..3 {
                        acc +=
                            u32::from(px((x + dx).saturating_sub(1), (y + dy).saturating_sub(1)));
                    }
                }
                let m = (acc / 9) as u8;
                soft.extend([m, m, m, 255]);
            }
        }
        let b = [4, 4, 36, 36];
        let (a, c) = (
            sharpness(&sharp, w, b).unwrap(),
            sharpness(&soft, w, b).unwrap(),
        );
        assert!(c < 0.5 * a, "blurred {c} vs sharp {a}");
        let flat = vec![128u8; (w * h * 4) as usize];
        assert!(sharpness(&flat, w, b).unwrap() < 1e-9);
        assert!(sharpness(&sharp, w, [5, 5, 6, 6]).is_none());
    }

    #[test]
    fn psnr_of_known_errors() {
        assert!((psnr(0.01) - 20.0).abs() < 1e-9);
        assert!(psnr(0.0).is_infinite());
    }

    #[test]
    fn aperture_is_the_gap_over_the_eye_distance() {
        let mut lm = vec![[0.0f32; 3]; 468];
        lm[33] = [100.0, 100.0, 0.0];
        lm[263] = [200.0, 100.0, 0.0];
        lm[13] = [150.0, 180.0, 0.0];
        lm[14] = [150.0, 190.0, 0.0];
        assert!((lip_aperture(&lm).unwrap() - 0.1).abs() < 1e-9);
        assert!(lip_aperture(&lm[..10]).is_none());
    }
}
