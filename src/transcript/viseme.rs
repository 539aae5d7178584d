//! The ARPABET phoneme set and the viseme table of the paper (Fried et al. 2019, Table 1),
//! with the viseme swap cost `C_vis` of Eq. 1.
//!
//! Table 1 groups the 39 ARPABET phonemes (stress variants included) into 16 visemes plus
//! `v17` for silence (`sp`). `C_vis(a, b)` is 0 for the same phoneme (stress ignored), 0.5
//! for different phonemes of the same viseme, and 1 otherwise.
//!
//! Non-ARPABET symbols (IPA phones of other languages) get their viseme from
//! [`super::ipa::viseme_of_ipa`]; [`viseme_of`] dispatches on the symbol's script (ARPABET
//! is upper-case ASCII, IPA never is). This module must not do I/O and must not invent
//! groupings beyond Table 1.

pub use super::viseme_class::Viseme;

/// The 39 ARPABET phonemes of CMUdict (without stress).
pub const ARPABET: [&str; 39] = [
    "AA", "AE", "AH", "AO", "AW", "AY", "B", "CH", "D", "DH", "EH", "ER", "EY", "F", "G", "HH",
    "IH", "IY", "JH", "K", "L", "M", "N", "NG", "OW", "OY", "P", "R", "S", "SH", "T", "TH", "UH",
    "UW", "V", "W", "Y", "Z", "ZH",
];

/// Whether an ARPABET base symbol (no stress digit) is a vowel, i.e. carries stress.
pub fn is_arpabet_vowel(base: &str) -> bool {
    matches!(
        base,
        "AA" | "AE"
            | "AH"
            | "AO"
            | "AW"
            | "AY"
            | "EH"
            | "ER"
            | "EY"
            | "IH"
            | "IY"
            | "OW"
            | "OY"
            | "UH"
            | "UW"
    )
}

/// Splits an ARPABET symbol into base and stress digit: `"AH0"` → `("AH", Some(0))`.
pub fn split_stress(symbol: &str) -> (&str, Option<u8>) {
    match symbol.as_bytes().last() {
        Some(&d @ b'0'..=b'2') => (&symbol[..symbol.len() - 1], Some(d - b'0')),
        _ => (symbol, None),
    }
}

/// Whether `symbol` is a valid CMUdict phone: a consonant without stress, or a vowel with
/// stress 0, 1 or 2.
pub fn is_valid_arpabet(symbol: &str) -> bool {
    let (base, stress) = split_stress(symbol);
    if !ARPABET.contains(&base) {
        return false;
    }
    is_arpabet_vowel(base) == stress.is_some()
}

/// The viseme of an ARPABET phone per Table 1, stress digit optional (`"AH"`, `"AH1"`).
/// `"sp"`, `"sil"` and `""` are silence. `None` for anything else.
pub fn viseme_of_arpabet(symbol: &str) -> Option<Viseme> {
    use Viseme::*;
    if matches!(symbol, "sp" | "sil" | "SIL" | "") {
        return Some(V17);
    }
    let (base, stress) = split_stress(symbol);
    if stress.is_some() && !is_arpabet_vowel(base) {
        return None;
    }
    Some(match base {
        "AA" => V01,
        "AH" | "HH" => V02,
        "AO" => V03,
        "AW" | "OW" => V04,
        "OY" | "UH" | "UW" => V05,
        "EH" | "AE" => V06,
        "IH" | "AY" => V07,
        "EY" => V08,
        "Y" | "IY" => V09,
        "R" | "ER" => V10,
        "L" => V11,
        "W" => V12,
        "M" | "P" | "B" => V13,
        "N" | "NG" | "DH" | "D" | "G" | "T" | "Z" | "ZH" | "TH" | "K" | "S" => V14,
        "CH" | "JH" | "SH" => V15,
        "F" | "V" => V16,
        _ => return None,
    })
}

/// Whether a symbol is written in ARPABET (upper-case ASCII letters and a stress digit) or
/// is one of the silence labels.
fn looks_arpabet(symbol: &str) -> bool {
    matches!(symbol, "sp" | "sil")
        || (!symbol.is_empty()
            && symbol
                .bytes()
                .all(|b| b.is_ascii_uppercase() || matches!(b, b'0'..=b'2')))
}

/// The viseme of any phone symbol this crate produces: ARPABET (Table 1) or IPA (the
/// feature mapping of [`super::ipa`]).
pub fn viseme_of(symbol: &str) -> Option<Viseme> {
    if looks_arpabet(symbol) {
        viseme_of_arpabet(symbol)
    } else {
        super::ipa::viseme_of_ipa(symbol)
    }
}

/// The phoneme identity used by `C_vis`: the symbol without ARPABET stress digit or IPA
/// stress marks.
pub fn phoneme_identity(symbol: &str) -> &str {
    if looks_arpabet(symbol) {
        split_stress(symbol).0
    } else {
        symbol.trim_start_matches(['ˈ', 'ˌ'])
    }
}

