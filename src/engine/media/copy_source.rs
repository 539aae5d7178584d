//! A source video whose packets an export can copy (smart rendering): H.264 or HEVC in an
//! MP4/MOV, 8-bit 4:2:0. Output frames are timed by their order at the stream's average rate,
//! as the full re-encode times them, so a timestamp gap in the source (a concatenation's
//! joins) does not stop the copy. Opening it checks that and finds, at every
//! keyframe, what it starts (IDR, CRA or neither) and where its leading pictures begin;
//! [`CopySource::copy_packets`] then hands over the packets of a run of frames in decode
//! order, checking that they are exactly those frames.

use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::codec_record::extradata;
use super::error::open_input;
use super::nal::{key_kind, parse_sample_format, KeyKind, NalCodec, SampleFormat};
use super::packet_flags::is_discarded;
use super::probe::probe_with_table;
use super::video::rescale;
use super::{FrameTable, MediaError, MediaInfo};
use crate::timeline::copy_ranges::KeyPoint;

pub struct CopySource {
    path: PathBuf,
    info: MediaInfo,
    input: ff::format::context::Input,
    stream_index: usize,
    time_base: ff::Rational,
    table: FrameTable,
    format: SampleFormat,
    keys: Vec<KeyPoint>,
}

impl CopySource {
    /// The source at `path` ready for copying, or why its video cannot be copied (`Ok(Err)`:
    /// not an error, the export re-encodes instead). Errors are unreadable files.
    pub fn open(path: &Path) -> Result<Result<Self, String>, MediaError> {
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
        let params = stream.parameters();
        let codec = match params.id() {
            ff::codec::Id::H264 => NalCodec::H264,
            ff::codec::Id::HEVC => NalCodec::Hevc,
            other => {
                return Ok(Err(format!(
                    "its {} video is not H.264 or HEVC",
                    other.name()
                )))
            }
        };
        if !matches!(info.pixel_format.as_str(), "yuv420p" | "yuvj420p") {
            return Ok(Err(format!(
                "its pixels are {}, not 8-bit 4:2:0",
                info.pixel_format
            )));
        }
        if info.width % 2 == 1 || info.height % 2 == 1 {
            return Ok(Err(format!(
                "its frame size {}x{} is odd",
                info.width, info.height
            )));
        }
        let format = match parse_sample_format(codec, &extradata(&params)) {
            Ok(f) => f,
            Err(e) => return Ok(Err(e)),
        };
        drop(params);
        let mut source = Self {
            path: path.to_path_buf(),
            info,
            input,
            stream_index,
            time_base,
            table,
            format,
            keys: Vec::new(),
        };
        source.keys = source.scan_keys()?;
        Ok(Ok(source))
    }

    pub fn info(&self) -> &MediaInfo {
        &self.info
    }

    pub fn key_points(&self) -> &[KeyPoint] {
        &self.keys
    }

    pub fn codec(&self) -> NalCodec {
        self.format.codec
    }

    pub(crate) fn sample_format(&self) -> &SampleFormat {
        &self.format
    }

    /// How far the source's decode order runs ahead of display, in frames.
    pub fn reorder_depth(&self) -> usize {
        self.table.reorder_depth()
    }

    pub(crate) fn stream_parameters(&self) -> Option<ff::codec::Parameters> {
        self.input.stream(self.stream_index).map(|s| s.parameters())
    }

    fn error(&self, detail: impl Into<String>) -> MediaError {
        MediaError::StreamCopy {
            path: self.path.clone(),
            detail: detail.into(),
        }
    }

    fn seek(&mut self, pts: i64) -> Result<(), MediaError> {
        let us = rescale(
            pts,
            self.time_base,
            ff::Rational::new(1, ff::ffi::AV_TIME_BASE),
        );
        self.input
            .seek(us, ..us)
            .map_err(|e| MediaError::decode(&self.path, "a seek", e))
    }

