//! espeak-ng's C library (`libespeak-ng.so.1`, Debian `libespeak-ng1`, a dependency of the
//! `espeak-ng` program) loaded at run time, for the IPA of words the dictionary lacks. The
//! editor plans after every keystroke and a word being typed is rarely a dictionary word
//! ("su", "sup", …): starting the `espeak-ng` program for each costs 20–60 ms of a
//! keystroke's plan, the library call well under one. Its output is the program's
//! (`-q --ipa --sep=_`): both run espeak-ng's translator; a test compares them.
//!
//! It also speaks: [`synth`] synthesizes text with the phoneme and word events the
//! synthesizer reports, so TTS of new words needs no aligner in any espeak-ng language.
//!
//! The library is not thread-safe: every call holds one lock. When it cannot be loaded or
//! initialised, [`Library::get`] says why and callers run the program instead.
#![allow(unsafe_code)]

pub mod synth;

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::{Mutex, OnceLock};

/// `AUDIO_OUTPUT_SYNCHRONOUS`: no audio device, nothing played.
const AUDIO_OUTPUT_SYNCHRONOUS: c_int = 2;
/// `espeakINITIALIZE_DONT_EXIT`: report errors instead of exiting the process.
const INITIALIZE_DONT_EXIT: c_int = 0x8000;
/// `espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_PHONEME_IPA`: synthesis reports each
/// phoneme, named in IPA ([`synth`]); `espeak_TextToPhonemes` is not affected.
const INITIALIZE_PHONEME_EVENTS_IPA: c_int = 0x0001 | 0x0002;
const CHARS_UTF8: c_int = 1;
/// `espeakPHONEMES_IPA` with `_` (bits 8–23) between phonemes, as `--ipa --sep=_`.
const PHONEMES_IPA_SEP: c_int = 0x02 | ((b'_' as c_int) << 8);

type Initialize = unsafe extern "C" fn(c_int, c_int, *const c_char, c_int) -> c_int;
type SetVoiceByName = unsafe extern "C" fn(*const c_char) -> c_int;
type TextToPhonemes = unsafe extern "C" fn(*mut *const c_void, c_int, c_int) -> *const c_char;

/// The loaded library and the voice it is set to.
pub struct Library {
    set_voice: SetVoiceByName,
    to_phonemes: TextToPhonemes,
    synth: synth::Functions,
    /// Samples per second of synthesized speech.
    rate: u32,
    voice: Mutex<Option<String>>,
    /// Keeps the functions above valid.
    _lib: libloading::Library,
}

