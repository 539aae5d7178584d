//! Face tracking (sec. 3.2, first half): 468 3D landmarks per frame with MediaPipe 0.10.21's
//! face detector and face mesh, run as ONNX models on ONNX Runtime, with MediaPipe's own
//! pre- and post-processing re-implemented so the landmarks match its FaceMesh.
//!
//! Pipeline per frame ([`FaceTracker::process`]): letterboxed 128×128 detector input sampled
//! like `ImageToTensorCalculator` (`warp`), SSD decoding and weighted NMS (`detector`),
//! ROI from the eye keypoints scaled 1.5× (`rect`), 192×192 mesh input, landmarks projected
//! back to source pixels; in video mode the next ROI comes from this frame's landmarks.
//! [`track_video`] runs it over a file.
//!
//! Then the per-person model (sec. 3.2, second half): [`fit_model`] gives identity α (mean
//! shape), the expression basis and per frame pose T and expression δ (`fit`, on `linalg`
//! and `pca`); [`smooth_landmarks`] filters the landmarks over time (`filter`) before [`refit_frames`]; [`FaceParams`] is stored in
//! a project's `face/` folder (`store`); [`fit_video`] does all of it for a file (`track`); [`triangulate`] gives mesh
//! triangles with the mouth and eyes open (`mesh`).
//! Must not know about projects, the CLI or the GUI.

mod detector;
mod error;
mod filter;
mod fit;
mod lighting;
mod linalg;
mod mesh;
mod model;
mod pca;
mod rect;
mod store;
mod track;
mod tracker;
mod video;
mod warp;

pub use error::FaceError;
pub use filter::{smooth_landmarks, step_delay, OneEuro, OneEuroParams, SmoothOptions};
pub use fit::{
    fit_model, fit_pose, refit_frames, residual_iod, FaceModel, FitOptions, FrameFit, Pose,
    LEFT_EYE_OUTER, LOWER_LIP_INNER, RIGHT_EYE_OUTER, SHAPE_DIM, UPPER_LIP_INNER,
};
pub use lighting::{
    fit_lighting, sample_rgb, sh_basis, shading, vertex_normals, Lighting, Observation, SH_COEFFS,
};
pub use mesh::{triangulate, triangulate_points, INNER_LIPS, LEFT_EYE, RIGHT_EYE};
pub use model::{FaceModels, FacePaths, DETECTOR_FILE, LANDMARK_FILE, ORT_LIBRARY};
pub use rect::NormRect;
pub use store::{FaceParams, FORMAT_VERSION, FRAMES_FILE, LIGHTING_FILE, MODEL_FILE};
pub use track::{
    fit_frames, fit_lighting_video, fit_lighting_video_holding, fit_video, fit_video_params,
    FaceTrackResult, FitVideoOptions, MAX_HELD_OBSERVATIONS,
};
pub use tracker::{FaceFrame, FaceTracker, TrackMode, TrackerOptions, NUM_LANDMARKS};
pub use video::{track_video, RgbConverter, TrackReport, TrackVideoOptions};
pub use warp::RgbView;
