//! The transcript as a document: words and their normalization, pronunciation (G2P to
//! ARPABET, IPA for other languages), the viseme table of the paper, transcript diff → edit
//! operations as invertible transactions, filler-word detection, and SRT/WebVTT/TextGrid
//! interchange.
//!
//! Pure code: no file system, no processes, no clocks. What needs the outside world (the
//! espeak-ng fallback) is reached through [`g2p::OovPronouncer`], implemented by `engine`.
//! Depends only on `timeline`.

pub mod cmudict;
pub mod deletions;
pub mod diff;
pub mod edit;
#[cfg(test)]
mod edit_props;
pub mod english_ipa;
pub mod fillers;
pub mod g2p;
pub mod heteronyms;
pub mod interchange;
pub mod ipa;
pub mod normalize;
pub mod numbers;
pub mod text_view;
pub mod viseme;
pub mod viseme_class;
pub mod weak_forms;
pub mod word_edit;

pub use cmudict::{CmuDict, CmuDictError};
pub use diff::diff;
pub use edit::{EditError, EditOp, Piece, Transaction};
pub use fillers::{detect_fillers, FillerCandidate, FillerReason};
pub use g2p::{G2p, G2pError, OovError, OovPronouncer, Pronunciation, Source};
pub use normalize::{sentences, spoken_words};
pub use text_view::{Caret, Landing, Splice, TextView};
pub use viseme::{c_vis, viseme_of, Viseme};

use crate::timeline::Word;

/// The display tokens of `text` as untimed words ("Hello, world." → "Hello,", "world.").
pub fn words_from_text(text: &str) -> Vec<Word> {
    normalize::words_from_text(text)
}

/// The normalized key that decides whether two transcripts' words are the same word:
/// `match_key("Hello,") == match_key("hello")`.
pub fn match_key(word_text: &str) -> String {
    normalize::match_key(word_text)
}
