//! `Mp4Writer`: H.264 (libx264) video and AAC audio into an MP4, written atomically.
//!
//! Shaped like the codecs: frames and samples are sent in, packets are drained to the
//! muxer as they come out, so memory stays flat. The file is written under a temporary name
//! in the destination folder and only renamed into place by [`Mp4Writer::finish`]; an error
//! or a dropped writer leaves no partial output.

use ff::util::channel_layout::ChannelLayout;
use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::MediaError;
use crate::engine::atomic::PendingFile;
use crate::timeline::Rational;

#[derive(Debug, Clone, PartialEq)]
pub struct VideoSettings {
    pub width: u32,
    pub height: u32,
    pub fps: Rational,
    /// x264 constant rate factor (0 = lossless, 18 ≈ visually lossless, 23 = x264 default).
    pub crf: u8,
    pub preset: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AudioSettings {
    pub sample_rate: u32,
    pub channels: u16,
    pub bit_rate: usize,
}

struct AudioOut {
    encoder: ff::encoder::Audio,
    stream_index: usize,
    channels: usize,
    frame_size: usize,
    /// Samples waiting for a full encoder frame, one buffer per channel.
    fifo: Vec<Vec<f32>>,
    next_pts: i64,
}

struct VideoOut {
    encoder: ff::encoder::Video,
    stream_index: usize,
    scaler: Option<ff::software::scaling::Context>,
    /// Format and size of the frames `scaler` converts.
    source_key: (ff::format::Pixel, u32, u32),
}

/// Streams are opened at the first video frame (its colour tags go into the stream), so
/// audio sent before it waits in the FIFO.
pub struct Mp4Writer {
    pending: PendingFile,
    dest: PathBuf,
    output: ff::format::context::Output,
    video_settings: VideoSettings,
    audio_settings: Option<AudioSettings>,
    metadata: Vec<(String, String)>,
    video: Option<VideoOut>,
    audio: Option<AudioOut>,
    early_audio: Vec<f32>,
    next_video_pts: i64,
}

impl Mp4Writer {
    /// Prepare writing `dest`. Fails at once when the folder is not writable.
    pub fn create(
        dest: &Path,
        video: VideoSettings,
        audio: Option<AudioSettings>,
        metadata: Vec<(String, String)>,
    ) -> Result<Self, MediaError> {
        super::init();
        if !video.width.is_multiple_of(2)
            || !video.height.is_multiple_of(2)
            || video.width == 0
            || video.height == 0
        {
            return Err(MediaError::encode(
                dest,
                format!(
                    "H.264 4:2:0 needs even frame sizes, got {}x{}",
                    video.width, video.height
                ),
            ));
        }
        let pending = PendingFile::new(dest).map_err(|e| MediaError::Io {
            path: dest.to_path_buf(),
            source: e,
        })?;
        let output = ff::format::output_as(pending.temp_path(), "mp4")
            .map_err(|e| MediaError::encode(dest, e))?;
        Ok(Self {
            pending,
            dest: dest.to_path_buf(),
            output,
            video_settings: video,
            audio_settings: audio,
            metadata,
            video: None,
            audio: None,
            early_audio: Vec::new(),
            next_video_pts: 0,
        })
    }

    /// Encode one video frame (any pixel format; converted to yuv420p when needed). Frames
    /// are timed by their order: the n-th frame sent is shown at n / fps.
    pub fn send_video_frame(&mut self, frame: &ff::frame::Video) -> Result<(), MediaError> {
        if self.video.is_none() {
            self.open_streams(frame)?;
        }
        let dest = self.dest.clone();
        let Some(v) = self.video.as_mut() else {
            return Err(MediaError::encode(&dest, "video stream not open"));
        };
        // Frames may change format mid-stream (decoded source frames between rendered RGBA
        // ones): convert each with a scaler for its own format and size.
        let (tw, th) = (self.video_settings.width, self.video_settings.height);
        let key = (frame.format(), frame.width(), frame.height());
        if key != v.source_key {
            v.scaler = if key == (ff::format::Pixel::YUV420P, tw, th) {
                None
            } else {
                Some(
                    ff::software::scaling::Context::get(
                        key.0,
                        key.1,
                        key.2,
                        ff::format::Pixel::YUV420P,
                        tw,
                        th,
                        ff::software::scaling::Flags::BICUBIC,
                    )
                    .map_err(|e| MediaError::encode(&dest, format!("pixel conversion: {e}")))?,
                )
            };
            v.source_key = key;
        }
        let mut converted;
        let source = if let Some(scaler) = v.scaler.as_mut() {
            converted = ff::frame::Video::empty();
            scaler
                .run(frame, &mut converted)
                .map_err(|e| MediaError::encode(&dest, format!("pixel conversion: {e}")))?;
            &mut converted
        } else {
            converted = frame.clone();
            &mut converted
        };
        source.set_pts(Some(self.next_video_pts));
        source.set_kind(ff::picture::Type::None);
        self.next_video_pts += 1;
        v.encoder
            .send_frame(source)
            .map_err(|e| MediaError::encode(&dest, e))?;
        self.drain_video()
    }

