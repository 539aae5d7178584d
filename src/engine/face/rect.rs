//! Regions of interest as MediaPipe computes them: normalized rectangles with a rotation,
//! made from a detection (eye keypoints) or from 468 landmarks (points 33 and 263), then
//! squared on the long side and scaled 1.5× (`RectTransformationCalculator`).
//!
//! Arithmetic is `f32` in MediaPipe's order of operations, so the rectangles match its own to
//! the last bits; this module does no I/O and knows nothing of models.

use std::f32::consts::PI;

/// A rectangle in coordinates normalized by the image size (`x` by width, `y` by height), as
/// MediaPipe's `NormalizedRect`; `rotation` in radians, clockwise in image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormRect {
    pub x_center: f32,
    pub y_center: f32,
    pub width: f32,
    pub height: f32,
    pub rotation: f32,
}

/// The same rectangle in pixels (MediaPipe's `RotatedRect`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelRect {
    pub center_x: f32,
    pub center_y: f32,
    pub width: f32,
    pub height: f32,
    pub rotation: f32,
}

impl NormRect {
    pub fn to_pixels(&self, image_width: u32, image_height: u32) -> PixelRect {
        let (w, h) = (image_width as f32, image_height as f32);
        PixelRect {
            center_x: self.x_center * w,
            center_y: self.y_center * h,
            width: self.width * w,
            height: self.height * h,
            rotation: self.rotation,
        }
    }
}

/// An axis-aligned box and keypoints, normalized, as MediaPipe's `Detection` location data.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub score: f32,
    pub xmin: f32,
    pub ymin: f32,
    pub width: f32,
    pub height: f32,
    /// Normalized `(x, y)`; for the face detector: right eye, left eye, nose tip, mouth,
    /// right ear tragion, left ear tragion (the subject's sides).
    pub keypoints: Vec<[f32; 2]>,
}

/// `NormalizeRadians` of MediaPipe: the angle in `[-π, π)`.
fn normalize_radians(angle: f32) -> f32 {
    angle - 2.0 * PI * ((angle - (-PI)) / (2.0 * PI)).floor()
}

/// `DetectionsToRectsCalculator` with a rotation from keypoint `start` to keypoint `end`
/// (target angle 0). `None` when the keypoints are missing.
pub fn rect_from_detection(
    det: &Detection,
    start: usize,
    end: usize,
    image_width: u32,
    image_height: u32,
) -> Option<NormRect> {
    let p0 = det.keypoints.get(start)?;
    let p1 = det.keypoints.get(end)?;
    let (w, h) = (image_width as f32, image_height as f32);
    let (x0, y0) = (p0[0] * w, p0[1] * h);
    let (x1, y1) = (p1[0] * w, p1[1] * h);
    let rotation = normalize_radians(0.0 - (-(y1 - y0)).atan2(x1 - x0));
    Some(NormRect {
        x_center: det.xmin + det.width / 2.0,
        y_center: det.ymin + det.height / 2.0,
        width: det.width,
        height: det.height,
        rotation,
    })
}

/// `RectTransformationCalculator` with `square_long: true`, no shift, scale `scale` on both
/// axes.
pub fn square_long_scaled(
    rect: NormRect,
    scale: f32,
    image_width: u32,
    image_height: u32,
) -> NormRect {
    let (iw, ih) = (image_width as f32, image_height as f32);
    let long_side = (rect.width * iw).max(rect.height * ih);
    NormRect {
        width: long_side / iw * scale,
        height: long_side / ih * scale,
        ..rect
    }
}

/// The ROI of the face detector's first detection (`FaceDetectionFrontDetectionToRoi`).
pub fn roi_from_detection(
    det: &Detection,
    image_width: u32,
    image_height: u32,
) -> Option<NormRect> {
    let rect = rect_from_detection(det, 0, 1, image_width, image_height)?;
    Some(square_long_scaled(rect, 1.5, image_width, image_height))
}

/// Landmark indices whose line sets the rotation of the next frame's ROI.
pub const ROTATION_LANDMARKS: (usize, usize) = (33, 263);

/// The ROI for the next frame from normalized landmarks (`FaceLandmarkLandmarksToRoi`): the
/// tight box of all landmarks, rotated by landmarks 33 → 263, squared and scaled 1.5×.
pub fn roi_from_landmarks(
    normalized: &[[f32; 3]],
    image_width: u32,
    image_height: u32,
) -> Option<NormRect> {
    if normalized.is_empty() {
        return None;
    }
    let (mut x_min, mut y_min) = (f32::MAX, f32::MAX);
    let (mut x_max, mut y_max) = (f32::MIN, f32::MIN);
    for p in normalized {
        x_min = x_min.min(p[0]);
        x_max = x_max.max(p[0]);
        y_min = y_min.min(p[1]);
        y_max = y_max.max(p[1]);
    }
    let det = Detection {
        score: 1.0,
        xmin: x_min,
        ymin: y_min,
        width: x_max - x_min,
        height: y_max - y_min,
        keypoints: normalized.iter().map(|p| [p[0], p[1]]).collect(),
    };
    let (a, b) = ROTATION_LANDMARKS;
    let rect = rect_from_detection(&det, a, b, image_width, image_height)?;
    Some(square_long_scaled(rect, 1.5, image_width, image_height))
}

