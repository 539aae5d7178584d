//! Background media work for the editor: decoding the frame under the playhead (newest
//! request wins, older ones are skipped) and computing the waveform envelope. Results come
//! back over channels; the UI thread never decodes.
//!
//! Must not touch the document; it only reads the source video.

use std::path::PathBuf;

use crate::engine::job::JobHandle;
use crate::engine::project::audio_cache::{self, SourceAudio as Samples};
use crate::engine::project::Project;
use std::sync::mpsc::{channel, Receiver, Sender};

use crate::engine::media::{AudioReader, RgbaConverter, VideoFrame, VideoReader};

/// Longest side of preview frames (the viewer never needs the full 1920 px).
const PREVIEW_MAX_SIDE: u32 = 960;

pub struct DecodedFrame {
    pub index: u32,
    pub image: egui::ColorImage,
}

pub struct FrameSource {
    requests: Sender<u32>,
    frames: Receiver<Result<DecodedFrame, String>>,
}

impl FrameSource {
    pub fn spawn(video: PathBuf, repaint: egui::Context) -> Self {
        let (req_tx, req_rx) = channel::<u32>();
        let (out_tx, out_rx) = channel();
        std::thread::spawn(move || {
            let mut reader = match VideoReader::open(&video) {
                Ok(r) => r,
                Err(e) => {
                    let _ = out_tx.send(Err(e.to_string()));
                    return;
                }
            };
            let mut converter = RgbaConverter::default();
            while let Ok(mut index) = req_rx.recv() {
                while let Ok(newer) = req_rx.try_recv() {
                    index = newer;
                }
                let result = reader
                    .frame_at(index)
                    .map_err(|e| e.to_string())
                    .and_then(|f| to_image(&f, &mut converter))
                    .map(|image| DecodedFrame { index, image });
                if out_tx.send(result).is_err() {
                    return;
                }
                repaint.request_repaint();
            }
        });
        Self {
            requests: req_tx,
            frames: out_rx,
        }
    }

    pub fn request(&self, index: u32) {
        let _ = self.requests.send(index);
    }

    /// The newest decoded frame since the last call, if any.
    pub fn latest(&self) -> Option<Result<DecodedFrame, String>> {
        self.frames.try_iter().last()
    }
}

fn to_image(frame: &VideoFrame, converter: &mut RgbaConverter) -> Result<egui::ColorImage, String> {
    let img = converter
        .convert(frame, PREVIEW_MAX_SIDE)
        .map_err(|e| e.to_string())?;
    Ok(egui::ColorImage::from_rgba_unmultiplied(
        [img.width as usize, img.height as usize],
        &img.pixels,
    ))
}

/// Peak level of every 10 ms of the speech, for the waveform track.
pub struct Waveform {
    pub peaks: Vec<f32>,
    pub step_s: f64,
}

/// A loading job: `work`, then a repaint.
fn load<T: Send + 'static>(
    work: impl FnOnce() -> Result<T, String> + Send + 'static,
    repaint: egui::Context,
) -> JobHandle<Result<T, String>> {
    crate::engine::job::spawn(
        move |_| {
            let result = work();
            repaint.request_repaint();
            result
        },
        || {},
    )
}

/// Compute the waveform as a job.
pub fn spawn_waveform(
    video: PathBuf,
    repaint: egui::Context,
) -> JobHandle<Result<Waveform, String>> {
    load(
        move || {
            let reader = AudioReader::open(&video, Some(16_000), Some(1))
                .map_err(|e| e.to_string())?
                .ok_or_else(|| format!("{}: no audio", video.display()))?;
            let audio = reader.read_all().map_err(|e| e.to_string())?;
            let peaks = audio
                .data
                .chunks(160)
                .map(|c| c.iter().fold(0.0f32, |m, s| m.max(s.abs())))
                .collect();
            Ok(Waveform {
                peaks,
                step_s: 0.01,
            })
        },
        repaint,
    )
}

/// The source's audio at its own rate and channels (interleaved), for playback and for
/// rendering the edited output's audio: mapped from the project's audio cache (an hour of
/// stereo is 1.3 GB, which the editor never holds in memory), decoded into it if missing.
pub struct SourceAudio {
    pub samples: std::sync::Arc<Samples>,
    pub rate: u32,
    pub channels: u16,
}

pub fn spawn_source_audio(
    project: Project,
    rate: u32,
    channels: u16,
    repaint: egui::Context,
) -> JobHandle<Result<SourceAudio, String>> {
    load(
        move || {
            let samples = audio_cache::source_audio(&project, rate, channels)
                .map_err(|e| format!("{}: {e}", project.source_path().display()))?;
            Ok(SourceAudio {
                samples: std::sync::Arc::new(samples),
                rate,
                channels,
            })
        },
        repaint,
    )
}