    /// Queue interleaved `f32` samples (in the [`AudioSettings`] layout) for encoding.
    pub fn send_audio(&mut self, interleaved: &[f32]) -> Result<(), MediaError> {
        if self.audio_settings.is_none() {
            return Err(MediaError::encode(
                &self.dest,
                "this writer has no audio track",
            ));
        }
        let Some(a) = self.audio.as_mut() else {
            self.early_audio.extend_from_slice(interleaved);
            return Ok(());
        };
        for (i, s) in interleaved.iter().enumerate() {
            a.fifo[i % a.channels].push(*s);
        }
        self.encode_audio_frames(false)
    }

    /// Flush the encoders, finish the file and move it into place.
    pub fn finish(mut self) -> Result<PathBuf, MediaError> {
        if self.video.is_none() {
            return Err(MediaError::encode(
                &self.dest,
                "no video frames were written",
            ));
        }
        self.encode_audio_frames(true)?;
        if let Some(a) = self.audio.as_mut() {
            a.encoder
                .send_eof()
                .map_err(|e| MediaError::encode(&self.dest, e))?;
        }
        self.drain_audio()?;
        if let Some(v) = self.video.as_mut() {
            v.encoder
                .send_eof()
                .map_err(|e| MediaError::encode(&self.dest, e))?;
        }
        self.drain_video()?;
        self.output
            .write_trailer()
            .map_err(|e| MediaError::encode(&self.dest, e))?;
        let dest = self.dest.clone();
        self.pending.commit().map_err(|e| MediaError::Io {
            path: dest.clone(),
            source: e,
        })?;
        Ok(dest)
    }

    fn open_streams(&mut self, first: &ff::frame::Video) -> Result<(), MediaError> {
        let dest = self.dest.clone();
        let s = self.video_settings.clone();
        let global_header = self
            .output
            .format()
            .flags()
            .contains(ff::format::Flags::GLOBAL_HEADER);

        let codec = ff::encoder::find_by_name("libx264")
            .ok_or_else(|| MediaError::encode(&dest, "FFmpeg was built without libx264"))?;
        let mut ctx = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()
            .map_err(|e| MediaError::encode(&dest, e))?;
        let tb = ff::Rational::new(s.fps.den as i32, s.fps.num as i32);
        ctx.set_width(s.width);
        ctx.set_height(s.height);
        ctx.set_format(ff::format::Pixel::YUV420P);
        ctx.set_time_base(tb);
        ctx.set_frame_rate(Some(ff::Rational::new(s.fps.num as i32, s.fps.den as i32)));
        ctx.set_color_range(first.color_range());
        ctx.set_colorspace(first.color_space());
        if global_header {
            ctx.set_flags(ff::codec::Flags::GLOBAL_HEADER);
        }
        let mut opts = ff::Dictionary::new();
        opts.set("crf", &s.crf.to_string());
        opts.set("preset", &s.preset);
        let encoder = ctx
            .open_with(opts)
            .map_err(|e| MediaError::encode(&dest, format!("opening libx264: {e}")))?;
        let mut stream = self
            .output
            .add_stream(codec)
            .map_err(|e| MediaError::encode(&dest, e))?;
        stream.set_parameters(&encoder);
        stream.set_time_base(tb);
        let video_index = stream.index();

        let needs_scaling = first.format() != ff::format::Pixel::YUV420P
            || first.width() != s.width
            || first.height() != s.height;
        let scaler = if needs_scaling {
            Some(
                ff::software::scaling::Context::get(
                    first.format(),
                    first.width(),
                    first.height(),
                    ff::format::Pixel::YUV420P,
                    s.width,
                    s.height,
                    ff::software::scaling::Flags::BICUBIC,
                )
                .map_err(|e| MediaError::encode(&dest, format!("pixel conversion: {e}")))?,
            )
        } else {
            None
        };
        self.video = Some(VideoOut {
            encoder,
            stream_index: video_index,
            source_key: (first.format(), first.width(), first.height()),
            scaler,
        });

        if let Some(a) = self.audio_settings.clone() {
            self.audio = Some(self.open_audio(&a, global_header)?);
        }

        let mut meta = ff::Dictionary::new();
        for (k, v) in &self.metadata {
            meta.set(k, v);
        }
        self.output.set_metadata(meta);
        let mut header_opts = ff::Dictionary::new();
        header_opts.set("movflags", "+faststart+use_metadata_tags");
        self.output
            .write_header_with(header_opts)
            .map_err(|e| MediaError::encode(&dest, format!("writing the MP4 header: {e}")))?;

        let early = std::mem::take(&mut self.early_audio);
        if !early.is_empty() {
            self.send_audio(&early)?;
        }
        Ok(())
    }

