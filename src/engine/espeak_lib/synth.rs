//! Speech from espeak-ng's library with the synthesizer's own timing: the samples, and where
//! each word and each phoneme (named in IPA) starts in them, from the `espeakEVENT_WORD` and
//! `espeakEVENT_PHONEME` events of synchronous synthesis. These times are exact (they are
//! where the synthesizer put the phoneme), in every language espeak-ng speaks, so a TTS
//! voice needs no aligner of its language (issue 25).
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_uint, c_void, CString};

use super::Library;

/// `espeakEVENT_WORD`, `espeakEVENT_PHONEME`, `espeakEVENT_LIST_TERMINATED`.
const EVENT_WORD: c_int = 1;
const EVENT_PHONEME: c_int = 7;
const EVENT_LIST_TERMINATED: c_int = 0;
/// `POS_CHARACTER` and `espeakCHARS_UTF8`.
const POS_CHARACTER: c_int = 1;
const CHARS_UTF8: c_uint = 1;

/// `espeak_EVENT`'s `id` (speak_lib.h of espeak-ng 1.51).
#[repr(C)]
union EventId {
    number: c_int,
    name: *const c_char,
    string: [u8; 8],
}

/// `espeak_EVENT` (speak_lib.h of espeak-ng 1.51).
#[repr(C)]
struct Event {
    kind: c_int,
    unique_identifier: c_uint,
    /// 1-based, in characters of the text.
    text_position: c_int,
    /// Characters of the word (word events).
    length: c_int,
    audio_position: c_int,
    /// The sample where the event is, counted from the start of the synthesis.
    sample: c_int,
    user_data: *mut c_void,
    id: EventId,
}

type Callback = unsafe extern "C" fn(*mut i16, c_int, *mut Event) -> c_int;
type SetSynthCallback = unsafe extern "C" fn(Option<Callback>);
type Synth = unsafe extern "C" fn(
    *const c_void,
    usize,
    c_uint,
    c_int,
    c_uint,
    c_uint,
    *mut c_uint,
    *mut c_void,
) -> c_int;

/// The synthesis functions of the loaded library.
pub(super) struct Functions {
    set_callback: SetSynthCallback,
    synth: Synth,
}

impl Functions {
    /// # Safety
    /// `lib` is libespeak-ng; the returned functions are valid while it is loaded.
    pub(super) unsafe fn load(lib: &libloading::Library) -> Result<Self, String> {
        Ok(Self {
            set_callback: *lib
                .get(b"espeak_SetSynthCallback\0")
                .map_err(|e| e.to_string())?,
            synth: *lib.get(b"espeak_Synth\0").map_err(|e| e.to_string())?,
        })
    }

    /// # Safety
    /// After `espeak_Initialize`, before any synthesis.
    pub(super) unsafe fn install_callback(&self) {
        (self.set_callback)(Some(collect));
    }
}

/// What the synthesizer reported at a sample.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Mark {
    /// A word starts: its first character in the text (0-based, in characters) and its
    /// length in characters.
    Word { char_start: usize, chars: usize },
    /// A phoneme starts, named in IPA; empty for a pause.
    Phoneme { ipa: String },
}

/// Synthesized speech: mono 16-bit samples at `rate`, and the marks in order with the sample
/// where each is.
#[derive(Debug, Clone, PartialEq)]
pub struct Speech {
    pub rate: u32,
    pub samples: Vec<i16>,
    pub marks: Vec<(u64, Mark)>,
}

/// Filled by [`collect`] during one synthesis.
#[derive(Default)]
struct Collector {
    samples: Vec<i16>,
    marks: Vec<(u64, Mark)>,
}

/// The synthesis callback: appends the samples and the word and phoneme events to the
/// [`Collector`] given as the synthesis's user data. Must not unwind (it is called by C).
unsafe extern "C" fn collect(wav: *mut i16, count: c_int, events: *mut Event) -> c_int {
    if events.is_null() {
        return 0;
    }
    // SAFETY: espeak-ng passes an event list terminated by EVENT_LIST_TERMINATED whose
    // entries (the terminator included) carry the user data given to espeak_Synth: the
    // `Collector` that `Library::synth` keeps alive and exclusively borrowed for the call.
    let collector = unsafe { (*events).user_data.cast::<Collector>() };
    let Some(collector) = (unsafe { collector.as_mut() }) else {
        return 0;
    };
    if !wav.is_null() && count > 0 {
        // SAFETY: `count` samples at `wav`, valid for this call.
        let chunk = unsafe { std::slice::from_raw_parts(wav, count as usize) };
        collector.samples.extend_from_slice(chunk);
    }
    let mut at = events;
    loop {
        // SAFETY: within the terminated list (see above).
        let event = unsafe { &*at };
        if event.kind == EVENT_LIST_TERMINATED {
            break;
        }
        let sample = event.sample.max(0) as u64;
        match event.kind {
            EVENT_WORD => collector.marks.push((
                sample,
                Mark::Word {
                    char_start: event.text_position.max(1) as usize - 1,
                    chars: event.length.max(0) as usize,
                },
            )),
            EVENT_PHONEME => {
                // SAFETY: phoneme events name the phoneme in `id.string`, NUL-terminated
                // unless it fills all 8 bytes.
                let bytes = unsafe { event.id.string };
                let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
                let ipa = String::from_utf8_lossy(&bytes[..end]).into_owned();
                collector.marks.push((sample, Mark::Phoneme { ipa }));
            }
            _ => {}
        }
        // SAFETY: not past the terminator, which was not reached yet.
        at = unsafe { at.add(1) };
    }
    0
}

