//! A safe owner of one PocketSphinx decoder, configured for forced alignment (two passes:
//! word alignment, then phone alignment with `ps_set_alignment`); recognition is Whisper's
//! (`engine::asr`). All `unsafe` of the aligner lives here.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr;

use super::ffi::*;
use super::AlignError;

/// PocketSphinx works on 10 ms frames.
pub const FRAME_RATE: f64 = 100.0;

/// Where the en-us model files are.
#[derive(Debug, Clone)]
pub struct ModelPaths {
    pub hmm: PathBuf,
    pub dict: PathBuf,
    pub lm: PathBuf,
}

impl ModelPaths {
    /// The model folder of the PocketSphinx 5.1.1 sdist, where the data resolver
    /// ([`crate::engine::data_dir::Layout`]) says it is.
    pub fn locate() -> Result<Self, AlignError> {
        let root = crate::engine::data_dir::Layout::get().pocketsphinx.clone();
        let paths = Self {
            hmm: root.join("en-us/en-us"),
            dict: root.join("en-us/cmudict-en-us.dict"),
            lm: root.join("en-us/en-us.lm.bin"),
        };
        for p in [&paths.hmm.join("mdef"), &paths.dict, &paths.lm] {
            if !p.is_file() {
                return Err(AlignError::ModelMissing { path: p.clone() });
            }
        }
        Ok(paths)
    }
}

/// Beam widths; wider beams search more and fail less ("Final result does not match the
/// grammar").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beams {
    pub beam: f64,
    pub wbeam: f64,
    pub pbeam: f64,
}

impl Beams {
    /// PocketSphinx's defaults.
    pub const DEFAULT: Beams = Beams {
        beam: 1e-48,
        wbeam: 7e-29,
        pbeam: 1e-48,
    };

    pub const WIDE: Beams = Beams {
        beam: 1e-80,
        wbeam: 1e-60,
        pbeam: 1e-80,
    };
    pub const WIDEST: Beams = Beams {
        beam: 1e-120,
        wbeam: 1e-100,
        pbeam: 1e-120,
    };
}

/// A time span in 10 ms frames with the segment's log-domain acoustic score.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSegment {
    pub name: String,
    pub start: i32,
    pub frames: i32,
    /// Acoustic score (log base of the decoder's logmath; larger is better).
    pub score: i32,
    pub children: Vec<RawSegment>,
}

pub struct Sphinx {
    ps: *mut ps_decoder_t,
    config: *mut ps_config_t,
}

// A decoder is used by one thread at a time; it holds no thread-affine state.
unsafe impl Send for Sphinx {}

fn cstring(s: &str) -> Result<CString, AlignError> {
    CString::new(s).map_err(|_| AlignError::Internal(format!("text contains NUL: {s:?}")))
}

fn path_cstring(p: &Path) -> Result<CString, AlignError> {
    cstring(&p.to_string_lossy())
}

impl Sphinx {
    fn new(model: &ModelPaths, beams: Beams, ds: i64) -> Result<Self, AlignError> {
        unsafe {
            err_set_loglevel(ERR_FATAL);
            let config = ps_config_init(ptr::null());
            if config.is_null() {
                return Err(AlignError::Internal("ps_config_init failed".into()));
            }
            let set_str = |k: &str, v: Option<&CString>| -> Result<(), AlignError> {
                let key = cstring(k)?;
                ps_config_set_str(config, key.as_ptr(), v.map_or(ptr::null(), |v| v.as_ptr()));
                Ok(())
            };
            let set_f = |k: &str, v: f64| -> Result<(), AlignError> {
                let key = cstring(k)?;
                ps_config_set_float(config, key.as_ptr(), v);
                Ok(())
            };
            let hmm = path_cstring(&model.hmm)?;
            let dict = path_cstring(&model.dict)?;
            // PocketSphinx re-reads its log level from the config in ps_init.
            set_str("loglevel", Some(&cstring("FATAL")?))?;
            set_str("hmm", Some(&hmm))?;
            set_str("dict", Some(&dict))?;
            let key = cstring("samprate")?;
            ps_config_set_int(config, key.as_ptr(), 16_000);
            let key = cstring("ds")?;
            ps_config_set_int(config, key.as_ptr(), ds.max(1));
            set_str("lm", None)?;
            let key = cstring("bestpath")?;
            ps_config_set_bool(config, key.as_ptr(), 0);
            set_f("beam", beams.beam)?;
            set_f("wbeam", beams.wbeam)?;
            set_f("pbeam", beams.pbeam)?;
            ps_default_search_args(config);
            let ps = ps_init(config);
            if ps.is_null() {
                ps_config_free(config);
                return Err(AlignError::Internal(
                    "PocketSphinx could not load its model".into(),
                ));
            }
            Ok(Self { ps, config })
        }
    }

