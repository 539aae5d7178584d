//! The one packet flag ffmpeg-next does not expose: `AV_PKT_FLAG_DISCARD`.
//!
//! An MP4 cut without re-encoding (a lossless trim, a phone editor's cut) keeps the GOP
//! before its first shown frame and marks those pre-roll packets "discard" through its edit
//! list: the decoder needs them to reach the first shown frame but never outputs them.
//! ffmpeg-next's `Packet::flags()` truncates the flags to KEY and CORRUPT, so the bit is read
//! from the packet itself here. Nothing else in this module touches FFmpeg's structs.
#![allow(unsafe_code)]

use ff::packet::Ref;
use ffmpeg_next as ff;

/// Whether the demuxer marked `packet` as decode-only (before an edit list's first frame).
pub(crate) fn is_discarded(packet: &ff::Packet) -> bool {
    // SAFETY: `as_ptr` points at the AVPacket that `packet` owns, alive for this borrow;
    // reading its plain `int flags` field has no other effect.
    let flags = unsafe { (*packet.as_ptr()).flags };
    flags & ff::ffi::AV_PKT_FLAG_DISCARD != 0
}