impl Library {
    /// `text` spoken by `voice`, with its word and phoneme marks.
    pub fn synth(&self, text: &str, voice: &str) -> Result<Speech, String> {
        let text_c = CString::new(text).map_err(|_| "the text holds a NUL byte".to_string())?;
        let held = self.locked_with_voice(voice)?;
        let mut collector = Collector::default();
        let bytes = text_c.as_bytes_with_nul();
        // SAFETY: synchronous synthesis calls `collect` on this thread before it returns,
        // with `collector` (alive and not otherwise borrowed until then) as user data; the
        // text is NUL-terminated and `bytes.len()` long. Calls are serialised by `held`.
        let err = unsafe {
            (self.synth.synth)(
                bytes.as_ptr().cast::<c_void>(),
                bytes.len(),
                0,
                POS_CHARACTER,
                0,
                CHARS_UTF8,
                std::ptr::null_mut(),
                (&mut collector as *mut Collector).cast::<c_void>(),
            )
        };
        drop(held);
        if err != 0 {
            return Err(format!("espeak_Synth failed ({err}) for {text:?}"));
        }
        if collector.samples.is_empty() {
            return Err(format!("espeak-ng made no sound for {text:?}"));
        }
        Ok(Speech {
            rate: self.rate,
            samples: collector.samples,
            marks: collector.marks,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phonemes_of(speech: &Speech) -> Vec<&str> {
        speech
            .marks
            .iter()
            .filter_map(|(_, m)| match m {
                Mark::Phoneme { ipa } if !ipa.is_empty() => Some(ipa.as_str()),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn german_speech_comes_with_its_words_and_ipa_phonemes_in_order() {
        let lib = Library::get().expect("libespeak-ng.so.1 loads (set-up installs it)");
        let s = lib.synth("Guten Morgen, wie geht es dir?", "de").unwrap();
        assert_eq!(s.rate, 22_050);
        let secs = s.samples.len() as f64 / f64::from(s.rate);
        assert!(secs > 1.0 && secs < 3.0, "{secs} s");
        let words: Vec<(usize, usize)> = s
            .marks
            .iter()
            .filter_map(|(_, m)| match m {
                Mark::Word { char_start, chars } => Some((*char_start, *chars)),
                _ => None,
            })
            .collect();
        assert_eq!(words, [(0, 5), (6, 6), (14, 3), (18, 4), (23, 2), (26, 3)]);
        let phonemes = phonemes_of(&s);
        assert_eq!(&phonemes[..5], ["ɡ", "uː", "t", "ə", "n"], "{phonemes:?}");
        assert!(phonemes.contains(&"eː"), "{phonemes:?}");
        let samples: Vec<u64> = s.marks.iter().map(|(at, _)| *at).collect();
        assert!(samples.windows(2).all(|w| w[0] <= w[1]), "{samples:?}");
        assert!(*samples.last().unwrap() <= s.samples.len() as u64);
        // Sound where the phonemes are: "Guten" is not silent.
        let first_word_end = s.marks.iter().find_map(|(at, m)| {
            matches!(m, Mark::Word { char_start: 6, .. }).then_some(*at as usize)
        });
        let loud = s.samples[..first_word_end.unwrap()]
            .iter()
            .filter(|x| x.unsigned_abs() > 1000)
            .count();
        assert!(loud > 1000, "{loud}");
    }

    #[test]
    fn a_second_voice_and_the_ipa_still_work_after_speaking() {
        let lib = Library::get().expect("loads");
        let fr = lib.synth("bonjour", "fr").unwrap();
        assert!(phonemes_of(&fr).contains(&"ʒ"), "{:?}", fr.marks);
        assert!(lib.synth("hello", "no-such-voice-xx").is_err());
        assert_eq!(lib.ipa("hello", "en").unwrap(), "h_ə_l_ˈəʊ");
    }
}
