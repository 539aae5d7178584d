//! The one field of a stream's codec parameters ffmpeg-next does not expose: its
//! `extradata` (the MP4 `avcC` / `hvcC` record that stream copying must keep). Read-only;
//! nothing else in this module touches FFmpeg's structs.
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
