//! The 17 viseme classes of the paper's Table 1 (`V17` is silence), as a type of their own:
//! both the ARPABET table ([`super::viseme`]) and the IPA feature mapping ([`super::ipa`])
//! produce it, and `viseme` dispatches to `ipa`, so the type lives apart from both to keep
//! them from importing each other.

use serde::{Deserialize, Serialize};

/// One of the 17 viseme classes of Table 1; `V17` is silence (`sp`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Viseme {
    V01,
    V02,
    V03,
    V04,
    V05,
    V06,
    V07,
    V08,
    V09,
    V10,
    V11,
    V12,
    V13,
    V14,
    V15,
    V16,
    V17,
}

impl Viseme {
    /// Silence (`sp`).
    pub const SILENCE: Viseme = Viseme::V17;

    /// All 17 classes in table order.
    pub const ALL: [Viseme; 17] = [
        Viseme::V01,
        Viseme::V02,
        Viseme::V03,
        Viseme::V04,
        Viseme::V05,
        Viseme::V06,
        Viseme::V07,
        Viseme::V08,
        Viseme::V09,
        Viseme::V10,
        Viseme::V11,
        Viseme::V12,
        Viseme::V13,
        Viseme::V14,
        Viseme::V15,
        Viseme::V16,
        Viseme::V17,
    ];

    /// The label used in Table 1: `"v01"` … `"v17"`.
    pub fn label(self) -> &'static str {
        const LABELS: [&str; 17] = [
            "v01", "v02", "v03", "v04", "v05", "v06", "v07", "v08", "v09", "v10", "v11", "v12",
            "v13", "v14", "v15", "v16", "v17",
        ];
        LABELS[self as usize]
    }
}

impl std::fmt::Display for Viseme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}
