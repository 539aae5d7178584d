//! The frame table: presentation timestamps of every video frame and the keyframes among
//! them, built by demuxing (no decoding). It turns "frame i" into a timestamp and a seek
//! target, which is what makes random access frame-accurate.
//!
//! Frames an edit list hides (the pre-roll of a stream-copied trim, packets marked discard)
//! are not frames of the video: frame 0 is the first shown frame, as in every player and in
//! ffmpeg's own decode. Their keyframes stay seek targets, since decoding starts there.

use ffmpeg_next as ff;
use std::path::Path;

use super::packet_flags::is_discarded;
use super::MediaError;

/// See [`FrameTable::irregular_intervals`]; `pts` ascending.
fn irregular_intervals(pts: &[i64]) -> usize {
    let mut steps: Vec<i64> = pts.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return 0;
    }
    let typical = {
        let mut s = steps.clone();
        let mid = s.len() / 2;
        *s.select_nth_unstable(mid).1
    };
    steps.retain(|&d| (d - typical).abs() * 2 > typical);
    steps.len()
}

/// Timestamps (in the stream's time base) of every frame in presentation order.
#[derive(Debug, Clone)]
pub struct FrameTable {
    pts: Vec<i64>,
    keyframes: Vec<i64>,
    /// How far decoding runs ahead of display: max over packets of (decode position −
    /// display position).
    reorder_depth: usize,
}

impl FrameTable {
    /// Demux every packet of `stream_index` in `input` and collect its timestamps. A read
    /// error other than the end of the file, or fewer packets than the header declares, is a
    /// damaged file. Discarded packets count against the header (it counts them too) but are
    /// not frames.
    pub(crate) fn build(
        input: &mut ff::format::context::Input,
        stream_index: usize,
        declared_frames: i64,
        path: &Path,
    ) -> Result<Self, MediaError> {
        let mut pts = Vec::new();
        let mut keyframes = Vec::new();
        let mut packets = 0i64;
        let mut packet = ff::Packet::empty();
        loop {
            match super::read_packet::read_packet(&mut packet, input) {
                Ok(()) => {}
                Err(ff::Error::Eof) => break,
                Err(e) => {
                    return Err(MediaError::damaged(
                        path,
                        format!("reading packet after {} frames: {e}", pts.len()),
                    ))
                }
            }
            if packet.stream() != stream_index {
                continue;
            }
            let Some(ts) = packet.pts().or(packet.dts()) else {
                return Err(MediaError::damaged(
                    path,
                    format!("video packet {} has no timestamp", pts.len()),
                ));
            };
            packets += 1;
            if packet.is_key() {
                keyframes.push(ts);
            }
            if !is_discarded(&packet) {
                pts.push(ts);
            }
        }
        if pts.is_empty() {
            return Err(MediaError::damaged(path, "the video stream has no frames"));
        }
        if declared_frames > 0 && packets < declared_frames {
            return Err(MediaError::damaged(
                path,
                format!(
                    "the header declares {declared_frames} video frames but only {packets} are present"
                ),
            ));
        }
        let decode_order = pts.clone();
        pts.sort_unstable();
        pts.dedup();
        let reorder_depth = decode_order
            .iter()
            .enumerate()
            .map(|(j, ts)| j.saturating_sub(pts.binary_search(ts).unwrap_or(j)))
            .max()
            .unwrap_or(0);
        keyframes.sort_unstable();
        keyframes.dedup();
        if keyframes.first().is_none_or(|&k| k > pts[0]) {
            // Streams that do not flag keyframes: the first frame is always decodable.
            keyframes.insert(0, pts[0]);
        }
        Ok(Self {
            pts,
            keyframes,
            reorder_depth,
        })
    }

    pub fn len(&self) -> usize {
        self.pts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }

    /// How many frame intervals are off the typical one by more than half of it: a video
    /// recorded at a variable frame rate (phones in low light) has many; a constant-rate one
    /// none, or one at each join of a concatenation.
    pub fn irregular_intervals(&self) -> usize {
        irregular_intervals(&self.pts)
    }

    /// Presentation timestamp of frame `i`.
    pub fn pts(&self, i: usize) -> Option<i64> {
        self.pts.get(i).copied()
    }

    /// Max over packets of (decode position − display position): how far decoding runs
    /// ahead of display (2 for x264's default B-pyramid).
    pub fn reorder_depth(&self) -> usize {
        self.reorder_depth
    }

    /// Timestamps of the keyframes (including hidden pre-roll ones), ascending.
    pub fn keyframe_pts(&self) -> &[i64] {
        &self.keyframes
    }

    /// Index of the frame with exactly this timestamp.
    pub fn index_of(&self, pts: i64) -> Option<usize> {
        self.pts.binary_search(&pts).ok()
    }

    /// Whether `pts` comes before the first shown frame (a hidden pre-roll frame).
    pub fn is_before_first(&self, pts: i64) -> bool {
        self.pts.first().is_some_and(|&first| pts < first)
    }

    /// Index of the frame shown at timestamp `pts` (the last frame starting at or before it).
    pub fn index_at_or_before(&self, pts: i64) -> usize {
        match self.pts.binary_search(&pts) {
            Ok(i) => i,
            Err(0) => 0,
            Err(i) => i - 1,
        }
    }

    /// The keyframe to seek to so that decoding reaches frame `i`; `back` steps further
    /// back (for streams whose frames reference across a keyframe).
    pub fn seek_target(&self, i: usize, back: usize) -> i64 {
        let target = self.pts.get(i).copied().unwrap_or(i64::MAX);
        let k = match self.keyframes.binary_search(&target) {
            Ok(k) => k,
            Err(0) => 0,
            Err(k) => k - 1,
        };
        self.keyframes[k.saturating_sub(back)]
    }
}

#[cfg(test)]
mod tests {
    use super::irregular_intervals;

    #[test]
    fn irregular_intervals_count_a_variable_rate_not_a_join() {
        let constant: Vec<i64> = (0..100).map(|i| i * 512).collect();
        assert_eq!(irregular_intervals(&constant), 0);
        // A concatenation's join: one longer gap.
        let mut joined = constant.clone();
        joined.extend((0..100).map(|i| 100 * 512 + 300 + i * 512));
        assert_eq!(irregular_intervals(&joined), 1);
        // Every seventh frame dropped (ffmpeg `select` + `-fps_mode vfr`).
        let dropped: Vec<i64> = (0..200).filter(|i| i % 7 != 3).map(|i| i * 512).collect();
        assert_eq!(irregular_intervals(&dropped), 28);
        assert_eq!(irregular_intervals(&[7]), 0);
    }
}