/// `ImageToTensorCalculator`'s `PadRoi` with `keep_aspect_ratio`: widen or heighten the
/// pixel ROI to the tensor's aspect ratio (the letterbox is filled by the border mode).
pub fn pad_to_aspect(roi: PixelRect, tensor_width: u32, tensor_height: u32) -> PixelRect {
    let tensor_aspect = tensor_height as f32 / tensor_width as f32;
    let roi_aspect = roi.height / roi.width;
    let (width, height) = if tensor_aspect > roi_aspect {
        (roi.width, roi.width * tensor_aspect)
    } else {
        (roi.height / tensor_aspect, roi.height)
    };
    PixelRect {
        width,
        height,
        ..roi
    }
}

/// `GetRotatedSubRectToRectTransformMatrix` (no flip), as the 2×3 affine part: maps a point
/// normalized to the tensor (`[0, 1]²`) to a point normalized to the image.
pub fn tensor_to_image_matrix(roi: &PixelRect, image_width: u32, image_height: u32) -> [f32; 6] {
    let (a, b) = (roi.width, roi.height);
    let (c, d) = (roi.rotation.cos(), roi.rotation.sin());
    let (e, f) = (roi.center_x, roi.center_y);
    let g = 1.0 / image_width as f32;
    let h = 1.0 / image_height as f32;
    [
        a * c * g,
        -b * d * g,
        (-0.5 * a * c + 0.5 * b * d + e) * g,
        a * d * h,
        b * c * h,
        (-0.5 * b * c - 0.5 * a * d + f) * h,
    ]
}

/// `DetectionProjectionCalculator`: keypoints projected, the box replaced by the bounds of its
/// projected corners.
pub fn project_detection(det: &Detection, m: &[f32; 6]) -> Detection {
    let project = |x: f32, y: f32| [m[0] * x + m[1] * y + m[2], m[3] * x + m[4] * y + m[5]];
    let (x0, y0) = (det.xmin, det.ymin);
    let (x1, y1) = (det.xmin + det.width, det.ymin + det.height);
    let corners = [
        project(x0, y0),
        project(x1, y0),
        project(x1, y1),
        project(x0, y1),
    ];
    let mut lo = [f32::MAX; 2];
    let mut hi = [f32::MIN; 2];
    for c in &corners {
        for k in 0..2 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    Detection {
        score: det.score,
        xmin: lo[0],
        ymin: lo[1],
        width: hi[0] - lo[0],
        height: hi[1] - lo[1],
        keypoints: det.keypoints.iter().map(|k| project(k[0], k[1])).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_eyes_give_no_rotation_and_tilted_eyes_give_their_angle() {
        let mut det = Detection {
            score: 1.0,
            xmin: 0.4,
            ymin: 0.4,
            width: 0.2,
            height: 0.2,
            keypoints: vec![[0.45, 0.45], [0.55, 0.45]],
        };
        let r = rect_from_detection(&det, 0, 1, 100, 100).unwrap();
        assert!(r.rotation.abs() < 1e-6);
        assert!((r.x_center - 0.5).abs() < 1e-6);
        // Second eye lower in the image: positive (clockwise) rotation.
        det.keypoints[1] = [0.55, 0.55];
        let r = rect_from_detection(&det, 0, 1, 100, 100).unwrap();
        assert!((r.rotation - PI / 4.0).abs() < 1e-5, "{}", r.rotation);
    }

    #[test]
    fn square_long_uses_pixels_of_a_non_square_image() {
        let r = NormRect {
            x_center: 0.5,
            y_center: 0.5,
            width: 0.1,
            height: 0.1,
            rotation: 0.0,
        };
        // 200x100 image: 20 px wide, 10 px tall → 20 px square, 1.5× → 30 px.
        let s = square_long_scaled(r, 1.5, 200, 100);
        assert!((s.width * 200.0 - 30.0).abs() < 1e-4);
        assert!((s.height * 100.0 - 30.0).abs() < 1e-4);
    }

    #[test]
    fn padding_makes_the_roi_square_for_a_square_tensor() {
        let roi = PixelRect {
            center_x: 320.0,
            center_y: 180.0,
            width: 640.0,
            height: 360.0,
            rotation: 0.0,
        };
        let p = pad_to_aspect(roi, 128, 128);
        assert_eq!((p.width, p.height), (640.0, 640.0));
        let m = tensor_to_image_matrix(&p, 640, 360);
        // The tensor's centre is the image's centre; its top edge lies above the image.
        assert!((m[0] * 0.5 + m[2] - 0.5).abs() < 1e-6);
        assert!((m[4] * 0.5 + m[5] - 0.5).abs() < 1e-6);
        assert!(m[5] < 0.0);
    }

    #[test]
    fn normalize_radians_wraps_into_minus_pi_to_pi() {
        assert!((normalize_radians(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-5);
        assert!((normalize_radians(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-5);
    }
}
