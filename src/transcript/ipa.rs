//! IPA phones from espeak-ng: splitting them into phones, mapping them to the 17 visemes of
//! Table 1 by articulatory features, and mapping English IPA to CMUdict-style ARPABET.
//!
//! Input is espeak-ng's `--ipa --sep=_` output: phonemes separated by `_`, words by spaces,
//! stress marks `ˈ ˌ` before the stressed syllable, language switches such as `(en)` and tone
//! digits (Mandarin `5`) mixed in; all of these are tolerated.
//!
//! # Viseme classes from IPA features (any language)
//! Each IPA base letter has place/manner (consonants) or height/backness/rounding (vowels);
//! the class is the Table 1 viseme of the ARPABET phones with the same visible articulation:
//! - Consonants: bilabial stops, nasals, trills → v13 (M P B); bilabial fricatives and all
//!   labiodentals → v16 (F V); labial-velar/labial-palatal glides (w ʍ ɥ) → v12 (W); laterals
//!   → v11 (L); rhotic approximants ɹ ɻ → v10 (R); voiceless post-alveolar, alveolo-palatal
//!   and retroflex sibilants (ʃ ɕ ʂ) → v15 (SH) and their voiced partners (ʒ ʑ ʐ) → v14,
//!   because Table 1 puts ZH in v14; palatal glides and fricatives (j ç ʝ) → v09 (Y); glottals
//!   (h ɦ ʔ) → v02 (HH); every other place (dental, alveolar, retroflex, palatal stops, velar,
//!   uvular, pharyngeal), including taps and trills (ɾ r ʀ ʁ), → v14 (T D K G N S).
//! - Affricates (espeak groups them: `ts`, `pf`, `tʃ`): the release decides, except that
//!   post-alveolar/alveolo-palatal/retroflex affricates are v15 like CH and JH.
//! - Vowels: rhotacized (ɚ ɝ) → v10 (ER). Rounded vowels by height: close/near-close → v05
//!   (UW UH), close-mid → v04 (OW), lower → v03 (AO). Unrounded: front close → v09 (IY),
//!   near-close → v07 (IH), close-mid/mid → v08 (EY), open-mid/near-open → v06 (EH AE);
//!   central or back close → v07; central/back mid (ə ɜ ɐ ʌ ɤ) → v02 (AH); open (a ä ɑ) →
//!   v01 (AA). Length, nasalization and other diacritics do not change the class.
//! - Diphthongs follow their ARPABET counterpart: open+front glide → v07 (AY), open+back
//!   glide → v04 (AW), rounded+front glide → v05 (OY), front-mid+front glide → v08 (EY),
//!   mid+back glide → v04 (OW); any other vowel sequence takes its first vowel's class.
//!
//! This module is pure: it never runs espeak-ng (the engine does, through `g2p`'s trait).

use super::viseme_class::Viseme;

