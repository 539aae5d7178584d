//! Conversion of any decoded or rendered frame to the encoders' `yuv420p` at the output
//! size, with a scaler kept per input format and size (frames change format mid-stream:
//! decoded source frames between rendered RGBA ones).

use ffmpeg_next as ff;
use std::path::Path;

use super::MediaError;

pub(crate) struct ToYuv420 {
    width: u32,
    height: u32,
    scaler: Option<ff::software::scaling::Context>,
    /// Format and size of the frames `scaler` converts.
    key: Option<(ff::format::Pixel, u32, u32)>,
}

impl ToYuv420 {
    pub(crate) fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            scaler: None,
            key: None,
        }
    }

    /// `frame` as yuv420p at the output size (a cheap reference copy when it already is).
    pub(crate) fn convert(
        &mut self,
        frame: &ff::frame::Video,
        dest: &Path,
    ) -> Result<ff::frame::Video, MediaError> {
        let key = (frame.format(), frame.width(), frame.height());
        if self.key != Some(key) {
            self.scaler = if key == (ff::format::Pixel::YUV420P, self.width, self.height) {
                None
            } else {
                Some(
                    ff::software::scaling::Context::get(
                        key.0,
                        key.1,
                        key.2,
                        ff::format::Pixel::YUV420P,
                        self.width,
                        self.height,
                        ff::software::scaling::Flags::BICUBIC,
                    )
                    .map_err(|e| MediaError::encode(dest, format!("pixel conversion: {e}")))?,
                )
            };
            self.key = Some(key);
        }
        match self.scaler.as_mut() {
            None => Ok(frame.clone()),
            Some(scaler) => {
                let mut converted = ff::frame::Video::empty();
                scaler
                    .run(frame, &mut converted)
                    .map_err(|e| MediaError::encode(dest, format!("pixel conversion: {e}")))?;
                Ok(converted)
            }
        }
    }
}
