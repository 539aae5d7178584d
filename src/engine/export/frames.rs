//! One output frame of an export, made: the source frame untouched outside edited
//! segments, or the renderer's frame (or the background where it could not draw a face)
//! with the label and mark inside them. Shared by the full re-encode and smart rendering,
//! so both paths produce the same pixels.

use std::collections::HashMap;
use std::time::Instant;

use super::source::BackgroundFrames;
use super::writer::Marker;
use super::ExportError;
use crate::engine::compose::{DonorCrop, FaceRig, FrameComposer, FrameRequest};
use crate::engine::media::VideoFrame;
use crate::timeline::plan::Plan;

/// A made frame, ready for an encoder.
pub(super) enum Made {
    /// The decoded source frame, unchanged.
    Source(VideoFrame),
    /// Rendered or labelled RGBA8 pixels.
    Rgba(Vec<u8>),
}

pub(super) struct FrameMaker<'a> {
    pub frames: BackgroundFrames,
    pub rig: Option<&'a FaceRig>,
    pub composer: Option<FrameComposer>,
    pub donor_of: Vec<Option<u32>>,
    pub crops: HashMap<u32, DonorCrop>,
    /// The synthesized segment of each output frame.
    pub in_segment: Vec<Option<usize>>,
    pub marker: &'a Marker,
    /// Edited frames the renderer could not redraw.
    pub kept: u32,
    pub render_s: f64,
    pub watermark_s: f64,
}

impl FrameMaker<'_> {
    /// Output frame `k` of `plan`.
    pub fn make(&mut self, plan: &Plan, k: usize) -> Result<Made, ExportError> {
        let Some(f) = plan.frames.get(k) else {
            return Err(ExportError::Write {
                path: "plan".into(),
                detail: format!("output frame {k} is past the plan's end"),
            });
        };
        let segment = self.in_segment.get(k).copied().flatten();
        match (segment, self.rig, self.composer.as_mut()) {
            (Some(segment), Some(rig), Some(composer)) => {
                if k == 0 || self.in_segment.get(k - 1).copied().flatten() != Some(segment) {
                    composer.reset_history();
                }
                let rgba = self.frames.rgba(f.background.0)?;
                let t = Instant::now();
                let req_frame = FrameRequest {
                    background: f.background.0,
                    background_rgba: rgba,
                    expression: &f.expression,
                    donor: self.donor_of[k].and_then(|d| self.crops.get(&d)),
                };
                let rendered = if f.expression.is_empty() {
                    None
                } else {
                    composer.render(rig, &req_frame)?.map(<[u8]>::to_vec)
                };
                self.render_s += t.elapsed().as_secs_f64();
                let mut pixels = match rendered {
                    Some(p) => p,
                    None => {
                        self.kept += 1;
                        rgba.to_vec()
                    }
                };
                let t = Instant::now();
                self.marker.mark(&mut pixels, segment)?;
                self.watermark_s += t.elapsed().as_secs_f64();
                Ok(Made::Rgba(pixels))
            }
            _ if self.marker.labels_whole_video() => {
                let mut pixels = self.frames.rgba(f.background.0)?.to_vec();
                let t = Instant::now();
                self.marker.label_only(&mut pixels)?;
                self.watermark_s += t.elapsed().as_secs_f64();
                Ok(Made::Rgba(pixels))
            }
            _ => Ok(Made::Source(self.frames.frame(f.background.0)?)),
        }
    }
}