pub use super::english_ipa::arpabet_from_english_ipa;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Place {
    Bilabial,
    Labiodental,
    LabialVelar,
    Coronal,
    PostAlveolar,
    Palatal,
    Dorsal,
    Glottal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Manner {
    Stop,
    Fricative,
    Sibilant,
    Approximant,
    Lateral,
    Rhotic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seg {
    /// height 0 (close) … 6 (open); back 0 front, 1 central, 2 back.
    Vowel {
        height: u8,
        back: u8,
        round: bool,
        rhotic: bool,
    },
    Cons {
        place: Place,
        manner: Manner,
        voiced: bool,
    },
}

fn vowel(height: u8, back: u8, round: bool) -> Seg {
    Seg::Vowel {
        height,
        back,
        round,
        rhotic: false,
    }
}

fn cons(place: Place, manner: Manner, voiced: bool) -> Seg {
    Seg::Cons {
        place,
        manner,
        voiced,
    }
}

/// Features of one IPA base letter.
fn features(c: char) -> Option<Seg> {
    use Manner::*;
    use Place::*;
    Some(match c {
        'i' => vowel(0, 0, false),
        'y' => vowel(0, 0, true),
        'ɨ' | 'ᵻ' => vowel(0, 1, false),
        'ʉ' => vowel(0, 1, true),
        'ɯ' => vowel(0, 2, false),
        'u' => vowel(0, 2, true),
        'ɪ' => vowel(1, 0, false),
        'ʏ' => vowel(1, 0, true),
        'ʊ' => vowel(1, 2, true),
        'e' => vowel(2, 0, false),
        'ø' => vowel(2, 0, true),
        'ɘ' => vowel(2, 1, false),
        'ɵ' => vowel(2, 1, true),
        'ɤ' => vowel(2, 2, false),
        'o' => vowel(2, 2, true),
        'ə' => vowel(3, 1, false),
        'ɛ' => vowel(4, 0, false),
        'œ' => vowel(4, 0, true),
        'ɜ' => vowel(4, 1, false),
        'ɞ' => vowel(4, 1, true),
        'ʌ' => vowel(4, 2, false),
        'ɔ' => vowel(4, 2, true),
        'æ' => vowel(5, 0, false),
        'ɐ' => vowel(5, 1, false),
        'a' | 'ä' => vowel(6, 1, false),
        'ɶ' => vowel(6, 0, true),
        'ɑ' => vowel(6, 2, false),
        'ɒ' => vowel(6, 2, true),
        'ɚ' | 'ɝ' => Seg::Vowel {
            height: 3,
            back: 1,
            round: false,
            rhotic: true,
        },
        'p' | 'ʘ' => cons(Bilabial, Stop, false),
        'b' | 'm' | 'ʙ' | 'ɓ' => cons(Bilabial, Stop, true),
        'ɸ' => cons(Bilabial, Fricative, false),
        'β' => cons(Bilabial, Fricative, true),
        'f' => cons(Labiodental, Fricative, false),
        'v' | 'ʋ' | 'ɱ' | 'ⱱ' => cons(Labiodental, Fricative, true),
        'w' | 'ɥ' => cons(LabialVelar, Approximant, true),
        'ʍ' => cons(LabialVelar, Approximant, false),
        't' | 'θ' | 'ʈ' | 'ǀ' | 'ǃ' => cons(Coronal, Stop, false),
        'd' | 'n' | 'ð' | 'ɖ' | 'ɳ' | 'ɗ' | 'r' | 'ɾ' | 'ɽ' => cons(Coronal, Stop, true),
        's' => cons(Coronal, Sibilant, false),
        'z' => cons(Coronal, Sibilant, true),
        'ʃ' | 'ɕ' | 'ʂ' | 'ɧ' => cons(PostAlveolar, Sibilant, false),
        'ʒ' | 'ʑ' | 'ʐ' => cons(PostAlveolar, Sibilant, true),
        'l' | 'ɫ' | 'ɭ' | 'ʎ' | 'ʟ' | 'ɺ' | 'ɮ' => cons(Coronal, Lateral, true),
        'ɬ' | 'ǁ' => cons(Coronal, Lateral, false),
        'ɹ' | 'ɻ' => cons(Coronal, Rhotic, true),
        'j' | 'ʝ' => cons(Palatal, Approximant, true),
        'ç' => cons(Palatal, Fricative, false),
        'c' | 'ǂ' => cons(Palatal, Stop, false),
        'ɟ' | 'ɲ' | 'ʄ' => cons(Palatal, Stop, true),
        'k' | 'q' | 'x' | 'χ' | 'ħ' | 'ʜ' | 'ʡ' => cons(Dorsal, Stop, false),
        'g' | 'ɡ' | 'ŋ' | 'ɢ' | 'ɴ' | 'ɣ' | 'ʁ' | 'ʀ' | 'ʕ' | 'ʢ' | 'ɰ' | 'ɠ' => {
            cons(Dorsal, Stop, true)
        }
        'h' | 'ʔ' => cons(Glottal, Fricative, false),
        'ɦ' => cons(Glottal, Fricative, true),
        _ => return None,
    })
}

/// Marks that modify the preceding letter without changing its viseme class.
pub(super) fn is_modifier(c: char) -> bool {
    matches!(c, '\u{0300}'..='\u{036F}' | 'ː' | 'ˑ' | 'ʰ' | 'ʲ' | 'ʷ' | 'ˠ' | 'ˤ' | 'ⁿ' | 'ˡ' | 'ʼ' | '\u{1DC0}'..='\u{1DFF}')
}

/// Characters that carry no segment at all: stress, tones, syllable and word boundaries.
pub(super) fn is_ignorable(c: char) -> bool {
    matches!(
        c,
        'ˈ' | 'ˌ' | '.' | '‿' | '|' | '‖' | '-' | '˥'..='˩' | '↗' | '↘' | '\u{2191}' | '\u{2193}'
    ) || c.is_ascii_digit()
}

fn viseme_of_consonant(place: Place, manner: Manner, voiced: bool) -> Viseme {
    use Manner::*;
    use Place::*;
    match (place, manner) {
        (Bilabial, Fricative) => Viseme::V16,
        (Bilabial, _) => Viseme::V13,
        (Labiodental, _) => Viseme::V16,
        (LabialVelar, _) => Viseme::V12,
        (_, Lateral) => Viseme::V11,
        (_, Rhotic) => Viseme::V10,
        // Table 1: SH is v15 but ZH is v14.
        (PostAlveolar, _) if voiced => Viseme::V14,
        (PostAlveolar, _) => Viseme::V15,
        (Palatal, Approximant | Fricative) => Viseme::V09,
        (Glottal, _) => Viseme::V02,
        _ => Viseme::V14,
    }
}

fn viseme_of_vowel(height: u8, back: u8, round: bool, rhotic: bool) -> Viseme {
    if rhotic {
        return Viseme::V10;
    }
    if round {
        return match height {
            0 | 1 => Viseme::V05,
            2 => Viseme::V04,
            _ => Viseme::V03,
        };
    }
    match (back, height) {
        (_, 6) => Viseme::V01,
        (0, 0) => Viseme::V09,
        (0, 1) => Viseme::V07,
        (0, 2 | 3) => Viseme::V08,
        (0, _) => Viseme::V06,
        (_, 0 | 1) => Viseme::V07,
        _ => Viseme::V02,
    }
}

fn single_viseme(seg: Seg) -> Viseme {
    match seg {
        Seg::Vowel {
            height,
            back,
            round,
            rhotic,
        } => viseme_of_vowel(height, back, round, rhotic),
        Seg::Cons {
            place,
            manner,
            voiced,
        } => viseme_of_consonant(place, manner, voiced),
    }
}

fn diphthong_viseme(first: Seg, last: Seg) -> Viseme {
    let (
        Seg::Vowel {
            height: h1,
            back: b1,
            round: r1,
            ..
        },
        Seg::Vowel {
            height: h2,
            back: b2,
            round: r2,
            rhotic,
        },
    ) = (first, last)
    else {
        return single_viseme(first);
    };
    let open = h1 >= 5 && !r1;
    let high_glide = h2 <= 2 && !rhotic;
    let front_glide = high_glide && b2 == 0;
    let back_glide = high_glide && b2 == 2 && r2;
    if open && front_glide {
        Viseme::V07
    } else if open && back_glide {
        Viseme::V04
    } else if r1 && front_glide {
        Viseme::V05
    } else if b1 == 0 && !r1 && (2..=4).contains(&h1) && front_glide {
        Viseme::V08
    } else if (2..=3).contains(&h1) && back_glide {
        Viseme::V04
    } else {
        single_viseme(first)
    }
}

/// Base letters of one phone symbol (modifiers and stress dropped); `None` if a letter is
/// not IPA this module knows.
fn segments(symbol: &str) -> Option<Vec<Seg>> {
    let mut segs = Vec::new();
    for c in symbol.chars() {
        if is_modifier(c) || is_ignorable(c) || c == '\u{0361}' || c == '_' {
            continue;
        }
        segs.push(features(c)?);
    }
    Some(segs)
}

/// The viseme class of one IPA phone (a letter with diacritics, a diphthong or an
/// affricate). `None` for symbols with unknown letters or no letter at all.
pub fn viseme_of_ipa(symbol: &str) -> Option<Viseme> {
    let segs = segments(symbol)?;
    let first = *segs.first()?;
    let last = *segs.last()?;
    Some(match (first, last) {
        (Seg::Vowel { .. }, Seg::Vowel { .. }) if segs.len() > 1 => diphthong_viseme(first, last),
        (Seg::Cons { .. }, Seg::Cons { place, manner, .. }) if segs.len() > 1 => {
            if place == Place::PostAlveolar {
                Viseme::V15
            } else {
                viseme_of_consonant(place, manner, false)
            }
        }
        (Seg::Vowel { .. }, _) => single_viseme(first),
        (_, Seg::Vowel { .. }) => single_viseme(last),
        _ => single_viseme(first),
    })
}

/// One phone of espeak-ng IPA output, with the stress of its syllable when it is a vowel
/// (1 primary, 2 secondary, 0 unstressed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpaPhone {
    pub symbol: String,
    pub stress: Option<u8>,
}

/// A letter of espeak-ng output that this module cannot classify.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown IPA symbol {symbol:?} in {ipa:?}")]
pub struct UnknownIpa {
    pub symbol: String,
    pub ipa: String,
}

/// Removes `(en)`-style language switch markers.
pub(super) fn strip_language_markers(ipa: &str) -> String {
    let mut out = String::with_capacity(ipa.len());
    let mut depth = 0usize;
    for c in ipa.chars() {
        match c {
            '(' => depth += 1,
            ')' => depth = depth.saturating_sub(1),
            _ if depth == 0 => out.push(c),
            _ => {}
        }
    }
    out
}

/// Splits espeak-ng IPA (`--sep=_`) into phones. Vowel sequences inside one espeak phoneme
/// stay one phone (diphthongs); a phoneme mixing vowels and consonants (espeak's rhotic
/// vowels such as `ɑːɹ`) is split at the boundary; consonant clusters inside one phoneme stay
/// together (affricates `ts`, `tʃ`).
pub fn ipa_phones(ipa: &str) -> Result<Vec<IpaPhone>, UnknownIpa> {
    let clean = strip_language_markers(ipa);
    let mut phones = Vec::new();
    let mut pending_stress: Option<u8> = None;
    for token in clean.split(|c: char| c == '_' || c.is_whitespace()) {
        let mut unit = String::new();
        let mut unit_is_vowel: Option<bool> = None;
        for c in token.chars() {
            match c {
                'ˈ' => pending_stress = Some(1),
                'ˌ' => pending_stress = Some(2),
                _ if is_ignorable(c) => {}
                _ if is_modifier(c) || c == '\u{0361}' => unit.push(c),
                _ => {
                    let Some(seg) = features(c) else {
                        return Err(UnknownIpa {
                            symbol: c.to_string(),
                            ipa: ipa.to_string(),
                        });
                    };
                    let is_vowel = matches!(seg, Seg::Vowel { .. });
                    if unit_is_vowel.is_some_and(|v| v != is_vowel) {
                        push_unit(&mut phones, &mut unit, unit_is_vowel, &mut pending_stress);
                    }
                    unit_is_vowel = Some(is_vowel);
                    unit.push(c);
                }
            }
        }
        push_unit(&mut phones, &mut unit, unit_is_vowel, &mut pending_stress);
    }
    Ok(phones)
}

fn push_unit(
    phones: &mut Vec<IpaPhone>,
    unit: &mut String,
    is_vowel: Option<bool>,
    pending_stress: &mut Option<u8>,
) {
    if unit.is_empty() || is_vowel.is_none() {
        unit.clear();
        return;
    }
    let stress = if is_vowel == Some(true) {
        Some(pending_stress.take().unwrap_or(0))
    } else {
        None
    };
    phones.push(IpaPhone {
        symbol: std::mem::take(unit),
        stress,
    });
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::transcript::viseme::viseme_of_arpabet;

    #[test]
    fn ipa_phones_split_espeak_output() {
        let phones = ipa_phones("v_ˈiː_d_eː_ˌoː b_ə__ˈa_ɾ_b_aɪ_t_ə_n (en)_ts_ɑːɹ").unwrap();
        let symbols: Vec<&str> = phones.iter().map(|p| p.symbol.as_str()).collect();
        assert_eq!(
            symbols,
            [
                "v", "iː", "d", "eː", "oː", "b", "ə", "a", "ɾ", "b", "aɪ", "t", "ə", "n", "ts",
                "ɑː", "ɹ"
            ]
        );
        assert_eq!(phones[1].stress, Some(1));
        assert_eq!(phones[3].stress, Some(0));
        assert_eq!(phones[4].stress, Some(2));
        assert_eq!(phones[0].stress, None);
        assert!(
            ipa_phones("ʃ_m_ɛ1_t_ɜː1").is_ok(),
            "tone digits are ignored"
        );
        assert!(ipa_phones("k_☃").is_err());
    }

    #[test]
    fn ipa_visemes_agree_with_table_1_for_english_sounds() {
        // The IPA counterpart of every ARPABET phone lands in that phone's Table 1 class.
        let pairs = [
            ("ɑ", "AA"),
            ("æ", "AE"),
            ("ʌ", "AH"),
            ("ə", "AH"),
            ("ɔ", "AO"),
            ("aʊ", "AW"),
            ("aɪ", "AY"),
            ("b", "B"),
            ("tʃ", "CH"),
            ("d", "D"),
            ("ð", "DH"),
            ("ɛ", "EH"),
            ("ɚ", "ER"),
            ("eɪ", "EY"),
            ("f", "F"),
            ("ɡ", "G"),
            ("h", "HH"),
            ("ɪ", "IH"),
            ("iː", "IY"),
            ("dʒ", "JH"),
            ("k", "K"),
            ("l", "L"),
            ("m", "M"),
            ("n", "N"),
            ("ŋ", "NG"),
            ("oʊ", "OW"),
            ("ɔɪ", "OY"),
            ("p", "P"),
            ("ɹ", "R"),
            ("s", "S"),
            ("ʃ", "SH"),
            ("t", "T"),
            ("θ", "TH"),
            ("ʊ", "UH"),
            ("uː", "UW"),
            ("v", "V"),
            ("w", "W"),
            ("j", "Y"),
            ("z", "Z"),
            ("ʒ", "ZH"),
        ];
        for (ipa, arpa) in pairs {
            assert_eq!(
                viseme_of_ipa(ipa),
                viseme_of_arpabet(arpa),
                "{ipa} vs {arpa}"
            );
        }
    }

    #[test]
    fn ipa_visemes_for_german_sounds() {
        use Viseme::*;
        let cases = [
            ("ç", V09),
            ("x", V14),
            ("ʁ", V14),
            ("ts", V14),
            ("pf", V16),
            ("y", V05),
            ("ʏ", V05),
            ("øː", V04),
            ("œ", V03),
            ("aː", V01),
            ("ɔʏ", V05),
            ("aʊ", V04),
            ("ɐ", V02),
            ("ʔ", V02),
            ("ˈa", V01),
            ("n̩", V14),
        ];
        for (ipa, v) in cases {
            assert_eq!(viseme_of_ipa(ipa), Some(v), "{ipa}");
        }
        assert_eq!(viseme_of_ipa("☃"), None);
        assert_eq!(viseme_of_ipa(""), None);
    }
}
