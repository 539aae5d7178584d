//! The fields of FFmpeg's structs that ffmpeg-next does not expose and stream copying
//! needs: a stream's `extradata` (the MP4 `avcC` / `hvcC` record), an audio stream's
//! profile, rate and channels, an encoder's priming delay, a new stream's codec
//! tag, and seeking one stream. Every `unsafe` of the copy path is here.
#![allow(unsafe_code)]

use ffmpeg_next as ff;

/// A copy of the codec record of a stream's parameters (empty when it has none).
pub(crate) fn extradata(params: &ff::codec::Parameters) -> Vec<u8> {
    // SAFETY: `as_ptr` points at the AVCodecParameters `params` owns, alive for this borrow.
    // `extradata` is either null or `extradata_size` readable bytes (FFmpeg's invariant);
    // both are checked before the slice is made, and the bytes are copied out.
    unsafe {
        let p = params.as_ptr();
        let (data, size) = ((*p).extradata, (*p).extradata_size);
        if data.is_null() || size <= 0 {
            return Vec::new();
        }
        std::slice::from_raw_parts(data, size as usize).to_vec()
    }
}

/// An audio stream's (AAC profile, sample rate, channels) from its parameters.
pub(crate) fn audio_facts(params: &ff::codec::Parameters) -> (i32, i32, i32) {
    // SAFETY: `as_ptr` points at the AVCodecParameters `params` owns, alive for this borrow;
    // these are plain integer fields.
    unsafe {
        let p = params.as_ptr();
        ((*p).profile, (*p).sample_rate, (*p).ch_layout.nb_channels)
    }
}

/// Samples an open audio encoder emits before the input's first (its priming).
pub(crate) fn initial_padding(encoder: &ff::encoder::Audio) -> i64 {
    // SAFETY: `as_ptr` points at the open encoder's AVCodecContext; a plain int field.
    i64::from(unsafe { (*encoder.as_ptr()).initial_padding })
}

/// Clear the codec tag of a stream just added to an output (before its header), so the
/// muxer picks its own for the codec.
pub(crate) fn clear_codec_tag(stream: &mut ff::format::stream::StreamMut) {
    // SAFETY: the stream and its codec parameters are allocated by `add_stream` and owned by
    // the output for this borrow; `codec_tag` is a plain integer field.
    unsafe { (*(*stream.as_mut_ptr()).codecpar).codec_tag = 0 };
}

/// Seek stream `index` of `input` back to at or before timestamp `ts` (its time base).
pub(crate) fn seek_stream(input: &mut ff::format::context::Input, index: usize, ts: i64) -> bool {
    // SAFETY: the context is open for this borrow; FFmpeg validates the stream index and
    // the timestamps.
    let r = unsafe {
        ff::ffi::avformat_seek_file(
            input.as_mut_ptr(),
            index as i32,
            i64::MIN,
            ts,
            ts,
            ff::ffi::AVSEEK_FLAG_BACKWARD,
        )
    };
    r >= 0
}
