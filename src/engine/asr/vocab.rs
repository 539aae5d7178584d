//! Whisper's vocabulary (`vocabulary.txt`: one GPT-2 byte-level BPE token per line, the
//! specials after the 50,257 text tokens) and the model's `config.json` (language tokens,
//! suppressed tokens). Turns token ids back into UTF-8 text; nothing here encodes text.

use std::collections::HashMap;
use std::path::Path;

use super::AsrError;

pub struct Vocab {
    tokens: Vec<String>,
    ids: HashMap<String, u32>,
    /// GPT-2's byte-to-printable-character map, inverted.
    bytes: HashMap<char, u8>,
    pub eot: u32,
    pub sot: u32,
    pub transcribe: u32,
    pub no_timestamps: u32,
    pub no_speech: u32,
    pub start_of_prev: u32,
    /// Language tokens with their codes (`<|en|>` → "en").
    pub languages: Vec<(u32, String)>,
    pub suppress: Vec<u32>,
    pub suppress_at_begin: Vec<u32>,
}

#[derive(serde::Deserialize)]
struct Config {
    lang_ids: Vec<u32>,
    suppress_ids: Vec<u32>,
    suppress_ids_begin: Vec<u32>,
}

impl Vocab {
    pub fn load(dir: &Path) -> Result<Self, AsrError> {
        let vocab_path = dir.join("vocabulary.txt");
        let config_path = dir.join("config.json");
        let read = |p: &Path| {
            std::fs::read_to_string(p).map_err(|e| AsrError::ModelUnreadable {
                path: p.to_path_buf(),
                detail: e.to_string(),
            })
        };
        let text = read(&vocab_path)?;
        let config: Config =
            serde_json::from_str(&read(&config_path)?).map_err(|e| AsrError::ModelDamaged {
                path: config_path.clone(),
                detail: e.to_string(),
            })?;
        Self::new(
            text.lines().map(str::to_owned).collect(),
            config,
            &vocab_path,
        )
    }

    fn new(tokens: Vec<String>, config: Config, path: &Path) -> Result<Self, AsrError> {
        let ids: HashMap<String, u32> = tokens
            .iter()
            .enumerate()
            .map(|(i, t)| (t.clone(), i as u32))
            .collect();
        let id = |name: &str| {
            ids.get(name)
                .copied()
                .ok_or_else(|| AsrError::ModelDamaged {
                    path: path.to_path_buf(),
                    detail: format!("it has no token {name}"),
                })
        };
        let languages = config
            .lang_ids
            .iter()
            .filter_map(|&i| {
                let t = tokens.get(i as usize)?;
                let code = t.strip_prefix("<|")?.strip_suffix("|>")?;
                Some((i, code.to_owned()))
            })
            .collect();
        Ok(Self {
            eot: id("<|endoftext|>")?,
            sot: id("<|startoftranscript|>")?,
            transcribe: id("<|transcribe|>")?,
            no_timestamps: id("<|notimestamps|>")?,
            no_speech: id("<|nocaptions|>").or_else(|_| id("<|nospeech|>"))?,
            start_of_prev: id("<|startofprev|>")?,
            languages,
            suppress: config.suppress_ids,
            suppress_at_begin: config.suppress_ids_begin,
            bytes: byte_decoder(),
            tokens,
            ids,
        })
    }

    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.tokens.len()
    }

    /// Whether `id` is a text token (not a special or timestamp token).
    pub fn is_text(&self, id: u32) -> bool {
        id < self.eot
    }

    pub fn language_token(&self, code: &str) -> Option<u32> {
        self.ids.get(&format!("<|{code}|>")).copied()
    }

    /// The bytes of text token `id` (empty for specials).
    pub fn token_bytes(&self, id: u32) -> Vec<u8> {
        if !self.is_text(id) {
            return Vec::new();
        }
        self.tokens
            .get(id as usize)
            .map(|t| {
                t.chars()
                    .filter_map(|c| self.bytes.get(&c).copied())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The text of a run of tokens (specials dropped; invalid UTF-8 replaced).
    pub fn text(&self, ids: &[u32]) -> String {
        let bytes: Vec<u8> = ids.iter().flat_map(|&i| self.token_bytes(i)).collect();
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

/// GPT-2's `bytes_to_unicode`, inverted: the printable character that stands for each byte.
fn byte_decoder() -> HashMap<char, u8> {
    let printable = |b: u32| {
        (u32::from('!')..=u32::from('~')).contains(&b)
            || (0xA1..=0xAC).contains(&b)
            || (0xAE..=0xFF).contains(&b)
    };
    let mut map = HashMap::new();
    let mut extra = 0;
    for b in 0u32..256 {
        let c = if printable(b) {
            b
        } else {
            extra += 1;
            255 + extra
        };
        if let Some(c) = char::from_u32(c) {
            map.insert(c, b as u8);
        }
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vocab() -> Vocab {
        let mut tokens: Vec<String> = ["Hello", "Ġworld", "!", "Ġcaf", "Ã©"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for s in [
            "<|endoftext|>",
            "<|startoftranscript|>",
            "<|en|>",
            "<|de|>",
            "<|transcribe|>",
        ]
        .iter()
        .chain(&["<|startofprev|>", "<|nocaptions|>", "<|notimestamps|>"])
        {
            tokens.push(s.to_string());
        }
        let config = Config {
            lang_ids: vec![7, 8],
            suppress_ids: vec![],
            suppress_ids_begin: vec![],
        };
        Vocab::new(tokens, config, Path::new("vocabulary.txt")).unwrap()
    }

    #[test]
    fn decodes_byte_level_tokens_and_drops_specials() {
        let v = vocab();
        assert_eq!(v.eot, 5);
        assert_eq!(v.text(&[0, 1, 2, 6, 3, 4]), "Hello world! café");
        assert_eq!(v.language_token("de"), Some(8));
        assert_eq!(v.languages[0].1, "en");
    }

    #[test]
    fn byte_map_is_a_bijection_onto_bytes() {
        let m = byte_decoder();
        assert_eq!(m.len(), 256);
        assert_eq!(m.get(&'Ġ'), Some(&b' '));
        assert_eq!(m.get(&'Ċ'), Some(&b'\n'));
    }
}