    /// The next packet of the video stream, or `None` at the end.
    fn next_packet(&mut self) -> Result<Option<ff::Packet>, MediaError> {
        let mut packet = ff::Packet::empty();
        loop {
            match super::read_packet::read_packet(&mut packet, &mut self.input) {
                Ok(()) if packet.stream() == self.stream_index => return Ok(Some(packet)),
                Ok(()) => {}
                Err(ff::Error::Eof) => return Ok(None),
                Err(e) => return Err(MediaError::damaged(&self.path, e.to_string())),
            }
        }
    }

    /// Seek to the keyframe shown as frame `key` and return its packet.
    fn seek_to_key(&mut self, key: u32) -> Result<ff::Packet, MediaError> {
        let Some(pts) = self.table.pts(key as usize) else {
            return Err(self.error(format!("frame {key} is past the end")));
        };
        self.seek(pts)?;
        while let Some(p) = self.next_packet()? {
            let ts = p.pts().or(p.dts());
            if ts == Some(pts) {
                return Ok(p);
            }
            if ts.is_some_and(|t| t > pts) && !is_discarded(&p) {
                break;
            }
        }
        Err(self.error(format!(
            "the packet of keyframe {key} was not found after a seek"
        )))
    }

    /// Every shown keyframe: what it starts and where its leading pictures begin (the
    /// packets after it in decode order shown before it).
    fn scan_keys(&mut self) -> Result<Vec<KeyPoint>, MediaError> {
        let shown: Vec<u32> = self
            .table
            .keyframe_pts()
            .iter()
            .filter_map(|&pts| self.table.index_of(pts))
            .map(|i| i as u32)
            .collect();
        let mut keys = Vec::with_capacity(shown.len());
        for key in shown {
            let packet = self.seek_to_key(key)?;
            let kind = key_kind(&self.format, packet.data().unwrap_or(&[]))
                .map_err(|e| self.error(format!("keyframe {key}: {e}")))?;
            let mut leading_from = key;
            while let Some(p) = self.next_packet()? {
                let Some(i) = p.pts().and_then(|t| self.table.index_of(t)) else {
                    break;
                };
                if i as u32 > key {
                    break;
                }
                leading_from = leading_from.min(i as u32);
            }
            keys.push(KeyPoint {
                frame: key,
                leading_from,
                can_start: matches!(kind, KeyKind::Idr | KeyKind::Cra),
            });
        }
        Ok(keys)
    }

    /// The packets of source frames `first..first + len` in decode order, each with the
    /// frame it shows, given to `sink`. `first` is a startable keyframe; its leading
    /// pictures (shown before it) are skipped. Anything else out of the range is an error.
    pub(crate) fn copy_packets(
        &mut self,
        first: u32,
        len: usize,
        mut sink: impl FnMut(ff::Packet, u32) -> Result<(), MediaError>,
    ) -> Result<(), MediaError> {
        let end = first as usize + len;
        let mut packet = Some(self.seek_to_key(first)?);
        let mut copied = 0usize;
        // Leading pictures come right after their keyframe, before any later frame.
        let mut past_first = false;
        while copied < len {
            let p = match packet.take() {
                Some(p) => p,
                None => match self.next_packet()? {
                    Some(p) => p,
                    None => {
                        return Err(self.error(format!(
                            "the file ended after {copied} of the {len} frames from {first}"
                        )))
                    }
                },
            };
            let Some(shown) = p.pts().and_then(|t| self.table.index_of(t)) else {
                return Err(self.error(format!(
                    "a packet among frames {first}..{end} is not a shown frame"
                )));
            };
            if shown < first as usize && !past_first {
                continue; // a leading picture of the first keyframe
            }
            if shown < first as usize || shown >= end {
                return Err(self.error(format!(
                    "frame {shown} is decoded among frames {first}..{end}"
                )));
            }
            past_first |= shown > first as usize;
            copied += 1;
            sink(p, shown as u32)?;
        }
        Ok(())
    }
}
