//! Tracking a whole video: decode with [`VideoReader`], convert each frame to RGB with
//! FFmpeg's software scaler, run the [`FaceTracker`], report progress, honour cancellation,
//! and write the `retake track --json` report.
//!
//! Must not know about projects or the CLI's argument parsing.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, sync_channel, Receiver, SyncSender};
use std::time::Instant;

use ffmpeg_next as ff;

use super::model::{FaceModels, FacePaths};
use super::tracker::{FaceFrame, FaceTracker, TrackerOptions};
use super::warp::RgbView;
use super::FaceError;
use crate::engine::job::JobContext;
use crate::engine::media::{VideoFrame, VideoReader};

/// Converts decoded frames (any pixel format) to packed RGB24 of the same size.
pub struct RgbConverter {
    scaler: Option<(ff::format::Pixel, u32, u32, ff::software::scaling::Context)>,
    rgb: VideoFrame,
}

impl Default for RgbConverter {
    fn default() -> Self {
        Self {
            scaler: None,
            rgb: VideoFrame::empty(),
        }
    }
}

impl RgbConverter {
    /// The frame as RGB; the view borrows this converter until the next call.
    pub fn convert(&mut self, frame: &VideoFrame) -> Result<RgbView<'_>, String> {
        let key = (frame.format(), frame.width(), frame.height());
        if frame.width() == 0 || frame.height() == 0 {
            return Err(format!("{}x{} frame", frame.width(), frame.height()));
        }
        let stale = !matches!(&self.scaler, Some((f, w, h, _)) if (*f, *w, *h) == key);
        if stale {
            let ctx = ff::software::scaling::Context::get(
                key.0,
                key.1,
                key.2,
                ff::format::Pixel::RGB24,
                key.1,
                key.2,
                ff::software::scaling::Flags::BILINEAR,
            )
            .map_err(|e| format!("no conversion from {:?} to RGB24: {e}", key.0))?;
            self.scaler = Some((key.0, key.1, key.2, ctx));
        }
        let Some((_, _, _, ctx)) = self.scaler.as_mut() else {
            return Err("no scaler".into());
        };
        ctx.run(frame, &mut self.rgb).map_err(|e| e.to_string())?;
        let stride = self.rgb.stride(0);
        let data = self.rgb.data(0);
        let view = RgbView {
            width: key.1,
            height: key.2,
            stride,
            data,
        };
        Ok(view)
    }
}

/// Options of [`track_video`].
#[derive(Debug, Clone)]
pub struct TrackVideoOptions {
    pub tracker: TrackerOptions,
    pub paths: FacePaths,
    /// ONNX Runtime intra-op threads per model.
    pub threads: usize,
    /// Stop after this many frames (all when `None`).
    pub max_frames: Option<u32>,
}

impl Default for TrackVideoOptions {
    fn default() -> Self {
        Self {
            tracker: TrackerOptions::default(),
            paths: FacePaths::locate(),
            threads: 1,
            max_frames: None,
        }
    }
}

/// The result of tracking a video; serializes to the `retake track --json` format.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackReport {
    pub source: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Frames tracked per second of wall time, decoding included.
    pub fps_processed: f64,
    pub frames: Vec<FaceFrame>,
}

impl TrackReport {
    pub fn frames_with_face(&self) -> usize {
        self.frames.iter().filter(|f| f.face).count()
    }

