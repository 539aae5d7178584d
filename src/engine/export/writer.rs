//! The export's encoder: H.264/AAC MP4 with the synthetic-media tags, and the only place
//! frames get their watermark (label and invisible mark, per segment payload). Audio is
//! interleaved with the video as it goes.

use std::path::{Path, PathBuf};

use crate::engine::media::{
    frame_from_rgba, AudioSettings, MediaError, Mp4Writer, VideoFrame, VideoSettings,
};
use crate::engine::project::Project;
use crate::engine::signing::Sealer;
use crate::engine::watermark::{
    mark_synthesized_frame, InvisibleMark, Label, LabelOptions, Payload, WatermarkError,
};
use crate::timeline::plan::{audio_samples_for_frames, Plan};

use super::ExportError;

/// Where the visible label goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelScope {
    /// Only on synthesized (edited) frames.
    #[default]
    Synthesized,
    /// On every frame of the video.
    WholeVideo,
}

/// The user's choices about the watermark's form (never whether).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WatermarkOptions {
    pub label: LabelOptions,
    pub scope: LabelScope,
}

/// The invisible mark's project id: the first 32 bits of the source's SHA-256.
pub fn project_id(project: &Project) -> u32 {
    let hex = project.meta.source.sha256.get(..8).unwrap_or("0");
    u32::from_str_radix(hex, 16).unwrap_or(0)
}

/// Quality of the export: visually lossless H.264, at a preset that keeps 1080p near real time
/// on two cores.
const CRF: u8 = 17;
const PRESET: &str = "veryfast";

/// The watermark of an export: the visible label and one invisible mark per synthesized
/// segment. The only way frames get marked.
pub struct Marker {
    label: Label,
    marks: Vec<InvisibleMark>,
    scope: LabelScope,
}

impl Marker {
    pub fn new(
        width: u32,
        height: u32,
        project: &Project,
        segments: usize,
        options: &WatermarkOptions,
    ) -> Result<Self, WatermarkError> {
        let id = project_id(project);
        let marks = (0..segments)
            .map(|s| {
                InvisibleMark::new(
                    width,
                    height,
                    Payload {
                        project_id: id,
                        segment: s.min(u16::MAX as usize) as u16,
                    },
                )
            })
            .collect();
        Ok(Self {
            label: Label::new(width, height, &options.label)?,
            marks,
            scope: options.scope,
        })
    }

    pub fn labels_whole_video(&self) -> bool {
        self.scope == LabelScope::WholeVideo
    }

    /// Label and invisible mark of segment `segment` on an edited frame.
    pub fn mark(&self, rgba: &mut [u8], segment: usize) -> Result<(), WatermarkError> {
        match self.marks.get(segment) {
            Some(mark) => mark_synthesized_frame(rgba, &self.label, mark),
            None => Err(WatermarkError::NoSuchSegment {
                segment,
                segments: self.marks.len(),
            }),
        }
    }

    /// The label alone (whole-video scope, on frames that are not edited).
    pub fn label_only(&self, rgba: &mut [u8]) -> Result<(), WatermarkError> {
        self.label.draw(rgba)
    }
}

/// The MP4 tags of an export to `out`: synthetic or not, the synthetic ranges, the source
/// hash, the project id and the provenance file's name.
pub fn export_tags(
    out: &Path,
    project: &Project,
    fps: f64,
    segments: &[(usize, usize)],
) -> Vec<(String, String)> {
    let synthetic = !segments.is_empty();
    let mut tags = vec![(
        "comment".to_owned(),
        if synthetic {
            format!(
                "AI-edited: synthetically edited with retake {} (contains synthesized frames; see the provenance file)",
                env!("CARGO_PKG_VERSION")
            )
        } else {
            "retake: source video, no synthesized frames".to_owned()
        },
    )];
    if synthetic {
        tags.push(("retake_synthetic".into(), "1".into()));
        tags.push(("retake_synthetic_ranges".into(), ranges_tag(fps, segments)));
        tags.push((
            "retake_source_sha256".into(),
            project.meta.source.sha256.clone(),
        ));
        tags.push((
            "retake_project_id".into(),
            format!("{:08x}", project_id(project)),
        ));
        tags.push((
            "retake_provenance".into(),
            super::provenance_path(out)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ));
    }
    tags
}

pub struct MarkedWriter {
    writer: Mp4Writer,
    marker: Marker,
    fps: crate::timeline::Rational,
    sample_rate: u32,
    channels: usize,
    audio_sent: u64,
    has_audio: bool,
}

fn ranges_tag(fps: f64, segments: &[(usize, usize)]) -> String {
    let r: Vec<String> = segments
        .iter()
        .map(|&(a, b)| format!("[{:.3},{:.3}]", a as f64 / fps, b as f64 / fps))
        .collect();
    format!("[{}]", r.join(","))
}

