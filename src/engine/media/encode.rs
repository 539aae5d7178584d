//! `Mp4Writer`: H.264 (libx264) video and AAC audio into an MP4, written atomically.
//!
//! Shaped like the codecs: frames and samples are sent in, packets are drained to the
//! muxer as they come out, so memory stays flat. The file is written under a temporary name
//! in the destination folder and only renamed into place by [`Mp4Writer::finish`]; an error
//! or a dropped writer leaves no partial output.

use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::aac_track::AacTrack;
use super::yuv::ToYuv420;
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

struct VideoOut {
    encoder: ff::encoder::Video,
    stream_index: usize,
    to_yuv: ToYuv420,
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
    audio: Option<AacTrack>,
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

    /// Run `seal` on the finished file before it is moved into place (signing it); what it
    /// writes is what the destination gets.
    pub fn seal_with(&mut self, seal: crate::engine::atomic::Seal) {
        self.pending.seal_with(seal);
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
        let mut converted = v.to_yuv.convert(frame, &dest)?;
        let source = &mut converted;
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
        a.send(&mut self.output, interleaved, &self.dest)
    }

    /// Flush the encoders, finish the file and move it into place.
    pub fn finish(mut self) -> Result<PathBuf, MediaError> {
        if self.video.is_none() {
            return Err(MediaError::encode(
                &self.dest,
                "no video frames were written",
            ));
        }
        if let Some(a) = self.audio.as_mut() {
            a.finish(&mut self.output, &self.dest)?;
        }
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

        self.video = Some(VideoOut {
            encoder,
            stream_index: video_index,
            to_yuv: ToYuv420::new(s.width, s.height),
        });

        if let Some(a) = self.audio_settings.clone() {
            self.audio = Some(AacTrack::open(&mut self.output, &a, &dest)?);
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
}
