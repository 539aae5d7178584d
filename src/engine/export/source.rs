//! Background frames of an export, read in plan order: the decoded frame (sent to the encoder
//! untouched outside edited regions) and, on demand, its RGBA pixels for the GPU. Retimed
//! plans repeat and skip frames, so the last frame is kept.

use std::path::Path;

use crate::engine::media::{MediaError, RgbaConverter, VideoFrame, VideoReader};

pub struct BackgroundFrames {
    reader: VideoReader,
    converter: RgbaConverter,
    current: Option<(u32, VideoFrame)>,
    rgba: Option<(u32, Vec<u8>)>,
}

impl BackgroundFrames {
    pub fn open(path: &Path) -> Result<Self, MediaError> {
        Ok(Self {
            reader: VideoReader::open(path)?,
            converter: RgbaConverter::default(),
            current: None,
            rgba: None,
        })
    }

    /// Decoded source frame `i` (a copy of the frame's references; cheap).
    pub fn frame(&mut self, i: u32) -> Result<VideoFrame, MediaError> {
        if let Some((j, f)) = &self.current {
            if *j == i {
                return Ok(f.clone());
            }
        }
        let f = self.reader.frame_at(i)?;
        self.current = Some((i, f.clone()));
        Ok(f)
    }

    /// RGBA8 pixels of source frame `i`.
    pub fn rgba(&mut self, i: u32) -> Result<&[u8], MediaError> {
        if self.rgba.as_ref().is_none_or(|(j, _)| *j != i) {
            let f = self.frame(i)?;
            let img = self.converter.convert(&f, u32::MAX)?;
            self.rgba = Some((i, img.pixels));
        }
        Ok(self.rgba.as_ref().map(|(_, p)| p.as_slice()).unwrap_or(&[]))
    }
}
