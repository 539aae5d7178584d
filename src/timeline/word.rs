//! Words and phones of a transcript, with optional times once aligned.
//!
//! Pure data: no I/O, no knowledge of how times were obtained.

use serde::{Deserialize, Serialize};

use super::Seconds;

/// One phone of a word: an ARPABET symbol (stress digit kept when known) and its time span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Phone {
    pub symbol: String,
    pub start: Seconds,
    pub end: Seconds,
}

/// One word of the transcript as the user sees it. `start`/`end` are `None` until aligned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Word {
    /// The word as written, punctuation attached (for display).
    pub text: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Seconds>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<Seconds>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phones: Vec<Phone>,
}

impl Word {
    /// Whether the word has a time span.
    pub fn is_timed(&self) -> bool {
        self.start.is_some() && self.end.is_some()
    }

    pub fn untimed(text: impl Into<String>) -> Self {
        Self {
            text: text.into(),
            start: None,
            end: None,
            phones: Vec::new(),
        }
    }
}
