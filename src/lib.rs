//! retake — a text-based editor for talking-head video.
//!
//! Module boundaries (see `DESIGN.md`; `tests/module_boundaries.rs` enforces them):
//! - [`timeline`]: pure data — time and frame math, words, phones. No I/O, no other module of ours.
//! - [`transcript`]: words, normalization, phonetics, diff. Depends only on `timeline`; no I/O.
//! - [`engine`]: everything that computes or touches the outside world (media, project store, jobs).
//!   Never depends on the GUI.

pub mod app;
pub mod engine;
pub mod gpu;
pub mod timeline;
pub mod transcript;
