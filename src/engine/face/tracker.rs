//! Per-frame face landmarks as MediaPipe's legacy FaceMesh graph (`FaceLandmarkFrontCpu`,
//! one face) computes them: detect → ROI → 468-point mesh → next frame's ROI from the mesh.
//!
//! In [`TrackMode::Video`] the detector runs only when there is no ROI from the previous
//! frame (the first frame, or after the face-presence score fell below the threshold);
//! [`TrackMode::Static`] detects on every frame. Knows nothing about files or decoding.

use super::detector::{self, INPUT_SIZE, NUM_BOXES, NUM_COORDS};
use super::model::FaceModels;
use super::rect::{self, NormRect};
use super::warp::{warp_to_tensor, Border, RgbView};
use super::FaceError;

pub const NUM_LANDMARKS: usize = 468;
const LANDMARK_INPUT: u32 = 192;

/// Whether consecutive frames are tracked (MediaPipe's video mode) or each is independent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TrackMode {
    Video,
    Static,
}

/// Thresholds, as MediaPipe's `min_detection_confidence` and `min_tracking_confidence`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerOptions {
    pub mode: TrackMode,
    pub min_detection_score: f32,
    pub min_presence_score: f32,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        Self {
            mode: TrackMode::Video,
            min_detection_score: 0.5,
            min_presence_score: 0.5,
        }
    }
}

/// The face in one frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FaceFrame {
    pub index: u32,
    /// A face was found (its presence score reached the threshold).
    pub face: bool,
    /// The mesh model's face-presence probability in `[0, 1]`; 0 when no ROI was found.
    pub score: f32,
    /// 468 points `[x, y, z]` in pixels of the source frame (z on the x scale, smaller is
    /// nearer the camera); empty when `face` is false.
    pub landmarks: Vec<[f32; 3]>,
    /// Whether the detector ran on this frame (else the ROI came from the previous frame).
    pub detected: bool,
    /// The ROI the mesh model saw, normalized to the frame.
    pub roi: Option<NormRect>,
}

/// Stateful tracker over a sequence of frames of one video.
pub struct FaceTracker {
    models: FaceModels,
    options: TrackerOptions,
    anchors: Vec<[f32; 2]>,
    next_roi: Option<NormRect>,
    detector_input: Vec<f32>,
    landmark_input: Vec<f32>,
}

impl FaceTracker {
    pub fn new(models: FaceModels, options: TrackerOptions) -> Self {
        Self {
            models,
            options,
            anchors: detector::anchors(),
            next_roi: None,
            detector_input: vec![0.0; (INPUT_SIZE * INPUT_SIZE * 3) as usize],
            landmark_input: vec![0.0; (LANDMARK_INPUT * LANDMARK_INPUT * 3) as usize],
        }
    }

    /// Forget the previous frame (call on a seek or a cut).
    pub fn reset(&mut self) {
        self.next_roi = None;
    }

    /// Landmarks of frame `index`. `Err` only for a malformed picture or a failing model.
    pub fn process(&mut self, index: u32, img: &RgbView) -> Result<FaceFrame, FaceError> {
        let mut frame = FaceFrame {
            index,
            face: false,
            score: 0.0,
            landmarks: Vec::new(),
            detected: false,
            roi: None,
        };
        let tracked = match self.options.mode {
            TrackMode::Video => self.next_roi.take(),
            TrackMode::Static => None,
        };
        let roi = match tracked {
            Some(r) => r,
            None => {
                frame.detected = true;
                match self.detect(img)? {
                    Some(r) => r,
                    None => return Ok(frame),
                }
            }
        };
        frame.roi = Some(roi);
        let (score, normalized) = self.mesh(img, &roi)?;
        frame.score = score;
        if score < self.options.min_presence_score {
            return Ok(frame);
        }
        let (w, h) = (img.width as f32, img.height as f32);
        frame.face = true;
        frame.landmarks = normalized
            .iter()
            .map(|p| [p[0] * w, p[1] * h, p[2] * w])
            .collect();
        if self.options.mode == TrackMode::Video {
            self.next_roi = rect::roi_from_landmarks(&normalized, img.width, img.height);
        }
        Ok(frame)
    }

    /// The ROI of the best face detection on the whole frame (letterboxed to 128×128).
    fn detect(&mut self, img: &RgbView) -> Result<Option<NormRect>, FaceError> {
        let whole = NormRect {
            x_center: 0.5,
            y_center: 0.5,
            width: 1.0,
            height: 1.0,
            rotation: 0.0,
        };
        let roi = rect::pad_to_aspect(
            whole.to_pixels(img.width, img.height),
            INPUT_SIZE,
            INPUT_SIZE,
        );
        if !warp_to_tensor(
            img,
            &roi,
            INPUT_SIZE,
            INPUT_SIZE,
            Border::Zero,
            (-1.0, 1.0),
            &mut self.detector_input,
        ) {
            return Err(bad_picture(img));
        }
        let out = self
            .models
            .detector
            .run(&self.detector_input, &[NUM_BOXES * NUM_COORDS, NUM_BOXES])?;
        let dets = detector::decode(
            &out[0],
            &out[1],
            &self.anchors,
            self.options.min_detection_score,
        );
        let Some(best) = detector::weighted_nms(dets).into_iter().next() else {
            return Ok(None);
        };
        let m = rect::tensor_to_image_matrix(&roi, img.width, img.height);
        let projected = rect::project_detection(&best, &m);
        Ok(rect::roi_from_detection(&projected, img.width, img.height))
    }

    /// Presence probability and normalized landmarks of the mesh model on `roi`.
    fn mesh(&mut self, img: &RgbView, roi: &NormRect) -> Result<(f32, Vec<[f32; 3]>), FaceError> {
        let px = roi.to_pixels(img.width, img.height);
        if !warp_to_tensor(
            img,
            &px,
            LANDMARK_INPUT,
            LANDMARK_INPUT,
            Border::Replicate,
            (0.0, 1.0),
            &mut self.landmark_input,
        ) {
            return Err(bad_picture(img));
        }
        let out = self
            .models
            .landmarks
            .run(&self.landmark_input, &[NUM_LANDMARKS * 3, 1])?;
        let logit = out[1][0];
        let score = 1.0 / (1.0 + (-logit).exp());
        let size = LANDMARK_INPUT as f32;
        let (sin, cos) = roi.rotation.sin_cos();
        let landmarks = out[0]
            .chunks_exact(3)
            .map(|p| {
                // TensorsToLandmarks (z scaled like x), then LandmarkProjection.
                let (x, y, z) = (p[0] / size - 0.5, p[1] / size - 0.5, p[2] / size);
                let nx = cos * x - sin * y;
                let ny = sin * x + cos * y;
                [
                    nx * roi.width + roi.x_center,
                    ny * roi.height + roi.y_center,
                    z * roi.width,
                ]
            })
            .collect();
        Ok((score, landmarks))
    }
}

fn bad_picture(img: &RgbView) -> FaceError {
    FaceError::Inference {
        path: std::path::PathBuf::from("<frame>"),
        detail: format!(
            "malformed {}x{} RGB picture (stride {}, {} bytes)",
            img.width,
            img.height,
            img.stride,
            img.data.len()
        ),
    }
}
