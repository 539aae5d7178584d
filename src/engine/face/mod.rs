//! Face tracking (sec. 3.2, first half): 468 3D landmarks per frame with MediaPipe 0.10.21's
//! face detector and face mesh, run as ONNX models on ONNX Runtime, with MediaPipe's own
//! pre- and post-processing re-implemented so the landmarks match its FaceMesh.
//!
//! Pipeline per frame ([`FaceTracker::process`]): letterboxed 128×128 detector input sampled
//! like `ImageToTensorCalculator` (`warp`), SSD decoding and weighted NMS (`detector`),
//! ROI from the eye keypoints scaled 1.5× (`rect`), 192×192 mesh input, landmarks projected
//! back to source pixels; in video mode the next ROI comes from this frame's landmarks.
//! [`track_video`] runs it over a file. Must not know about projects, the CLI or the GUI.

mod detector;
mod error;
mod model;
mod rect;
mod tracker;
mod video;
mod warp;

pub use error::FaceError;
pub use model::{FaceModels, FacePaths, DETECTOR_FILE, LANDMARK_FILE, ORT_LIBRARY};
pub use rect::NormRect;
pub use tracker::{FaceFrame, FaceTracker, TrackMode, TrackerOptions, NUM_LANDMARKS};
pub use video::{track_video, RgbConverter, TrackReport, TrackVideoOptions};
pub use warp::RgbView;
