//! Track a video and fit the per-person face model to it: the engine entry behind
//! `retake annotate` (which stores [`FaceParams`] and [`Lighting`] in the project's `face/`
//! folder) and `retake track`. Lighting needs the pixels, so it decodes the video again.

use std::path::Path;

use super::filter::{smooth_landmarks, SmoothOptions};
use super::fit::{fit_model, refit_frames, FitOptions, FrameFit};
use super::lighting::{albedo_f32, fit_albedo, fit_lighting, gamma_of, Lighting, Observation};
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
    let (report, params) = track_and_fit(video, options, ctx)?;
    let lighting = fit_lighting_video(video, &params, &ctx.sub(0.8, 1.0))?;
    Ok(FaceTrackResult {
        report,
        params,
        lighting,
    })
}

/// [`fit_video`] without the tracking report: the landmarks of every frame (≈ 6 KB a frame,
/// 0.5 GB an hour) are dropped once the model is fitted to them, before the lighting pass
/// (what `annotate` stores is the fitted parameters).
pub fn fit_video_params(
    video: &Path,
    options: &FitVideoOptions,
    ctx: &JobContext,
) -> Result<(FaceParams, Option<Lighting>), FaceError> {
    let (report, params) = track_and_fit(video, options, ctx)?;
    drop(report);
    let lighting = fit_lighting_video(video, &params, &ctx.sub(0.8, 1.0))?;
    Ok((params, lighting))
}

fn track_and_fit(
    video: &Path,
    options: &FitVideoOptions,
    ctx: &JobContext,
) -> Result<(TrackReport, FaceParams), FaceError> {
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
    Ok((report, params))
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

/// Most observations held at once (≈ 14 KB each: 2 000 are ≈ 28 MB, 80 s at 25 fps). A video
/// with more usable frames is observed twice: β from an evenly spaced sample of this many
/// frontal frames, then γ frame by frame, so memory does not grow with the video.
pub const MAX_HELD_OBSERVATIONS: usize = 2000;

/// Decode `video` again and fit reflectance β and illumination γ to the pixels under the
/// fitted mesh (raw per-frame fits) of every usable frame. Up to
/// [`MAX_HELD_OBSERVATIONS`] usable frames, one pass with every observation held; beyond,
/// β from a sample of the frontal frames (a pass that stops at the last of them), then a
/// second pass solving each frame's γ as it is decoded.
pub fn fit_lighting_video(
    video: &Path,
    params: &FaceParams,
    ctx: &JobContext,
) -> Result<Option<Lighting>, FaceError> {
    fit_lighting_video_holding(video, params, MAX_HELD_OBSERVATIONS, ctx)
}

/// [`fit_lighting_video`] holding at most `max_held` observations (tests try the two-pass
/// fit on a short clip with a small number).
pub fn fit_lighting_video_holding(
    video: &Path,
    params: &FaceParams,
    max_held: usize,
    ctx: &JobContext,
) -> Result<Option<Lighting>, FaceError> {
    let frontal = frontal_frames(&params.fits);
    let usable: Vec<bool> = params.fits.iter().map(|f| f.usable).collect();
    if usable.iter().filter(|&&u| u).count() <= max_held {
        let mut obs: Vec<Option<Observation>> = vec![None; params.fits.len()];
        observe(video, params, &usable, ctx, |i, o| obs[i] = Some(o))?;
        return Ok(fit_lighting(&obs, &frontal));
    }
    let sample = evenly_spaced(&frontal, max_held);
    let mut held: Vec<Observation> = Vec::new();
    observe(video, params, &sample, &ctx.sub(0.0, 0.3), |_, o| {
        held.push(o)
    })?;
    let Some(albedo) = fit_albedo(&held.iter().collect::<Vec<_>>()) else {
        return Ok(None);
    };
    drop(held);
    let mut gamma = vec![None; params.fits.len()];
    let mut error = vec![f32::INFINITY; params.fits.len()];
    observe(video, params, &usable, &ctx.sub(0.3, 1.0), |i, o| {
        (gamma[i], error[i]) = gamma_of(&albedo, &o);
    })?;
    Ok(Some(Lighting {
        albedo: albedo_f32(&albedo),
        gamma,
        error,
    }))
}

/// At most `n` of the frames `of` marks, evenly spaced among them (all when there are fewer).
fn evenly_spaced(of: &[bool], n: usize) -> Vec<bool> {
    let marked: Vec<usize> = (0..of.len()).filter(|&i| of[i]).collect();
    let mut out = vec![false; of.len()];
    let step = marked.len().div_ceil(n.max(1)).max(1);
    for &i in marked.iter().step_by(step) {
        out[i] = true;
    }
    out
}

/// Decodes `video` and hands over the observation of each frame `want` marks (by the raw
/// fit of that frame), in frame order; stops after the last marked frame.
fn observe(
    video: &Path,
    params: &FaceParams,
    want: &[bool],
    ctx: &JobContext,
    mut take: impl FnMut(usize, Observation),
) -> Result<(), FaceError> {
    let Some(last) = want.iter().rposition(|&w| w) else {
        return Ok(());
    };
    let triangles = triangulate(&params.model);
    let mut reader = VideoReader::open(video)?;
    let mut converter = RgbConverter::default();
    let total = (last + 1).max(1);
    while let Some((index, frame)) = reader.next_frame()? {
        ctx.check_cancelled().map_err(|_| FaceError::Cancelled)?;
        let i = index as usize;
        if i > last {
            break;
        }
        let fit = params
            .fits
            .get(i)
            .filter(|f| f.usable && f.index == index && want[i]);
        let Some(fit) = fit else {
            continue;
        };
        let rgb = converter
            .convert(&frame)
            .map_err(|detail| FaceError::Convert {
                path: video.to_path_buf(),
                index,
                detail,
            })?;
        take(
            i,
            Observation::new(&rgb, &params.model, &triangles, &fit.pose, &fit.expression),
        );
        if i.is_multiple_of(10) {
            ctx.report(i as f32 / total as f32, "fitting the lighting");
        }
    }
    Ok(())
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
