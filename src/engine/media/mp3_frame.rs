//! MPEG-1 Layer III frames as a splice sees them: the header, the side information's
//! `main_data_begin` and granule lengths, and the rewrite that lets a copied frame follow
//! frames from another encoder.
//!
//! An MP3 frame's audio data may begin up to 511 bytes *before* the frame, in the unused
//! tail of earlier frames (the bit reservoir). After an encoded piece those bytes are the
//! encoder's, not the source's, so the first copied frame would decode garbage.
//! [`self_contained`] rebuilds that one frame at a higher bit rate (a larger frame, the same
//! audio data): its data starts in the frame itself (`main_data_begin` 0), followed by the
//! bytes the *next* source frame reaches back for, so every later frame decodes exactly as
//! in the source. The encoded pieces are written without a reservoir, so nothing after them
//! depends on what came before.

/// Layer III bit rates of MPEG-1, kbit/s, by index.
const BITRATES: [u32; 15] = [
    0, 32, 40, 48, 56, 64, 80, 96, 112, 128, 160, 192, 224, 256, 320,
];
const RATES: [u32; 3] = [44_100, 48_000, 32_000];

/// What the header of an MPEG-1 Layer III frame says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub bitrate_index: u8,
    pub sample_rate: u32,
    pub padding: bool,
    /// A CRC-16 follows the header.
    pub crc: bool,
    pub mono: bool,
}

impl Header {
    /// The header at the start of `b`, if it is MPEG-1 Layer III with a known bit rate.
    pub fn parse(b: &[u8]) -> Option<Header> {
        if b.len() < 4 || b[0] != 0xff || b[1] & 0xe0 != 0xe0 {
            return None;
        }
        let version = (b[1] >> 3) & 3;
        let layer = (b[1] >> 1) & 3;
        if version != 3 || layer != 1 {
            return None; // MPEG-1 Layer III only
        }
        let bitrate_index = b[2] >> 4;
        let rate = (b[2] >> 2) & 3;
        if bitrate_index == 0 || bitrate_index == 15 || rate == 3 {
            return None;
        }
        Some(Header {
            bitrate_index,
            sample_rate: RATES[rate as usize],
            padding: b[2] & 2 != 0,
            crc: b[1] & 1 == 0,
            mono: b[3] >> 6 == 3,
        })
    }

    pub fn bitrate(&self) -> u32 {
        BITRATES[self.bitrate_index as usize] * 1000
    }

    /// Frame length in bytes.
    pub fn frame_len(&self) -> usize {
        Self::len_at(self.bitrate_index, self.sample_rate, self.padding)
    }

    fn len_at(index: u8, rate: u32, padding: bool) -> usize {
        (144 * BITRATES[index as usize] * 1000 / rate) as usize + usize::from(padding)
    }

    /// Bytes before the main data: header, CRC, side information.
    pub fn prefix_len(&self) -> usize {
        4 + if self.crc { 2 } else { 0 } + if self.mono { 17 } else { 32 }
    }
}

/// A frame's side-information facts: where its data starts and how long it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Side {
    pub main_data_begin: usize,
    /// Bytes of audio data (all granules and channels, rounded up).
    pub data_len: usize,
}

/// Reads big-endian bits.
struct Bits<'a> {
    b: &'a [u8],
    at: usize,
}

impl Bits<'_> {
    fn take(&mut self, n: usize) -> Option<u32> {
        let mut v = 0u32;
        for _ in 0..n {
            let byte = *self.b.get(self.at / 8)?;
            v = (v << 1) | u32::from((byte >> (7 - self.at % 8)) & 1);
            self.at += 1;
        }
        Some(v)
    }
}

/// The side information of `frame` (a whole frame, header first).
pub fn side(frame: &[u8], h: &Header) -> Option<Side> {
    let start = 4 + if h.crc { 2 } else { 0 };
    let channels = if h.mono { 1 } else { 2 };
    let mut r = Bits {
        b: frame.get(start..h.prefix_len())?,
        at: 0,
    };
    let main_data_begin = r.take(9)? as usize;
    r.take(if h.mono { 5 } else { 3 })?; // private bits
    r.take(4 * channels)?; // scfsi
    let mut bits = 0usize;
    for _granule in 0..2 {
        for _ch in 0..channels {
            bits += r.take(12)? as usize; // part2_3_length
            r.take(59 - 12)?; // the rest of the granule's side information
        }
    }
    Some(Side {
        main_data_begin,
        data_len: bits.div_ceil(8),
    })
}

/// CRC-16 (polynomial 0x8005, initial 0xffff) of MPEG audio over `bytes`.
fn crc16(bytes: &[u8]) -> u16 {
    let mut crc = 0xffffu16;
    for &byte in bytes {
        for i in (0..8).rev() {
            let bit = (byte >> i) & 1 == 1;
            let top = crc & 0x8000 != 0;
            crc <<= 1;
            if bit != top {
                crc ^= 0x8005;
            }
        }
    }
    crc
}

