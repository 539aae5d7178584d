//! Decoded frames as tightly packed RGBA8 pixels (for previews, the GPU and image tests),
//! optionally downscaled so the longer side fits a limit.

use ffmpeg_next as ff;

use super::MediaError;

/// RGBA8 pixels, row-major, no padding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbaImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

/// The size [`RgbaConverter::convert`] gives a `w × h` frame for `max_side`: scaled down
/// (never up) so that its longer side is at most `max_side`.
pub fn scaled_size(w: u32, h: u32, max_side: u32) -> (u32, u32) {
    let scale = (max_side as f32 / w.max(h).max(1) as f32).min(1.0);
    (
        ((w as f32 * scale) as u32).max(1),
        ((h as f32 * scale) as u32).max(1),
    )
}

/// Converts frames of one size and format; rebuilds its scaler when they change.
#[derive(Default)]
pub struct RgbaConverter {
    scaler: Option<(
        ff::software::scaling::Context,
        (u32, u32, ff::format::Pixel, u32),
    )>,
}

impl RgbaConverter {
    /// `frame` as RGBA, scaled down (never up) so that its longer side is at most `max_side`.
    pub fn convert(
        &mut self,
        frame: &ff::frame::Video,
        max_side: u32,
    ) -> Result<RgbaImage, MediaError> {
        let (w, h) = (frame.width(), frame.height());
        let key = (w, h, frame.format(), max_side);
        let err = |e: ff::Error| MediaError::Decode {
            path: "decoded frame".into(),
            what: "RGBA conversion".into(),
            detail: e.to_string(),
        };
        if self.scaler.as_ref().is_none_or(|(_, k)| *k != key) {
            let (ow, oh) = scaled_size(w, h, max_side);
            let ctx = ff::software::scaling::Context::get(
                frame.format(),
                w,
                h,
                ff::format::Pixel::RGBA,
                ow,
                oh,
                ff::software::scaling::Flags::BILINEAR,
            )
            .map_err(err)?;
            self.scaler = Some((ctx, key));
        }
        let mut rgba = ff::frame::Video::empty();
        if let Some((ctx, _)) = self.scaler.as_mut() {
            ctx.run(frame, &mut rgba).map_err(err)?;
        }
        let (ow, oh) = (rgba.width() as usize, rgba.height() as usize);
        let stride = rgba.stride(0);
        let data = rgba.data(0);
        let mut pixels = Vec::with_capacity(ow * oh * 4);
        for y in 0..oh {
            pixels.extend_from_slice(&data[y * stride..y * stride + ow * 4]);
        }
        Ok(RgbaImage {
            width: ow as u32,
            height: oh as u32,
            pixels,
        })
    }
}

/// An RGBA8 picture (`width × height`, tightly packed) as a frame the encoder takes.
pub fn frame_from_rgba(
    rgba: &[u8],
    width: u32,
    height: u32,
) -> Result<ff::frame::Video, MediaError> {
    let row = width as usize * 4;
    if rgba.len() != row * height as usize {
        return Err(MediaError::Decode {
            path: "rendered frame".into(),
            what: "RGBA frame".into(),
            detail: format!(
                "{} bytes, expected {} for {width}x{height}",
                rgba.len(),
                row * height as usize
            ),
        });
    }
    let mut frame = ff::frame::Video::new(ff::format::Pixel::RGBA, width, height);
    let stride = frame.stride(0);
    let data = frame.data_mut(0);
    for (y, src) in rgba.chunks_exact(row).enumerate() {
        data[y * stride..y * stride + row].copy_from_slice(src);
    }
    Ok(frame)
}
