//! Reading packets from a demuxer: the one way every reader here does it.
//!
//! `av_read_frame` fills the packet it is given without releasing what that packet held
//! (FFmpeg: the packet "must not contain data that needs to be freed"), and ffmpeg-next's
//! `Packet::read` passes a reused packet straight to it. A loop that reuses one packet
//! therefore kept every packet's data it ever read: indexing a file leaked the whole file,
//! and an export indexes its source several times (measured with heaptrack on clip-f 8×:
//! 205 MB leaked of a 388 MB heap peak; an hour's export peaked at 1.9 GB).

use ffmpeg_next as ff;

/// Reads the next packet of `input` into `packet`, first releasing what `packet` held.
pub(crate) fn read_packet(
    packet: &mut ff::Packet,
    input: &mut ff::format::context::Input,
) -> Result<(), ff::Error> {
    // Dropping the old packet unreferences its data.
    *packet = ff::Packet::empty();
    packet.read(input)
}