/// What the writer needs to know about the output.
pub struct OutputSpec<'a> {
    pub fps: crate::timeline::Rational,
    pub width: u32,
    pub height: u32,
    /// `None`: no audio track.
    pub audio: Option<(u32, u16)>,
    /// Output frame runs `[a, b)` that are synthesized (one invisible-mark segment each).
    pub segments: &'a [(usize, usize)],
}

impl MarkedWriter {
    /// The writer of a plan's export.
    pub fn create(
        out: &Path,
        project: &Project,
        plan: &Plan,
        segments: &[(usize, usize)],
        options: &WatermarkOptions,
        silent: bool,
        sealer: Sealer,
    ) -> Result<Self, ExportError> {
        let spec = OutputSpec {
            fps: plan.fps_rational,
            width: project.meta.media.width,
            height: project.meta.media.height,
            audio: (!silent && plan.sample_rate > 0).then_some((plan.sample_rate, plan.channels)),
            segments,
        };
        Self::with_spec(out, project, &spec, options, sealer)
    }

    /// A writer of synthesized frames to `out`: every frame it is sent for a segment gets
    /// the label and the mark ([`MarkedWriter::mark`]), and the finished file is signed by
    /// `sealer` (its C2PA manifest) before it is moved into place.
    pub fn with_spec(
        out: &Path,
        project: &Project,
        spec: &OutputSpec<'_>,
        options: &WatermarkOptions,
        sealer: Sealer,
    ) -> Result<Self, ExportError> {
        let segments = spec.segments;
        let fps = spec.fps.num as f64 / spec.fps.den.max(1) as f64;
        let (w, h) = (spec.width & !1, spec.height & !1);
        let tags = export_tags(out, project, fps, segments);
        let audio = spec.audio.map(|(rate, channels)| AudioSettings {
            sample_rate: rate,
            channels,
            bit_rate: 96_000 * channels as usize,
        });
        let mut writer = Mp4Writer::create(
            out,
            VideoSettings {
                width: w,
                height: h,
                fps: spec.fps,
                crf: CRF,
                preset: PRESET.into(),
            },
            audio,
            tags,
        )?;
        writer.seal_with(sealer.into_seal());
        let (sample_rate, channels) = spec.audio.unwrap_or((0, 1));
        Ok(Self {
            writer,
            marker: Marker::new(spec.width, spec.height, project, segments.len(), options)?,
            fps: spec.fps,
            sample_rate,
            channels: channels.max(1) as usize,
            audio_sent: 0,
            has_audio: spec.audio.is_some(),
        })
    }

    pub fn marker(&self) -> &Marker {
        &self.marker
    }

    pub fn labels_whole_video(&self) -> bool {
        self.marker.labels_whole_video()
    }

    /// Label and invisible mark of segment `segment` on an edited frame.
    pub fn mark(&self, rgba: &mut [u8], segment: usize) -> Result<(), WatermarkError> {
        self.marker.mark(rgba, segment)
    }

    /// The label alone (whole-video scope, on frames that are not edited).
    pub fn label_only(&self, rgba: &mut [u8]) -> Result<(), WatermarkError> {
        self.marker.label_only(rgba)
    }

    pub fn send_rgba(&mut self, rgba: &[u8], w: u32, h: u32) -> Result<(), MediaError> {
        let frame = frame_from_rgba(rgba, w, h)?;
        self.writer.send_video_frame(&frame)
    }

    pub fn send_frame(&mut self, frame: &VideoFrame) -> Result<(), MediaError> {
        self.writer.send_video_frame(frame)
    }

    /// Send the plan's audio up to the end of output frame `frames` (interleaved `audio`).
    pub fn send_audio_until(&mut self, audio: &[f32], frames: usize) -> Result<(), MediaError> {
        if !self.has_audio {
            return Ok(());
        }
        let until = audio_samples_for_frames(frames as u64, self.sample_rate, self.fps);
        let total = (audio.len() / self.channels) as u64;
        let until = until.min(total);
        if until > self.audio_sent {
            let (a, b) = (
                self.audio_sent as usize * self.channels,
                until as usize * self.channels,
            );
            self.writer.send_audio(&audio[a..b])?;
            self.audio_sent = until;
        }
        Ok(())
    }

    /// Send the rest of the audio, flush, and move the file into place.
    pub fn finish(mut self, audio: &[f32]) -> Result<PathBuf, MediaError> {
        if self.has_audio {
            let rest = self.audio_sent as usize * self.channels;
            if rest < audio.len() {
                self.writer.send_audio(&audio[rest..])?;
            }
        }
        self.writer.finish()
    }
}
