//! English IPA from espeak-ng (`en-us` voice) → CMUdict-style ARPABET with stress digits,
//! for words CMUdict does not know.
//!
//! The table covers espeak-ng's American English phoneme inventory, including its
//! r-coloured vowels (`ɑːɹ`, `oːɹ`, `ɪɹ`, `aɪɚ`), syllabic consonants (`n̩` → AH0 N), flaps
//! (`ɾ` → T, as CMUdict writes "better" B EH1 T ER0) and glottal stops (`ʔ` → T). Pure; no I/O.

use super::ipa::{is_ignorable, is_modifier, strip_language_markers, UnknownIpa};

/// English IPA (espeak-ng `en-us`) units and their ARPABET phones; `*` marks the vowel that
/// takes the syllable's stress digit. Longest units first.
const ENGLISH: &[(&str, &[&str])] = &[
    ("aɪɚ", &["AY*", "ER0"]),
    ("aɪə", &["AY*", "AH0"]),
    ("aʊɚ", &["AW*", "ER0"]),
    ("aʊə", &["AW*", "AH0"]),
    ("ɜːɹ", &["ER*"]),
    ("ɑːɹ", &["AA*", "R"]),
    ("oːɹ", &["AO*", "R"]),
    ("ɔːɹ", &["AO*", "R"]),
    ("ɔɹ", &["AO*", "R"]),
    ("ɪɹ", &["IH*", "R"]),
    ("iɹ", &["IY*", "R"]),
    ("ʊɹ", &["UH*", "R"]),
    ("ɛɹ", &["EH*", "R"]),
    ("iə", &["IY*", "AH0"]),
    ("əl", &["AH*", "L"]),
    ("əʊ", &["OW*"]),
    ("aɪ", &["AY*"]),
    ("aʊ", &["AW*"]),
    ("ɔɪ", &["OY*"]),
    ("eɪ", &["EY*"]),
    ("oʊ", &["OW*"]),
    ("tʃ", &["CH"]),
    ("dʒ", &["JH"]),
    ("ɑː", &["AA*"]),
    ("ɔː", &["AO*"]),
    ("oː", &["AO*"]),
    ("iː", &["IY*"]),
    ("uː", &["UW*"]),
    ("ɜː", &["ER*"]),
    ("ɛː", &["EH*"]),
    ("ɪː", &["IH*"]),
    ("n̩", &["AH0", "N"]),
    ("l̩", &["AH0", "L"]),
    ("m̩", &["AH0", "M"]),
    ("ɑ", &["AA*"]),
    ("ɒ", &["AA*"]),
    ("æ", &["AE*"]),
    ("a", &["AE*"]),
    ("ʌ", &["AH*"]),
    ("ə", &["AH*"]),
    ("ɐ", &["AH*"]),
    ("ɔ", &["AO*"]),
    ("o", &["OW*"]),
    ("ɛ", &["EH*"]),
    ("e", &["EY*"]),
    ("ɚ", &["ER*"]),
    ("ɝ", &["ER*"]),
    ("ɜ", &["ER*"]),
    ("ɪ", &["IH*"]),
    ("ᵻ", &["IH*"]),
    ("i", &["IY*"]),
    ("y", &["UW*"]),
    ("ʊ", &["UH*"]),
    ("u", &["UW*"]),
    ("b", &["B"]),
    ("d", &["D"]),
    ("ð", &["DH"]),
    ("f", &["F"]),
    ("ɡ", &["G"]),
    ("g", &["G"]),
    ("h", &["HH"]),
    ("j", &["Y"]),
    ("k", &["K"]),
    ("x", &["K"]),
    ("l", &["L"]),
    ("ɫ", &["L"]),
    ("m", &["M"]),
    ("n", &["N"]),
    ("ŋ", &["NG"]),
    ("p", &["P"]),
    ("ɹ", &["R"]),
    ("r", &["R"]),
    ("ɾ", &["T"]),
    ("ʔ", &["T"]),
    ("s", &["S"]),
    ("ʃ", &["SH"]),
    ("t", &["T"]),
    ("θ", &["TH"]),
    ("v", &["V"]),
    ("w", &["W"]),
    ("ʍ", &["W"]),
    ("z", &["Z"]),
    ("ʒ", &["ZH"]),
    ("ç", &["HH"]),
];

/// Maps espeak-ng `en-us` IPA (with `--sep=_`) to CMUdict-style ARPABET with stress digits.
///
/// Stress marks give the next vowel 1 (ˈ) or 2 (ˌ); other vowels get 0. An `ɹ` right after
/// an r-coloured vowel (ER) is absorbed, as CMUdict writes "ER" alone. Nasalization and other
/// diacritics not in the table are dropped; unknown letters are an error.
pub fn arpabet_from_english_ipa(ipa: &str) -> Result<Vec<String>, UnknownIpa> {
    let clean = strip_language_markers(ipa);
    let mut out: Vec<String> = Vec::new();
    let mut stress: Option<u8> = None;
    for token in clean.split(|c: char| c == '_' || c.is_whitespace()) {
        let kept: String = token
            .chars()
            .filter(|&c| {
                if c == 'ˈ' || c == 'ˌ' {
                    return true;
                }
                !is_ignorable(c) && (!is_modifier(c) || matches!(c, 'ː' | '\u{0329}'))
            })
            .collect();
        let mut rest = kept.as_str();
        while let Some(c) = rest.chars().next() {
            if c == 'ˈ' || c == 'ˌ' {
                stress = Some(if c == 'ˈ' { 1 } else { 2 });
                rest = &rest[c.len_utf8()..];
                continue;
            }
            let Some((unit, phones)) = ENGLISH.iter().find(|(u, _)| rest.starts_with(u)) else {
                return Err(UnknownIpa {
                    symbol: c.to_string(),
                    ipa: ipa.to_string(),
                });
            };
            rest = &rest[unit.len()..];
            let absorb_r = *phones == ["R"] && out.last().is_some_and(|p| p.starts_with("ER"));
            if absorb_r {
                continue;
            }
            for p in phones.iter() {
                match p.strip_suffix('*') {
                    Some(base) => out.push(format!("{base}{}", stress.take().unwrap_or(0))),
                    None => out.push((*p).to_string()),
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arpa(ipa: &str) -> String {
        arpabet_from_english_ipa(ipa).unwrap().join(" ")
    }

    #[test]
    fn english_ipa_maps_to_cmudict_style_arpabet() {
        assert_eq!(arpa("h_ə_l_ˈoʊ"), "HH AH0 L OW1");
        assert_eq!(arpa("ɐ_k_ɹ_ˈɛ_d_ɪ_ɾ_ᵻ_d"), "AH0 K R EH1 D IH0 T IH0 D");
        assert_eq!(arpa("ɐ_f_ˈɜː_m_d"), "AH0 F ER1 M D");
        assert_eq!(arpa("h_ɪ_s_t_ˈoː_ɹ_iə_n"), "HH IH0 S T AO1 R IY0 AH0 N");
        assert_eq!(arpa("ˈæ_m_ɚ_ɹ_ˌɪ_h_oʊ_s_t"), "AE1 M ER0 IH2 HH OW0 S T");
        assert_eq!(arpa("f_ˈaɪɚ"), "F AY1 ER0");
        assert_eq!(arpa("k_ˌɑːɹ_b"), "K AA2 R B");
        assert_eq!(arpa("(en)_ɑ̃_"), "AA0");
        assert!(arpabet_from_english_ipa("q_ʘ").is_err());
    }
}