impl Library {
    /// The process's one library, loaded and initialised on first use.
    pub fn get() -> Result<&'static Library, String> {
        static LIB: OnceLock<Result<Library, String>> = OnceLock::new();
        LIB.get_or_init(Library::load)
            .as_ref()
            .map_err(Clone::clone)
    }

    fn load() -> Result<Library, String> {
        // SAFETY: loading runs the library's initialisers; libespeak-ng has none with
        // preconditions. The symbols are looked up with the C signatures of
        // espeak-ng 1.51's speak_lib.h (declared above), and stay valid while `_lib` lives.
        unsafe {
            let lib = libloading::Library::new("libespeak-ng.so.1")
                .map_err(|e| format!("libespeak-ng.so.1 could not be loaded: {e}"))?;
            let init: Initialize = *lib.get(b"espeak_Initialize\0").map_err(|e| e.to_string())?;
            let set_voice: SetVoiceByName = *lib
                .get(b"espeak_SetVoiceByName\0")
                .map_err(|e| e.to_string())?;
            let to_phonemes: TextToPhonemes = *lib
                .get(b"espeak_TextToPhonemes\0")
                .map_err(|e| e.to_string())?;
            let synth = synth::Functions::load(&lib)?;
            let rate = init(
                AUDIO_OUTPUT_SYNCHRONOUS,
                0,
                std::ptr::null(),
                INITIALIZE_DONT_EXIT | INITIALIZE_PHONEME_EVENTS_IPA,
            );
            if rate <= 0 {
                return Err(format!(
                    "espeak_Initialize failed ({rate}): its data folder is missing?"
                ));
            }
            synth.install_callback();
            Ok(Library {
                set_voice,
                to_phonemes,
                synth,
                rate: rate as u32,
                voice: Mutex::new(None),
                _lib: lib,
            })
        }
    }

    /// The IPA of `text` in `voice`, phonemes joined by `_`, clauses by a space (as the
    /// program prints them).
    pub fn ipa(&self, text: &str, voice: &str) -> Result<String, String> {
        let text = CString::new(text).map_err(|_| "the word holds a NUL byte".to_string())?;
        let current = self.locked_with_voice(voice)?;
        let mut clauses = Vec::new();
        let mut ptr = text.as_ptr().cast::<c_void>();
        while !ptr.is_null() {
            // SAFETY: `ptr` points into `text` (NUL-terminated, alive for the loop), and
            // espeak-ng advances it within the text or sets it to NULL at its end. The
            // returned string is the library's static buffer, copied before the next call,
            // all under the lock.
            let out = unsafe { (self.to_phonemes)(&mut ptr, CHARS_UTF8, PHONEMES_IPA_SEP) };
            if out.is_null() {
                break;
            }
            // SAFETY: a NUL-terminated string from the library (see above).
            let clause = unsafe { CStr::from_ptr(out) }.to_string_lossy();
            let clause = clause.trim();
            if !clause.is_empty() {
                clauses.push(clause.to_string());
            }
        }
        drop(current);
        if clauses.is_empty() {
            return Err("espeak-ng gave no phonemes".into());
        }
        Ok(clauses.join(" "))
    }
}

impl Library {
    /// The library's lock, held with `voice` set (every call goes through it).
    fn locked_with_voice(
        &self,
        voice: &str,
    ) -> Result<std::sync::MutexGuard<'_, Option<String>>, String> {
        let voice_c = CString::new(voice).map_err(|_| "the voice holds a NUL byte")?;
        let mut current = self.voice.lock().unwrap_or_else(|e| e.into_inner());
        if current.as_deref() != Some(voice) {
            // SAFETY: a NUL-terminated string; calls are serialised by the lock held.
            let err = unsafe { (self.set_voice)(voice_c.as_ptr()) };
            if err != 0 {
                *current = None;
                return Err(format!("espeak-ng has no voice {voice:?}"));
            }
            *current = Some(voice.to_string());
        }
        Ok(current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The program's output for the same words (`-q --ipa --sep=_ -v VOICE --stdin`).
    fn program(word: &str, voice: &str) -> String {
        use std::io::Write;
        let mut child = std::process::Command::new("espeak-ng")
            .args(["-q", "--ipa", "--sep=_", "-v", voice, "--stdin"])
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("espeak-ng runs");
        child
            .stdin
            .take()
            .expect("stdin")
            .write_all(format!("{word}\n").as_bytes())
            .expect("written");
        let out = child.wait_with_output().expect("finished");
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }

    #[test]
    fn the_library_says_what_the_program_says() {
        let lib = Library::get().expect("libespeak-ng.so.1 loads (set-up installs it)");
        let cases = [
            ("en", "supercal"),
            ("en", "su"),
            ("en", "really"),
            ("en", "don't"),
            ("en", "Zyxwq"),
            ("en", "3.5"),
            ("en", "hello,world"),
            ("de", "Straße"),
            ("en", "again"),
        ];
        for (voice, word) in cases {
            assert_eq!(
                lib.ipa(word, voice).unwrap(),
                program(word, voice),
                "{word}"
            );
        }
    }

    #[test]
    fn an_unknown_voice_is_refused() {
        let lib = Library::get().expect("loads");
        assert!(lib.ipa("hello", "no-such-voice-xx").is_err());
        assert_eq!(lib.ipa("hello", "en").unwrap(), program("hello", "en"));
    }
}
