//! `probe`: the facts of a media file that the editor and `retake info` report — exact frame
//! count, frame rate, size, codecs, audio layout.

use ffmpeg_next as ff;
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::error::open_input;
use super::{FrameTable, MediaError};
use crate::timeline::Rational;

/// What a video file holds. Serialized as `retake info --json` and into `project.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MediaInfo {
    /// Number of video frames (counted by demuxing every packet, not read from the header).
    pub frames: u32,
    /// Frames per second (the stream's average frame rate).
    pub fps: f64,
    /// The same rate as an exact fraction.
    pub fps_rational: Rational,
    pub width: u32,
    pub height: u32,
    /// Length of the file (the container's duration) in seconds.
    pub duration_s: f64,
    /// Length of the video stream: `frames / fps`.
    pub video_duration_s: f64,
    pub video_codec: String,
    pub pixel_format: String,
    pub container: String,
    pub audio: Option<AudioInfo>,
    /// The rotation the file asks players to show the picture at (a phone's display matrix):
    /// the angle `ffprobe` reports, in whole degrees 0..360; 0 when there is none.
    #[serde(default)]
    pub rotation_deg: u32,
    /// Frame intervals off the typical one by more than half of it
    /// ([`FrameTable::irregular_intervals`]): many mean a variable frame rate.
    #[serde(default)]
    pub irregular_intervals: u32,
}

impl MediaInfo {
    /// Why retake cannot edit this video yet, when it cannot (annotate refuses it with this).
    pub fn unsupported(&self) -> Option<String> {
        if self.rotation_deg != 0 {
            return Some(format!(
                "its picture is stored turned and shown rotated by {}° (a phone's rotation metadata); retake does not rotate video yet, so its frames and the face tracking would be turned. Re-encode it upright first, e.g. `ffmpeg -i IN -c:a copy OUT.mp4` (ffmpeg applies the rotation when it re-encodes)",
                self.rotation_deg
            ));
        }
        if self.variable_frame_rate() {
            return Some(format!(
                "it has a variable frame rate ({} of its {} frame intervals are off the typical one by more than half); retake times frames at a constant rate, so the picture would drift from the sound. Convert it to a constant rate first, e.g. `ffmpeg -i IN -fps_mode cfr -r {:.3} -c:a copy OUT.mp4`",
                self.irregular_intervals,
                self.frames.saturating_sub(1),
                self.fps
            ));
        }
        None
    }

    /// More than 1 % of the frame intervals (and more than 2) are irregular; the joins of a
    /// concatenation are fewer.
    pub fn variable_frame_rate(&self) -> bool {
        let n = self.irregular_intervals as u64;
        n > 2 && n * 100 > u64::from(self.frames)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AudioInfo {
    pub codec: String,
    pub sample_rate: u32,
    pub channels: u16,
    pub duration_s: f64,
}

/// Read the facts of the video at `path`. Fails with a [`MediaError`] naming the file when it
/// is missing, empty, not media, has no video, or is damaged.
pub fn probe(path: &Path) -> Result<MediaInfo, MediaError> {
    let (info, _) = probe_with_table(path)?;
    Ok(info)
}

pub(crate) fn probe_with_table(path: &Path) -> Result<(MediaInfo, FrameTable), MediaError> {
    let mut input = open_input(path)?;
    let container = input.format().name().to_owned();
    let container_duration = input.duration();
    let video = input
        .streams()
        .best(ff::media::Type::Video)
        .ok_or_else(|| MediaError::NoVideo {
            path: path.to_path_buf(),
        })?;
    let video_index = video.index();
    let declared_frames = video.frames();
    let fps = stream_fps(&video).ok_or_else(|| {
        MediaError::damaged(path, "the video stream declares no usable frame rate")
    })?;
    let vparams = video.parameters();
    let video_codec = vparams.id().name().to_owned();
    let vdec = ff::codec::context::Context::from_parameters(vparams)
        .and_then(|c| c.decoder().video())
        .map_err(|e| MediaError::decode(path, format!("the {video_codec} video stream"), e))?;
    let (width, height) = (vdec.width(), vdec.height());
    if width == 0 || height == 0 {
        return Err(MediaError::damaged(
            path,
            "the video stream has no frame size",
        ));
    }
    let pixel_format = format!("{:?}", vdec.format()).to_lowercase();
    let rotation_deg = video
        .side_data()
        .find(|d| d.kind() == ff::codec::packet::side_data::Type::DisplayMatrix)
        .and_then(|d| display_rotation(d.data()))
        .unwrap_or(0);

    let audio = match input.streams().best(ff::media::Type::Audio) {
        None => None,
        Some(a) => {
            let params = a.parameters();
            let codec = params.id().name().to_owned();
            let adec = ff::codec::context::Context::from_parameters(params)
                .and_then(|c| c.decoder().audio())
                .map_err(|e| MediaError::decode(path, format!("the {codec} audio stream"), e))?;
            let tb = a.time_base();
            let duration_s = if a.duration() > 0 {
                a.duration() as f64 * f64::from(tb)
            } else {
                container_duration as f64 / f64::from(ff::ffi::AV_TIME_BASE)
            };
            Some(AudioInfo {
                codec,
                sample_rate: adec.rate(),
                channels: adec.channels(),
                duration_s,
            })
        }
    };

    let table = FrameTable::build(&mut input, video_index, declared_frames, path)?;
    let frames = u32::try_from(table.len())
        .map_err(|_| MediaError::damaged(path, "more than 2^32 video frames"))?;
    let duration_s = if container_duration > 0 {
        container_duration as f64 / f64::from(ff::ffi::AV_TIME_BASE)
    } else {
        frames as f64 / fps.as_f64()
    };
    let info = MediaInfo {
        frames,
        fps: fps.as_f64(),
        fps_rational: fps,
        width,
        height,
        duration_s,
        video_duration_s: frames as f64 * fps.den as f64 / fps.num as f64,
        video_codec,
        pixel_format,
        container,
        audio,
        rotation_deg,
        irregular_intervals: u32::try_from(table.irregular_intervals()).unwrap_or(u32::MAX),
    };
    Ok((info, table))
}

/// The rotation (0..360, whole degrees) of a display matrix: nine native-endian `i32`s,
/// 16.16 fixed point; the angle of FFmpeg's `av_display_rotation_get`.
fn display_rotation(data: &[u8]) -> Option<u32> {
    let m: Vec<f64> = data
        .chunks_exact(4)
        .take(9)
        .map(|b| f64::from(i32::from_ne_bytes([b[0], b[1], b[2], b[3]])) / 65536.0)
        .collect();
    if m.len() < 9 {
        return None;
    }
    let (s0, s1) = (m[0].hypot(m[3]), m[1].hypot(m[4]));
    if s0 == 0.0 || s1 == 0.0 {
        return None;
    }
    let angle = -(m[1] / s1).atan2(m[0] / s0).to_degrees();
    Some((angle.round() as i64).rem_euclid(360) as u32)
}

fn stream_fps(stream: &ff::format::stream::Stream) -> Option<Rational> {
    [stream.avg_frame_rate(), stream.rate()]
        .into_iter()
        .find_map(|r| Rational::new(r.numerator().into(), r.denominator().into()))
}

/// The container's metadata tags (e.g. `comment`), in file order.
pub fn container_tags(path: &Path) -> Result<Vec<(String, String)>, MediaError> {
    let input = open_input(path)?;
    Ok(input
        .metadata()
        .iter()
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect())
}