/// `C_vis(a, b)` of Eq. 1: 0 if `a` and `b` are the same phoneme (stress ignored), 0.5 if
/// they are different phonemes of the same viseme, 1 otherwise (unknown symbols never share
/// a viseme).
pub fn c_vis(a: &str, b: &str) -> f64 {
    if phoneme_identity(a) == phoneme_identity(b) {
        return 0.0;
    }
    match (viseme_of(a), viseme_of(b)) {
        (Some(va), Some(vb)) if va == vb => 0.5,
        _ => 1.0,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// Table 1 transcribed literally (every stress variant spelled out as in the paper).
    const TABLE_1: [(&str, &[&str]); 17] = [
        ("v01", &["AA0", "AA1", "AA2"]),
        ("v02", &["AH0", "AH1", "AH2", "HH"]),
        ("v03", &["AO0", "AO1", "AO2"]),
        ("v04", &["AW0", "AW1", "AW2", "OW0", "OW1", "OW2"]),
        (
            "v05",
            &[
                "OY0", "OY1", "OY2", "UH0", "UH1", "UH2", "UW0", "UW1", "UW2",
            ],
        ),
        ("v06", &["EH0", "EH1", "EH2", "AE0", "AE1", "AE2"]),
        ("v07", &["IH0", "IH1", "IH2", "AY0", "AY1", "AY2"]),
        ("v08", &["EY0", "EY1", "EY2"]),
        ("v09", &["Y", "IY0", "IY1", "IY2"]),
        ("v10", &["R", "ER0", "ER1", "ER2"]),
        ("v11", &["L"]),
        ("v12", &["W"]),
        ("v13", &["M", "P", "B"]),
        (
            "v14",
            &["N", "NG", "DH", "D", "G", "T", "Z", "ZH", "TH", "K", "S"],
        ),
        ("v15", &["CH", "JH", "SH"]),
        ("v16", &["F", "V"]),
        ("v17", &["sp"]),
    ];

    fn table_viseme(symbol: &str) -> Option<&'static str> {
        TABLE_1
            .iter()
            .find(|(_, phones)| phones.contains(&symbol))
            .map(|(v, _)| *v)
    }

    #[test]
    fn every_arpabet_phone_and_stress_variant_matches_table_1() {
        let mut checked = 0;
        for base in ARPABET {
            let variants: Vec<String> = if is_arpabet_vowel(base) {
                (0..=2).map(|s| format!("{base}{s}")).collect()
            } else {
                vec![base.to_string()]
            };
            for symbol in &variants {
                let want =
                    table_viseme(symbol).unwrap_or_else(|| panic!("{symbol} missing from Table 1"));
                let got = viseme_of_arpabet(symbol).map(Viseme::label);
                assert_eq!(got, Some(want), "{symbol}");
                assert!(is_valid_arpabet(symbol), "{symbol}");
                // The stress-less base maps to the same class.
                assert_eq!(viseme_of_arpabet(base).map(Viseme::label), Some(want));
                checked += 1;
            }
        }
        // 15 vowels × 3 stresses + 24 consonants.
        assert_eq!(checked, 15 * 3 + 24);
        assert_eq!(viseme_of_arpabet("sp"), Some(Viseme::SILENCE));
        // Table 1 lists exactly these symbols, nothing more.
        let listed: usize = TABLE_1.iter().map(|(_, p)| p.len()).sum();
        assert_eq!(listed, checked + 1);
    }

    #[test]
    fn invalid_symbols_have_no_viseme() {
        for bad in ["XX", "B1", "AH3", "ah", "Q"] {
            assert_eq!(viseme_of_arpabet(bad), None, "{bad}");
            assert!(!is_valid_arpabet(bad), "{bad}");
        }
        assert!(!is_valid_arpabet("AH"), "vowel needs stress in CMUdict");
    }

    #[test]
    fn c_vis_follows_eq_1() {
        assert_eq!(c_vis("AA1", "AA0"), 0.0, "same phoneme, stress ignored");
        assert_eq!(c_vis("M", "M"), 0.0);
        assert_eq!(c_vis("M", "B"), 0.5, "same viseme v13");
        assert_eq!(c_vis("AH1", "HH"), 0.5, "same viseme v02");
        assert_eq!(c_vis("M", "F"), 1.0);
        assert_eq!(c_vis("SH", "ZH"), 1.0, "Table 1 puts ZH in v14, SH in v15");
        assert_eq!(c_vis("sp", "sp"), 0.0);
        assert_eq!(c_vis("sp", "AA1"), 1.0);
        assert_eq!(c_vis("QQ", "XX"), 1.0, "unknown symbols share nothing");
    }

    #[test]
    fn visemes_serialize_as_table_labels() {
        assert_eq!(serde_json::to_string(&Viseme::V05).unwrap(), "\"v05\"");
        for v in Viseme::ALL {
            assert_eq!(serde_json::to_string(&v).unwrap(), format!("\"{v}\""));
        }
    }
}