    pub fn for_alignment(model: &ModelPaths, beams: Beams) -> Result<Self, AlignError> {
        Self::new(model, beams, 1)
    }

    /// Alignment that scores the acoustic model only every `ds`-th frame (the others reuse
    /// it): about `ds` times less GMM work, coarser boundaries — enough to find pauses.
    pub fn for_coarse_alignment(
        model: &ModelPaths,
        beams: Beams,
        ds: i64,
    ) -> Result<Self, AlignError> {
        Self::new(model, beams, ds)
    }

    /// Whether the decoder's dictionary knows `word` (lowercase).
    pub fn knows(&self, word: &str) -> bool {
        let Ok(w) = cstring(word) else { return false };
        unsafe {
            let p = ps_lookup_word(self.ps, w.as_ptr());
            if p.is_null() {
                false
            } else {
                free(p.cast());
                true
            }
        }
    }

    /// Add `word` with a pronunciation in the model's phone set (ARPABET, no stress).
    pub fn add_word(&mut self, word: &str, phones: &str) -> Result<(), AlignError> {
        let (w, p) = (cstring(word)?, cstring(phones)?);
        let rv = unsafe { ps_add_word(self.ps, w.as_ptr(), p.as_ptr(), 1) };
        if rv < 0 {
            return Err(AlignError::Internal(format!(
                "cannot add word {word:?} with phones {phones:?}"
            )));
        }
        Ok(())
    }

    fn decode(&mut self, audio: &[i16]) -> Result<(), AlignError> {
        unsafe {
            if ps_start_utt(self.ps) < 0 {
                return Err(AlignError::Internal("ps_start_utt failed".into()));
            }
            if ps_process_raw(self.ps, audio.as_ptr(), audio.len(), 0, 1) < 0 {
                ps_end_utt(self.ps);
                return Err(AlignError::Internal("ps_process_raw failed".into()));
            }
            if ps_end_utt(self.ps) < 0 {
                return Err(AlignError::SearchFailed);
            }
        }
        Ok(())
    }

    /// Force-align `words` (space-separated dictionary words) to `audio` (16 kHz mono i16).
    /// Returns word segments (including optional silences) with their phones as children.
    pub fn align(&mut self, words: &str, audio: &[i16]) -> Result<Vec<RawSegment>, AlignError> {
        let text = cstring(words)?;
        unsafe {
            if ps_set_align_text(self.ps, text.as_ptr()) < 0 {
                return Err(AlignError::Internal(format!("cannot align text {words:?}")));
            }
        }
        self.decode(audio)?;
        unsafe {
            if ps_set_alignment(self.ps, ptr::null_mut()) < 0 {
                return Err(AlignError::SearchFailed);
            }
        }
        self.decode(audio)?;
        let al = unsafe { ps_get_alignment(self.ps) };
        if al.is_null() {
            return Err(AlignError::SearchFailed);
        }
        Ok(unsafe { collect(ps_alignment_words(al)) })
    }
}

unsafe fn collect(mut it: *mut ps_alignment_iter_t) -> Vec<RawSegment> {
    let mut out = Vec::new();
    while !it.is_null() {
        let name_ptr = ps_alignment_iter_name(it);
        let name = if name_ptr.is_null() {
            String::new()
        } else {
            CStr::from_ptr(name_ptr).to_string_lossy().into_owned()
        };
        let (mut start, mut frames) = (0, 0);
        let score = ps_alignment_iter_seg(it, &mut start, &mut frames);
        let children = collect(ps_alignment_iter_children(it));
        out.push(RawSegment {
            name,
            start,
            frames,
            score,
            children,
        });
        it = ps_alignment_iter_next(it);
    }
    out
}

impl Drop for Sphinx {
    fn drop(&mut self) {
        unsafe {
            ps_free(self.ps);
            ps_config_free(self.config);
        }
    }
}
