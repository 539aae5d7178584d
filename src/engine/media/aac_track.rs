//! An AAC audio track of an MP4 being written: interleaved `f32` samples in, encoder-sized
//! frames out, packets muxed as they come. Shared by [`super::Mp4Writer`] (everything
//! encoded) and [`super::SplicedMp4Writer`] (video copied where it can be).

use ff::util::channel_layout::ChannelLayout;
use ffmpeg_next as ff;
use std::path::Path;

use super::{AudioSettings, MediaError};

pub(crate) struct AacTrack {
    encoder: ff::encoder::Audio,
    stream_index: usize,
    channels: usize,
    frame_size: usize,
    /// Samples waiting for a full encoder frame, one buffer per channel.
    fifo: Vec<Vec<f32>>,
    next_pts: i64,
}

impl AacTrack {
    /// Add the track's stream to `output` (before its header is written).
    pub(crate) fn open(
        output: &mut ff::format::context::Output,
        a: &AudioSettings,
        dest: &Path,
    ) -> Result<Self, MediaError> {
        let global_header = output
            .format()
            .flags()
            .contains(ff::format::Flags::GLOBAL_HEADER);
        let codec = ff::encoder::find(ff::codec::Id::AAC)
            .ok_or_else(|| MediaError::encode(dest, "FFmpeg was built without an AAC encoder"))?;
        let mut ctx = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .audio()
            .map_err(|e| MediaError::encode(dest, e))?;
        let layout = ChannelLayout::default(i32::from(a.channels));
        ctx.set_rate(a.sample_rate as i32);
        ctx.set_channel_layout(layout);
        ctx.set_format(ff::format::Sample::F32(ff::format::sample::Type::Planar));
        ctx.set_bit_rate(a.bit_rate);
        ctx.set_time_base(ff::Rational::new(1, a.sample_rate as i32));
        if global_header {
            ctx.set_flags(ff::codec::Flags::GLOBAL_HEADER);
        }
        // The "fast" coder: twice as fast as the default "twoloop" (71 s of stereo: 0.97 s
        // against 1.83 s here) at the same bit rate; exports re-encode all of the audio.
        let mut opts = ff::Dictionary::new();
        opts.set("aac_coder", "fast");
        let encoder = ctx
            .open_as_with(codec, opts)
            .map_err(|e| MediaError::encode(dest, format!("opening the AAC encoder: {e}")))?;
        let frame_size = (encoder.frame_size() as usize).max(1);
        let mut stream = output
            .add_stream(codec)
            .map_err(|e| MediaError::encode(dest, e))?;
        stream.set_parameters(&encoder);
        stream.set_time_base(ff::Rational::new(1, a.sample_rate as i32));
        Ok(Self {
            encoder,
            stream_index: stream.index(),
            channels: a.channels as usize,
            frame_size,
            fifo: vec![Vec::new(); a.channels as usize],
            next_pts: 0,
        })
    }

    /// Queue interleaved samples and encode every full frame.
    pub(crate) fn send(
        &mut self,
        output: &mut ff::format::context::Output,
        interleaved: &[f32],
        dest: &Path,
    ) -> Result<(), MediaError> {
        for (i, s) in interleaved.iter().enumerate() {
            self.fifo[i % self.channels].push(*s);
        }
        self.encode_frames(output, false, dest)
    }

    /// Encode what is left, flush the encoder and mux its last packets.
    pub(crate) fn finish(
        &mut self,
        output: &mut ff::format::context::Output,
        dest: &Path,
    ) -> Result<(), MediaError> {
        self.encode_frames(output, true, dest)?;
        self.encoder
            .send_eof()
            .map_err(|e| MediaError::encode(dest, e))?;
        self.drain(output, dest)
    }

    fn encode_frames(
        &mut self,
        output: &mut ff::format::context::Output,
        flush: bool,
        dest: &Path,
    ) -> Result<(), MediaError> {
        loop {
            let available = self.fifo.first().map_or(0, Vec::len);
            let n = if available >= self.frame_size {
                self.frame_size
            } else if flush && available > 0 {
                available
            } else {
                return Ok(());
            };
            let layout = ChannelLayout::default(self.channels as i32);
            let mut frame = ff::frame::Audio::new(
                ff::format::Sample::F32(ff::format::sample::Type::Planar),
                n,
                layout,
            );
            frame.set_rate(self.encoder.rate());
            for (ch, buf) in self.fifo.iter_mut().enumerate() {
                let plane = frame.data_mut(ch);
                for (dst, s) in plane.chunks_exact_mut(4).zip(buf.drain(..n)) {
                    dst.copy_from_slice(&s.to_ne_bytes());
                }
            }
            frame.set_pts(Some(self.next_pts));
            self.next_pts += n as i64;
            self.encoder
                .send_frame(&frame)
                .map_err(|e| MediaError::encode(dest, e))?;
            self.drain(output, dest)?;
        }
    }

    fn drain(
        &mut self,
        output: &mut ff::format::context::Output,
        dest: &Path,
    ) -> Result<(), MediaError> {
        let enc_tb = self.encoder.time_base();
        let index = self.stream_index;
        let stream_tb = output
            .stream(index)
            .map(|s| s.time_base())
            .unwrap_or(enc_tb);
        let mut packet = ff::Packet::empty();
        while self.encoder.receive_packet(&mut packet).is_ok() {
            packet.set_stream(index);
            packet.rescale_ts(enc_tb, stream_tb);
            packet
                .write_interleaved(output)
                .map_err(|e| MediaError::encode(dest, e))?;
        }
        Ok(())
    }
}
