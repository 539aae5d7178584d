//! Decoding of MediaPipe's short-range face detector (BlazeFace, 128×128 input): the SSD
//! anchors (`SsdAnchorsCalculator`, strides 8/16/16/16 → 16×16×2 + 8×8×6 = 896), box and
//! keypoint decoding (`TensorsToDetectionsCalculator`) and weighted non-maximum suppression
//! (`NonMaxSuppressionCalculator`, IoU 0.3, `WEIGHTED`).
//!
//! Works in tensor-normalized coordinates; [`super::rect::project_detection`] maps the result
//! back to the image. Pure computation: running the model is `model.rs`'s job.

use super::rect::Detection;

pub const INPUT_SIZE: u32 = 128;
pub const NUM_BOXES: usize = 896;
pub const NUM_COORDS: usize = 16;
const NUM_KEYPOINTS: usize = 6;
const KEYPOINT_OFFSET: usize = 4;
const SCALE: f32 = 128.0;
const SCORE_CLIP: f32 = 100.0;
const MIN_SUPPRESSION_THRESHOLD: f32 = 0.3;

/// Anchor centres, normalized (`fixed_anchor_size`: every anchor is 1×1).
pub fn anchors() -> Vec<[f32; 2]> {
    const STRIDES: [u32; 4] = [8, 16, 16, 16];
    let mut out = Vec::with_capacity(NUM_BOXES);
    let mut layer = 0;
    while layer < STRIDES.len() {
        // Layers sharing a stride share one grid; each contributes an anchor of aspect
        // ratio 1 and an interpolated one (interpolated_scale_aspect_ratio 1.0).
        let mut last = layer;
        let mut per_cell = 0;
        while last < STRIDES.len() && STRIDES[last] == STRIDES[layer] {
            per_cell += 2;
            last += 1;
        }
        let stride = STRIDES[layer];
        let fm = (INPUT_SIZE as f32 / stride as f32).ceil() as u32;
        for y in 0..fm {
            for x in 0..fm {
                let cx = (x as f32 + 0.5) / fm as f32;
                let cy = (y as f32 + 0.5) / fm as f32;
                for _ in 0..per_cell {
                    out.push([cx, cy]);
                }
            }
        }
        layer = last;
    }
    out
}

/// Detections above `min_score` from the raw outputs: `boxes` is 896×16 (x, y, w, h, then
/// six keypoints x, y; in 128-px units about the anchor), `scores` is 896 logits.
pub fn decode(
    boxes: &[f32],
    scores: &[f32],
    anchors: &[[f32; 2]],
    min_score: f32,
) -> Vec<Detection> {
    let mut out = Vec::new();
    for (i, anchor) in anchors.iter().enumerate().take(NUM_BOXES) {
        let (Some(raw), Some(&logit)) = (
            boxes.get(i * NUM_COORDS..(i + 1) * NUM_COORDS),
            scores.get(i),
        ) else {
            break;
        };
        let logit = logit.clamp(-SCORE_CLIP, SCORE_CLIP);
        let score = 1.0 / (1.0 + (-logit).exp());
        if score < min_score {
            continue;
        }
        let x_center = raw[0] / SCALE + anchor[0];
        let y_center = raw[1] / SCALE + anchor[1];
        let w = raw[2] / SCALE;
        let h = raw[3] / SCALE;
        let (xmin, ymin) = (x_center - w / 2.0, y_center - h / 2.0);
        let (xmax, ymax) = (x_center + w / 2.0, y_center + h / 2.0);
        if xmax - xmin < 0.0 || ymax - ymin < 0.0 {
            continue;
        }
        let keypoints = (0..NUM_KEYPOINTS)
            .map(|k| {
                let o = KEYPOINT_OFFSET + 2 * k;
                [raw[o] / SCALE + anchor[0], raw[o + 1] / SCALE + anchor[1]]
            })
            .collect();
        out.push(Detection {
            score,
            xmin,
            ymin,
            width: xmax - xmin,
            height: ymax - ymin,
            keypoints,
        });
    }
    out
}

