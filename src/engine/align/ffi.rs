//! Raw declarations of the PocketSphinx 5.1 C API that retake uses (linked statically by
//! build.rs). Only [`super::sphinx`] calls these; nothing else may.
#![allow(unsafe_code, non_camel_case_types)]

use std::os::raw::{c_char, c_double, c_int, c_long, c_void};

#[repr(C)]
pub struct ps_config_t {
    _private: [u8; 0],
}
#[repr(C)]
pub struct ps_decoder_t {
    _private: [u8; 0],
}
#[repr(C)]
pub struct ps_alignment_t {
    _private: [u8; 0],
}
#[repr(C)]
pub struct ps_alignment_iter_t {
    _private: [u8; 0],
}

/// `err_lvl_t` ERR_FATAL.
pub const ERR_FATAL: c_int = 4;

extern "C" {
    pub fn err_set_loglevel(lvl: c_int) -> c_int;

    pub fn ps_config_init(defn: *const c_void) -> *mut ps_config_t;
    pub fn ps_config_free(config: *mut ps_config_t) -> c_int;
    pub fn ps_config_set_str(
        config: *mut ps_config_t,
        name: *const c_char,
        val: *const c_char,
    ) -> *const c_void;
    pub fn ps_config_set_bool(
        config: *mut ps_config_t,
        name: *const c_char,
        val: c_int,
    ) -> *const c_void;
    pub fn ps_config_set_float(
        config: *mut ps_config_t,
        name: *const c_char,
        val: c_double,
    ) -> *const c_void;
    pub fn ps_config_set_int(
        config: *mut ps_config_t,
        name: *const c_char,
        val: c_long,
    ) -> *const c_void;
    pub fn ps_default_search_args(config: *mut ps_config_t);

    pub fn ps_init(config: *mut ps_config_t) -> *mut ps_decoder_t;
    pub fn ps_free(ps: *mut ps_decoder_t) -> c_int;

    pub fn ps_add_word(
        ps: *mut ps_decoder_t,
        word: *const c_char,
        phones: *const c_char,
        update: c_int,
    ) -> c_int;
    pub fn ps_lookup_word(ps: *mut ps_decoder_t, word: *const c_char) -> *mut c_char;

    pub fn ps_start_utt(ps: *mut ps_decoder_t) -> c_int;
    pub fn ps_process_raw(
        ps: *mut ps_decoder_t,
        data: *const i16,
        n_samples: usize,
        no_search: c_int,
        full_utt: c_int,
    ) -> c_int;
    pub fn ps_end_utt(ps: *mut ps_decoder_t) -> c_int;

    pub fn ps_set_align_text(ps: *mut ps_decoder_t, words: *const c_char) -> c_int;
    pub fn ps_set_alignment(ps: *mut ps_decoder_t, al: *mut ps_alignment_t) -> c_int;
    pub fn ps_get_alignment(ps: *mut ps_decoder_t) -> *mut ps_alignment_t;
    pub fn ps_alignment_words(al: *mut ps_alignment_t) -> *mut ps_alignment_iter_t;
    pub fn ps_alignment_iter_name(itor: *mut ps_alignment_iter_t) -> *const c_char;
    pub fn ps_alignment_iter_seg(
        itor: *mut ps_alignment_iter_t,
        start: *mut c_int,
        duration: *mut c_int,
    ) -> c_int;
    pub fn ps_alignment_iter_next(itor: *mut ps_alignment_iter_t) -> *mut ps_alignment_iter_t;
    pub fn ps_alignment_iter_children(itor: *mut ps_alignment_iter_t) -> *mut ps_alignment_iter_t;

    pub fn free(ptr: *mut c_void);
}
