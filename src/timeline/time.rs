//! Time as the editor counts it: seconds, frame indices and rational frame rates.
//!
//! Frame rates are rational (30000/1001 is not 29.97) so that frame ↔ time conversions are
//! exact and round-trip. No I/O here.

use serde::{Deserialize, Serialize};

/// A duration or instant in seconds.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Seconds(pub f64);

/// Zero-based index of a video frame in presentation order.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct FrameIndex(pub u32);

/// A positive rational number, used for frame rates and time bases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Rational {
    pub num: i64,
    pub den: i64,
}

impl Rational {
    /// A reduced rational; `None` when either part is not positive.
    pub fn new(num: i64, den: i64) -> Option<Self> {
        if num <= 0 || den <= 0 {
            return None;
        }
        let g = gcd(num, den);
        Some(Self {
            num: num / g,
            den: den / g,
        })
    }

    pub fn as_f64(self) -> f64 {
        self.num as f64 / self.den as f64
    }
}

fn gcd(mut a: i64, mut b: i64) -> i64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a.abs().max(1)
}

impl FrameIndex {
    /// The instant at which this frame starts, for a constant frame rate `fps`.
    pub fn start_seconds(self, fps: Rational) -> Seconds {
        Seconds(self.0 as f64 * fps.den as f64 / fps.num as f64)
    }

    /// The frame shown at instant `t` (the frame whose interval contains `t`); negative
    /// times map to frame 0.
    pub fn at_seconds(t: Seconds, fps: Rational) -> FrameIndex {
        let f = (t.0 * fps.num as f64 / fps.den as f64 + 1e-9).floor();
        FrameIndex(f.clamp(0.0, u32::MAX as f64) as u32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rational_reduces_and_rejects_non_positive() {
        assert_eq!(Rational::new(60, 2), Some(Rational { num: 30, den: 1 }));
        assert_eq!(Rational::new(0, 1), None);
        assert_eq!(Rational::new(30, -1), None);
    }

    #[test]
    fn frame_time_round_trips_at_ntsc_rate() {
        let fps = Rational::new(30000, 1001).unwrap();
        for i in [0u32, 1, 29, 30, 1799, 107_892] {
            let t = FrameIndex(i).start_seconds(fps);
            assert_eq!(FrameIndex::at_seconds(t, fps), FrameIndex(i), "frame {i}");
        }
    }

    #[test]
    fn time_inside_a_frame_maps_to_that_frame() {
        let fps = Rational::new(25, 1).unwrap();
        assert_eq!(FrameIndex::at_seconds(Seconds(0.079), fps), FrameIndex(1));
        assert_eq!(FrameIndex::at_seconds(Seconds(-3.0), fps), FrameIndex(0));
    }
}
