//! Media I/O on FFmpeg (ffmpeg-next): probing, frame-accurate random access to video frames,
//! audio decoding and resampling, and H.264 + AAC encoding into MP4.
//!
//! Everything streams: memory does not grow with the length of a video (the frame table is
//! one `i64` per frame). Decoders and encoders follow the codecs' send/receive shape. Must not
//! know about projects, transcripts or the GUI, and must never write to a source file.

mod aac_track;
mod audio;
mod audio_packets;
mod audio_splice;
mod codec_record;
mod copy_source;
mod encode;
mod error;
mod index;
mod mp3_frame;
mod nal;
mod packet_flags;
mod probe;
mod read_packet;
mod rgba;
mod splice;
mod video;
mod wav;
mod yuv;

pub use audio::{AudioReader, AudioSamples};
pub use audio_packets::{AudioPackets, SpliceCodec};
pub use audio_splice::{span_for, AudioSplice};
pub use copy_source::CopySource;
pub use encode::{AudioSettings, Mp4Writer, VideoSettings};
pub use error::MediaError;
pub use index::FrameTable;
pub use nal::NalCodec;
pub use probe::{container_tags, probe, AudioInfo, MediaInfo};
pub use rgba::{frame_from_rgba, scaled_size, RgbaConverter, RgbaImage};
pub use splice::{
    AudioFeed, BufferFeed, ReaderFeed, SpliceAudio, SpliceSettings, SplicedMp4Writer,
};
pub use video::VideoReader;
pub use wav::{pcm16_wav, to_pcm16};

/// Re-exported so callers can name frames without depending on ffmpeg-next themselves.
pub use ffmpeg_next::frame::Video as VideoFrame;

use std::sync::Once;

/// Initialise FFmpeg once per process and silence its own logging (errors reach the user
/// through [`MediaError`]; set `RETAKE_FFMPEG_LOG=1` to see FFmpeg's messages).
pub fn init() {
    static INIT: Once = Once::new();
    INIT.call_once(|| {
        let _ = ffmpeg_next::init();
        let level = if std::env::var_os("RETAKE_FFMPEG_LOG").is_some() {
            ffmpeg_next::util::log::Level::Info
        } else {
            ffmpeg_next::util::log::Level::Quiet
        };
        ffmpeg_next::util::log::set_level(level);
    });
}
