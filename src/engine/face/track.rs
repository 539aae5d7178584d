//! Track a video and fit the per-person face model to it: the engine entry behind
//! `retake annotate` (which stores [`FaceParams`] and [`Lighting`] in the project's `face/`
//! folder) and `retake track`. Lighting needs the pixels, so it decodes the video again.

use std::path::Path;

use super::filter::{smooth_landmarks, SmoothOptions};
use super::fit::{fit_model, refit_frames, FitOptions, FrameFit};
use super::lighting::{fit_lighting, Lighting, Observation};
use super::mesh::triangulate;
use super::store::FaceParams;
use super::video::RgbConverter;
use super::video::{track_video, TrackReport, TrackVideoOptions};
use super::FaceError;
use crate::engine::job::JobContext;
use crate::engine::media::VideoReader;

/// Options of [`fit_video`].
#[derive(Debug, Clone, Default)]
pub struct FitVideoOptions {
    pub track: TrackVideoOptions,
    pub fit: FitOptions,
    pub smooth: SmoothOptions,
}

/// Landmarks of every frame and the model fitted to them.
#[derive(Debug, Clone)]
pub struct FaceTrackResult {
    pub report: TrackReport,
    pub params: FaceParams,
    /// β and γ; `None` when no usable frame was close enough to frontal.
    pub lighting: Option<Lighting>,
}

/// Track every frame of `video`, fit the face model and filter the parameters over time.
/// Frames without a usable face are flagged in `params.fits[i].usable`; fails when no frame
/// has one ([`FaceError::NoUsableFace`]), on a decoding or model error, or when cancelled.
pub fn fit_video(
    video: &Path,
    options: &FitVideoOptions,
    ctx: &JobContext,
) -> Result<FaceTrackResult, FaceError> {
    let fps = VideoReader::open(video)?.info().fps;
    // Progress: tracking, then the model fit, then the lighting (which decodes every
    // frame again), each on its own part of `ctx`'s range so the fraction never goes back.
    let report = track_video(video, &options.track, &ctx.sub(0.0, 0.75))?;
    ctx.check_cancelled().map_err(|_| FaceError::Cancelled)?;
    ctx.report(0.75, "fitting the face model");
    let params = fit_frames(&report, fps, options).map_err(|e| match e {
        FaceError::NoUsableFace { frames, .. } => FaceError::NoUsableFace {
            path: video.to_path_buf(),
            frames,
        },
        other => other,
    })?;
    let lighting = fit_lighting_video(video, &params, &ctx.sub(0.8, 1.0))?;
    Ok(FaceTrackResult {
        report,
        params,
        lighting,
    })
}

/// Frames used for the albedo: rotation within 15° of the model's frontal orientation, or
/// the most frontal quarter of the usable frames when none is.
fn frontal_frames(fits: &[FrameFit]) -> Vec<bool> {
    let angle = |f: &FrameFit| {
        let r = f.pose.rotation;
        (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt()
    };
    let mut angles: Vec<f32> = fits.iter().filter(|f| f.usable).map(angle).collect();
    angles.sort_by(f32::total_cmp);
    let quarter = angles.get(angles.len() / 4).copied().unwrap_or(0.0);
    let limit = 0.26f32.max(quarter);
    fits.iter().map(|f| f.usable && angle(f) <= limit).collect()
}

/// Decode `video` again and fit reflectance β and illumination γ to the pixels under the
/// fitted mesh (raw per-frame fits) of every usable frame.
pub fn fit_lighting_video(
    video: &Path,
    params: &FaceParams,
    ctx: &JobContext,
) -> Result<Option<Lighting>, FaceError> {
    let triangles = triangulate(&params.model);
    let mut reader = VideoReader::open(video)?;
    let mut converter = RgbConverter::default();
    let mut obs: Vec<Option<Observation>> = vec![None; params.fits.len()];
    let total = params.fits.len().max(1);
    while let Some((index, frame)) = reader.next_frame()? {
        ctx.check_cancelled().map_err(|_| FaceError::Cancelled)?;
        let i = index as usize;
        let Some(fit) = params.fits.get(i).filter(|f| f.usable && f.index == index) else {
            if i >= params.fits.len() {
                break;
            }
            continue;
        };
        let rgb = converter
            .convert(&frame)
            .map_err(|detail| FaceError::Convert {
                path: video.to_path_buf(),
                index,
                detail,
            })?;
        obs[i] = Some(Observation::new(
            &rgb,
            &params.model,
            &triangles,
            &fit.pose,
            &fit.expression,
        ));
        if i.is_multiple_of(10) {
            ctx.report(i as f32 / total as f32, "fitting the lighting");
        }
    }
    Ok(fit_lighting(&obs, &frontal_frames(&params.fits)))
}

/// Fit already tracked landmarks (`fps` of the source): the model and raw per-frame fits
/// from the landmarks as tracked, the smoothed fits from the temporally filtered landmarks.
pub fn fit_frames(
    report: &TrackReport,
    fps: f64,
    options: &FitVideoOptions,
) -> Result<FaceParams, FaceError> {
    let (model, fits) = fit_model(&report.frames, &options.fit)?;
    let usable: Vec<bool> = fits.iter().map(|f| f.usable).collect();
    let filtered = smooth_landmarks(&report.frames, &usable, fps, options.smooth.landmarks);
    let smoothed = refit_frames(&model, &filtered, &fits);
    Ok(FaceParams {
        model,
        fps,
        fits,
        smoothed,
    })
}