/// `frame` rebuilt so that it needs no bytes from earlier frames; `before` is the main
/// data of the source frames before it, in order (at least its `main_data_begin` bytes
/// are the last of them). `None` when no MPEG-1 frame is large enough (never for Layer III
/// at 32–48 kHz: at most 511 + 1 008 bytes are needed and a 320 kbit/s frame holds more).
pub fn self_contained(frame: &[u8], before: &[u8]) -> Option<Vec<u8>> {
    let h = Header::parse(frame)?;
    let s = side(frame, &h)?;
    let own = frame.get(h.prefix_len()..h.frame_len().min(frame.len()))?;
    if s.main_data_begin == 0 {
        return Some(frame.to_vec());
    }
    let reservoir = before.get(before.len().checked_sub(s.main_data_begin)?..)?;
    // The bytes from where the data starts to the end of this frame: its data, then what
    // the next frame reaches back for.
    let mut stream = reservoir.to_vec();
    stream.extend_from_slice(own);
    if s.data_len > stream.len() {
        return None;
    }
    let need = stream.len();
    let index = (1..15u8).find(|&i| {
        Header::len_at(i, h.sample_rate, false) >= h.prefix_len() + need && i >= h.bitrate_index
    })?;
    let len = Header::len_at(index, h.sample_rate, false);
    let mut out = Vec::with_capacity(len);
    out.extend_from_slice(&frame[..h.prefix_len()]);
    out[2] = (index << 4) | (out[2] & 0x0d); // new bit rate, no padding
    let side_at = 4 + if h.crc { 2 } else { 0 };
    // main_data_begin (the first 9 bits of the side information) = 0.
    out[side_at] = 0;
    out[side_at + 1] &= 0x7f;
    out.extend_from_slice(&stream[..s.data_len]);
    out.resize(len - (need - s.data_len), 0);
    out.extend_from_slice(&stream[s.data_len..]);
    if h.crc {
        let mut covered = out[2..4].to_vec();
        covered.extend_from_slice(&out[side_at..h.prefix_len()]);
        let c = crc16(&covered);
        out[4] = (c >> 8) as u8;
        out[5] = c as u8;
    }
    debug_assert_eq!(out.len(), len);
    Some(out)
}

/// The main data (everything after the side information) of each frame, concatenated.
pub fn main_data(frames: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    for f in frames {
        if let Some(h) = Header::parse(f) {
            if let Some(d) = f.get(h.prefix_len()..h.frame_len().min(f.len())) {
                out.extend_from_slice(d);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 128 kbit/s 44.1 kHz joint-stereo frame header without CRC.
    const HEADER: [u8; 4] = [0xff, 0xfb, 0x90, 0x64];

    fn frame(main_data_begin: u16, part23: [u16; 4], fill: u8) -> Vec<u8> {
        let h = Header::parse(&HEADER).unwrap();
        let mut f = HEADER.to_vec();
        let mut bits: Vec<bool> = Vec::new();
        let mut put = |v: u64, n: usize| {
            for i in (0..n).rev() {
                bits.push((v >> i) & 1 == 1);
            }
        };
        put(u64::from(main_data_begin), 9);
        put(0, 3 + 8);
        for p in part23 {
            put(u64::from(p), 12);
            put(0, 47);
        }
        for chunk in bits.chunks(8) {
            let mut b = 0u8;
            for (i, &bit) in chunk.iter().enumerate() {
                b |= u8::from(bit) << (7 - i);
            }
            f.push(b);
        }
        assert_eq!(f.len(), h.prefix_len());
        f.resize(h.frame_len(), fill);
        f
    }

    #[test]
    fn a_128k_header_reads() {
        let h = Header::parse(&HEADER).unwrap();
        assert_eq!(
            (h.bitrate(), h.sample_rate, h.frame_len()),
            (128_000, 44_100, 417)
        );
        assert!(!h.crc && !h.mono);
        let f = frame(300, [800, 800, 800, 800], 7);
        let s = side(&f, &h).unwrap();
        assert_eq!(
            s,
            Side {
                main_data_begin: 300,
                data_len: 400
            }
        );
    }

    #[test]
    fn the_rebuilt_frame_holds_its_data_and_what_follows_reaches_for() {
        let h = Header::parse(&HEADER).unwrap();
        let f = frame(300, [800, 800, 800, 800], 7);
        let before: Vec<u8> = (0..600u32).map(|i| (i % 251) as u8).collect();
        let out = self_contained(&f, &before).unwrap();
        let oh = Header::parse(&out).unwrap();
        assert!(oh.bitrate() > h.bitrate());
        assert_eq!(out.len(), oh.frame_len());
        let os = side(&out, &oh).unwrap();
        assert_eq!(os.main_data_begin, 0);
        assert_eq!(os.data_len, 400);
        // Data: the 300 reservoir bytes, then the first 100 of the frame's own area.
        let data = &out[oh.prefix_len()..oh.prefix_len() + 400];
        assert_eq!(&data[..300], &before[300..]);
        assert_eq!(&data[300..], &f[h.prefix_len()..h.prefix_len() + 100]);
        // The tail is the source frame's tail, byte for byte.
        let tail = h.frame_len() - h.prefix_len() - 100;
        assert_eq!(&out[out.len() - tail..], &f[f.len() - tail..]);
    }

    #[test]
    fn a_frame_without_reservoir_is_kept_and_too_little_history_is_refused() {
        let f = frame(0, [100, 100, 100, 100], 1);
        assert_eq!(self_contained(&f, &[]).unwrap(), f);
        let g = frame(300, [100, 100, 100, 100], 1);
        assert!(self_contained(&g, &[0; 10]).is_none());
    }

    #[test]
    fn crc_is_mpeg_audio_crc16() {
        // CRC-16/BUYPASS-like check value of "123456789" with init 0xffff, poly 0x8005.
        assert_eq!(crc16(b"123456789"), 0xaee7);
    }
}