fn iou(a: &Detection, b: &Detection) -> f32 {
    let x0 = a.xmin.max(b.xmin);
    let y0 = a.ymin.max(b.ymin);
    let x1 = (a.xmin + a.width).min(b.xmin + b.width);
    let y1 = (a.ymin + a.height).min(b.ymin + b.height);
    if x0 > x1 || y0 > y1 {
        return 0.0;
    }
    let inter = (x1 - x0) * (y1 - y0);
    let union = a.width * a.height + b.width * b.height - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Weighted NMS: repeatedly take the best remaining detection, average the boxes and
/// keypoints of all detections overlapping it by IoU > 0.3, weighted by score; keeps the
/// best one's score. Output is in descending score order.
pub fn weighted_nms(mut dets: Vec<Detection>) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut remaining: Vec<usize> = (0..dets.len()).collect();
    let mut out = Vec::new();
    while let Some(&top) = remaining.first() {
        let best = &dets[top];
        let (candidates, rest): (Vec<usize>, Vec<usize>) = remaining
            .iter()
            .partition(|&&i| iou(&dets[i], best) > MIN_SUPPRESSION_THRESHOLD);
        let mut weighted = best.clone();
        if !candidates.is_empty() {
            let (mut x0, mut y0, mut x1, mut y1, mut total) =
                (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
            let mut kps = vec![[0.0f32; 2]; best.keypoints.len()];
            for &c in &candidates {
                let d = &dets[c];
                let s = d.score;
                total += s;
                x0 += d.xmin * s;
                y0 += d.ymin * s;
                x1 += (d.xmin + d.width) * s;
                y1 += (d.ymin + d.height) * s;
                for (acc, kp) in kps.iter_mut().zip(&d.keypoints) {
                    acc[0] += kp[0] * s;
                    acc[1] += kp[1] * s;
                }
            }
            weighted.xmin = x0 / total;
            weighted.ymin = y0 / total;
            weighted.width = (x1 - x0) / total;
            weighted.height = (y1 - y0) / total;
            weighted.keypoints = kps.iter().map(|k| [k[0] / total, k[1] / total]).collect();
        }
        out.push(weighted);
        if rest.len() == remaining.len() {
            break;
        }
        remaining = rest;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn there_are_896_anchors_on_two_grids() {
        let a = anchors();
        assert_eq!(a.len(), NUM_BOXES);
        assert_eq!(a[0], [0.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2], [1.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(a[512], [0.5 / 8.0, 0.5 / 8.0]);
        assert_eq!(a[517], a[512]);
        assert_eq!(a[518], [1.5 / 8.0, 0.5 / 8.0]);
        assert_eq!(a[895], [7.5 / 8.0, 7.5 / 8.0]);
    }

    fn det(score: f32, x: f32) -> Detection {
        Detection {
            score,
            xmin: x,
            ymin: 0.0,
            width: 1.0,
            height: 1.0,
            keypoints: vec![[x, 0.0]],
        }
    }

    #[test]
    fn weighted_nms_averages_overlapping_boxes_by_score() {
        let out = weighted_nms(vec![det(0.25, 0.2), det(0.75, 0.0), det(0.9, 5.0)]);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].score, 0.9);
        assert_eq!(out[0].xmin, 5.0);
        assert_eq!(out[1].score, 0.75);
        assert!((out[1].xmin - 0.05).abs() < 1e-6);
        assert!((out[1].keypoints[0][0] - 0.05).abs() < 1e-6);
        assert!((out[1].width - 1.0).abs() < 1e-6);
    }

    #[test]
    fn decode_applies_sigmoid_threshold_and_anchor_offsets() {
        let anchors = anchors();
        let mut boxes = vec![0.0f32; NUM_BOXES * NUM_COORDS];
        let mut scores = vec![-10.0f32; NUM_BOXES];
        scores[3] = 2.0;
        boxes[3 * NUM_COORDS..3 * NUM_COORDS + 4].copy_from_slice(&[12.8, 0.0, 64.0, 32.0]);
        let d = decode(&boxes, &scores, &anchors, 0.5);
        assert_eq!(d.len(), 1);
        let a = anchors[3];
        assert!((d[0].xmin - (a[0] + 0.1 - 0.25)).abs() < 1e-6);
        assert!((d[0].height - 0.25).abs() < 1e-6);
        assert!((d[0].score - 1.0 / (1.0 + (-2.0f32).exp())).abs() < 1e-6);
    }
}