    /// Write the report as JSON, atomically.
    pub fn write_json(&self, dest: &Path) -> Result<(), FaceError> {
        let bytes = serde_json::to_vec(self).map_err(|e| FaceError::Write {
            path: dest.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
        crate::engine::atomic::write_atomic(dest, &bytes).map_err(|source| FaceError::Write {
            path: dest.to_path_buf(),
            source,
        })
    }
}

/// A decoded frame as packed RGB rows, handed from the decoding thread to the tracker.
struct Packed {
    index: u32,
    width: u32,
    height: u32,
    data: Vec<u8>,
}

/// How many decoded frames may wait for the tracker.
const QUEUE: usize = 3;

/// Decode and convert frames, sending them until the end, `max` frames, an error, or the
/// receiver hanging up. Buffers come back through `spare` to be reused.
fn decode_frames(
    reader: &mut VideoReader,
    video: &Path,
    max: Option<u32>,
    tx: &SyncSender<Result<Packed, FaceError>>,
    spare: &Receiver<Vec<u8>>,
) {
    let mut converter = RgbConverter::default();
    let mut sent = 0u32;
    loop {
        if max.is_some_and(|m| sent >= m) {
            return;
        }
        let item = match reader.next_frame() {
            Ok(None) => return,
            Err(e) => Err(FaceError::from(e)),
            Ok(Some((index, frame))) => match converter.convert(&frame) {
                Err(detail) => Err(FaceError::Convert {
                    path: video.to_path_buf(),
                    index,
                    detail,
                }),
                Ok(rgb) => {
                    let row = rgb.width as usize * 3;
                    let mut data = spare.try_recv().unwrap_or_default();
                    data.clear();
                    for line in rgb.data.chunks(rgb.stride.max(1)).take(rgb.height as usize) {
                        data.extend_from_slice(line.get(..row).unwrap_or(line));
                    }
                    Ok(Packed {
                        index,
                        width: rgb.width,
                        height: rgb.height,
                        data,
                    })
                }
            },
        };
        let failed = item.is_err();
        if tx.send(item).is_err() || failed {
            return;
        }
        sent += 1;
    }
}

/// Track every frame of `video` (the `retake track VIDEO [--json OUT]` engine entry). Frames
/// without a usable face are flagged (`face: false`), never an error. Decoding runs on a
/// second thread, overlapping inference.
pub fn track_video(
    video: &Path,
    options: &TrackVideoOptions,
    ctx: &JobContext,
) -> Result<TrackReport, FaceError> {
    let models = FaceModels::load(&options.paths, options.threads)?;
    let mut tracker = FaceTracker::new(models, options.tracker);
    let mut reader = VideoReader::open(video)?;
    let (width, height) = (reader.info().width, reader.info().height);
    let total = options
        .max_frames
        .map_or(reader.frame_count(), |m| m.min(reader.frame_count()))
        .max(1);
    let start = Instant::now();
    let (tx, rx) = sync_channel(QUEUE);
    let (spare_tx, spare_rx) = channel();
    let frames = std::thread::scope(|scope| {
        let reader = &mut reader;
        scope.spawn(move || decode_frames(reader, video, options.max_frames, &tx, &spare_rx));
        let mut frames = Vec::new();
        for item in rx {
            ctx.check_cancelled().map_err(|_| FaceError::Cancelled)?;
            let packed = item?;
            let index = packed.index;
            let view =
                RgbView::packed(packed.width, packed.height, &packed.data).ok_or_else(|| {
                    FaceError::BadFrame {
                        path: video.to_path_buf(),
                        index,
                        width: packed.width,
                        height: packed.height,
                    }
                })?;
            let result = tracker.process(index, &view).map_err(|e| match e {
                FaceError::Inference { detail, .. } => FaceError::Inference {
                    path: video.to_path_buf(),
                    detail: format!("frame {index}: {detail}"),
                },
                other => other,
            })?;
            let _ = spare_tx.send(packed.data);
            frames.push(result);
            if frames.len() % 10 == 0 {
                ctx.report(frames.len() as f32 / total as f32, "tracking the face");
            }
        }
        Ok::<_, FaceError>(frames)
    })?;
    let seconds = start.elapsed().as_secs_f64();
    ctx.report(1.0, "tracking the face");
    Ok(TrackReport {
        source: video.to_path_buf(),
        width,
        height,
        fps_processed: if seconds > 0.0 {
            frames.len() as f64 / seconds
        } else {
            0.0
        },
        frames,
    })
}
