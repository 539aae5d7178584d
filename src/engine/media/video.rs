//! `VideoReader`: decoded video frames, sequentially or by frame index.
//!
//! Random access seeks to the keyframe at or before the wanted frame (from the
//! [`FrameTable`]) and decodes forward, so `frame_at(i)` returns exactly frame `i` of
//! presentation order, for any codec FFmpeg decodes. Sequential reads after a `frame_at`
//! continue from there without seeking.

use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::error::open_input;
use super::probe::probe_with_table;
use super::{FrameTable, MediaError, MediaInfo};

/// How many times a seek may step one keyframe further back when decoding started after
/// the wanted frame, before decoding from the start of the file.
const MAX_SEEK_RETRIES: usize = 3;

pub struct VideoReader {
    path: PathBuf,
    info: MediaInfo,
    table: FrameTable,
    input: ff::format::context::Input,
    decoder: ff::decoder::Video,
    stream_index: usize,
    time_base: ff::Rational,
    /// Frames with a lower index are dropped (they precede the target after a seek).
    skip_before: usize,
    /// Index the next decoded frame gets when its timestamp is not in the table.
    fallback_index: usize,
    /// Index one past the last frame returned; where sequential reading continues.
    position: usize,
    eof_sent: bool,
}

impl VideoReader {
    pub fn open(path: &Path) -> Result<Self, MediaError> {
        let (info, table) = probe_with_table(path)?;
        let input = open_input(path)?;
        let stream = input
            .streams()
            .best(ff::media::Type::Video)
            .ok_or_else(|| MediaError::NoVideo {
                path: path.to_path_buf(),
            })?;
        let stream_index = stream.index();
        let time_base = stream.time_base();
        let mut ctx = ff::codec::context::Context::from_parameters(stream.parameters())
            .map_err(|e| MediaError::decode(path, "the video stream", e))?;
        ctx.set_threading(ff::threading::Config {
            kind: ff::threading::Type::Frame,
            count: 0,
            ..Default::default()
        });
        let decoder = ctx
            .decoder()
            .video()
            .map_err(|e| MediaError::decode(path, "the video stream", e))?;
        Ok(Self {
            path: path.to_path_buf(),
            info,
            table,
            input,
            decoder,
            stream_index,
            time_base,
            skip_before: 0,
            fallback_index: 0,
            position: 0,
            eof_sent: false,
        })
    }

    pub fn info(&self) -> &MediaInfo {
        &self.info
    }

    pub fn frame_count(&self) -> u32 {
        self.info.frames
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The next frame in presentation order with its index, or `None` after the last one.
    pub fn next_frame(&mut self) -> Result<Option<(u32, ff::frame::Video)>, MediaError> {
        loop {
            let mut frame = ff::frame::Video::empty();
            match self.decoder.receive_frame(&mut frame) {
                Ok(()) => {
                    if self.is_hidden_preroll(&frame) {
                        continue;
                    }
                    let index = self.index_of_decoded(&frame);
                    self.fallback_index = index + 1;
                    if index < self.skip_before {
                        continue;
                    }
                    self.position = index + 1;
                    return Ok(Some((index as u32, frame)));
                }
                Err(ff::Error::Eof) => return Ok(None),
                Err(ff::Error::Other { errno }) if errno == ff::ffi::EAGAIN => self.feed()?,
                Err(e) => return Err(MediaError::decode(&self.path, "a video frame", e)),
            }
        }
    }

    /// Exactly frame `index` (0-based, presentation order).
    pub fn frame_at(&mut self, index: u32) -> Result<ff::frame::Video, MediaError> {
        let i = index as usize;
        if i >= self.table.len() {
            return Err(MediaError::FrameOutOfRange {
                path: self.path.clone(),
                index,
                frames: self.info.frames,
            });
        }
        let reachable_forward =
            i >= self.position && self.table.seek_target(i, 0) <= self.pts_of(self.position);
        if !reachable_forward {
            self.seek_to_frame(i, 0)?;
        }
        for back in 0..=MAX_SEEK_RETRIES + 1 {
            self.skip_before = i;
            match self.next_frame()? {
                Some((got, frame)) if got as usize == i => return Ok(frame),
                _ if back < MAX_SEEK_RETRIES => self.seek_to_frame(i, back + 1)?,
                _ => self.seek_to_start()?,
            }
        }
        Err(MediaError::decode(
            &self.path,
            format!("frame {index}"),
            "decoding from the start of the file never reached it",
        ))
    }

    fn pts_of(&self, i: usize) -> i64 {
        self.table.pts(i).unwrap_or(i64::MAX)
    }

    /// A frame an edit list hides (decoders normally drop them; this holds where one does not).
    fn is_hidden_preroll(&self, frame: &ff::frame::Video) -> bool {
        frame
            .timestamp()
            .or(frame.pts())
            .is_some_and(|ts| self.table.is_before_first(ts))
    }

    fn index_of_decoded(&self, frame: &ff::frame::Video) -> usize {
        frame
            .timestamp()
            .or(frame.pts())
            .and_then(|ts| self.table.index_of(ts))
            .unwrap_or(self.fallback_index)
    }

    fn feed(&mut self) -> Result<(), MediaError> {
        let mut packet = ff::Packet::empty();
        loop {
            match super::read_packet::read_packet(&mut packet, &mut self.input) {
                Ok(()) if packet.stream() == self.stream_index => {
                    return match self.decoder.send_packet(&packet) {
                        Ok(()) | Err(ff::Error::InvalidData) => Ok(()),
                        Err(e) => Err(MediaError::decode(&self.path, "a video packet", e)),
                    };
                }
                Ok(()) => continue,
                Err(ff::Error::Eof) => {
                    if !self.eof_sent {
                        self.eof_sent = true;
                        self.decoder
                            .send_eof()
                            .map_err(|e| MediaError::decode(&self.path, "the end of video", e))?;
                    }
                    return Ok(());
                }
                Err(e) => {
                    return Err(MediaError::damaged(
                        &self.path,
                        format!("reading a video packet: {e}"),
                    ))
                }
            }
        }
    }

    fn seek_to_frame(&mut self, i: usize, back: usize) -> Result<(), MediaError> {
        let pts = self.table.seek_target(i, back);
        let us = rescale(
            pts,
            self.time_base,
            ff::Rational::new(1, ff::ffi::AV_TIME_BASE),
        );
        self.seek_raw(us)?;
        self.fallback_index = self.table.index_at_or_before(pts);
        Ok(())
    }

    fn seek_to_start(&mut self) -> Result<(), MediaError> {
        self.input
            .seek(i64::MIN, ..i64::MIN + 1)
            .or_else(|_| self.input.seek(0, ..0))
            .map_err(|e| MediaError::decode(&self.path, "a seek to the start", e))?;
        self.reset_decoder();
        self.fallback_index = 0;
        Ok(())
    }

    fn seek_raw(&mut self, us: i64) -> Result<(), MediaError> {
        self.input
            .seek(us, ..us)
            .map_err(|e| MediaError::decode(&self.path, "a seek", e))?;
        self.reset_decoder();
        Ok(())
    }

    fn reset_decoder(&mut self) {
        self.decoder.flush();
        self.eof_sent = false;
        self.position = 0;
    }
}

/// `ts` in time base `from`, converted to time base `to`, rounded down.
pub(crate) fn rescale(ts: i64, from: ff::Rational, to: ff::Rational) -> i64 {
    let num = ts as i128 * from.numerator() as i128 * to.denominator() as i128;
    let den = from.denominator() as i128 * to.numerator() as i128;
    if den == 0 {
        return ts;
    }
    num.div_euclid(den) as i64
}
