//! Pure data shared by every stage: time and frame math, words and phones.
//!
//! Must not do I/O, must not depend on any other module of this crate, and must not know
//! about codecs, files or the GPU. Everything here is cheap to test exhaustively.

pub mod audio_copy;
pub mod copy_ranges;
pub mod nle_clips;
pub mod output_map;
pub mod plan;
pub mod time;
pub mod word;

pub use time::{FrameIndex, Rational, Seconds};
pub use word::{Phone, Word};