    fn open_audio(
        &mut self,
        a: &AudioSettings,
        global_header: bool,
    ) -> Result<AudioOut, MediaError> {
        let dest = self.dest.clone();
        let codec = ff::encoder::find(ff::codec::Id::AAC)
            .ok_or_else(|| MediaError::encode(&dest, "FFmpeg was built without an AAC encoder"))?;
        let mut ctx = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .audio()
            .map_err(|e| MediaError::encode(&dest, e))?;
        let layout = ChannelLayout::default(i32::from(a.channels));
        ctx.set_rate(a.sample_rate as i32);
        ctx.set_channel_layout(layout);
        ctx.set_format(ff::format::Sample::F32(ff::format::sample::Type::Planar));
        ctx.set_bit_rate(a.bit_rate);
        ctx.set_time_base(ff::Rational::new(1, a.sample_rate as i32));
        if global_header {
            ctx.set_flags(ff::codec::Flags::GLOBAL_HEADER);
        }
        let encoder = ctx
            .open_as(codec)
            .map_err(|e| MediaError::encode(&dest, format!("opening the AAC encoder: {e}")))?;
        let frame_size = (encoder.frame_size() as usize).max(1);
        let mut stream = self
            .output
            .add_stream(codec)
            .map_err(|e| MediaError::encode(&dest, e))?;
        stream.set_parameters(&encoder);
        stream.set_time_base(ff::Rational::new(1, a.sample_rate as i32));
        Ok(AudioOut {
            encoder,
            stream_index: stream.index(),
            channels: a.channels as usize,
            frame_size,
            fifo: vec![Vec::new(); a.channels as usize],
            next_pts: 0,
        })
    }

    fn encode_audio_frames(&mut self, flush: bool) -> Result<(), MediaError> {
        let dest = self.dest.clone();
        loop {
            let Some(a) = self.audio.as_mut() else {
                return Ok(());
            };
            let available = a.fifo.first().map_or(0, Vec::len);
            let n = if available >= a.frame_size {
                a.frame_size
            } else if flush && available > 0 {
                available
            } else {
                return Ok(());
            };
            let layout = ChannelLayout::default(a.channels as i32);
            let mut frame = ff::frame::Audio::new(
                ff::format::Sample::F32(ff::format::sample::Type::Planar),
                n,
                layout,
            );
            frame.set_rate(a.encoder.rate());
            for (ch, buf) in a.fifo.iter_mut().enumerate() {
                let plane = frame.data_mut(ch);
                for (dst, s) in plane.chunks_exact_mut(4).zip(buf.drain(..n)) {
                    dst.copy_from_slice(&s.to_ne_bytes());
                }
            }
            frame.set_pts(Some(a.next_pts));
            a.next_pts += n as i64;
            a.encoder
                .send_frame(&frame)
                .map_err(|e| MediaError::encode(&dest, e))?;
            self.drain_audio()?;
        }
    }

    fn drain_video(&mut self) -> Result<(), MediaError> {
        let Some(v) = self.video.as_mut() else {
            return Ok(());
        };
        let enc_tb = v.encoder.time_base();
        let index = v.stream_index;
        let stream_tb = self
            .output
            .stream(index)
            .map(|s| s.time_base())
            .unwrap_or(enc_tb);
        let mut packet = ff::Packet::empty();
        while v.encoder.receive_packet(&mut packet).is_ok() {
            packet.set_stream(index);
            // Without a duration the MP4 muxer drops the last frame's length.
            packet.set_duration(1);
            packet.rescale_ts(enc_tb, stream_tb);
            packet
                .write_interleaved(&mut self.output)
                .map_err(|e| MediaError::encode(&self.dest, e))?;
        }
        Ok(())
    }

    fn drain_audio(&mut self) -> Result<(), MediaError> {
        let Some(a) = self.audio.as_mut() else {
            return Ok(());
        };
        let enc_tb = a.encoder.time_base();
        let index = a.stream_index;
        let stream_tb = self
            .output
            .stream(index)
            .map(|s| s.time_base())
            .unwrap_or(enc_tb);
        let mut packet = ff::Packet::empty();
        while a.encoder.receive_packet(&mut packet).is_ok() {
            packet.set_stream(index);
            packet.rescale_ts(enc_tb, stream_tb);
            packet
                .write_interleaved(&mut self.output)
                .map_err(|e| MediaError::encode(&self.dest, e))?;
        }
        Ok(())
    }
}
