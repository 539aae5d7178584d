//! Everything that computes or touches the outside world: media I/O, the project store,
//! background jobs and the headless render path shared by the GUI and `retake --render`.
//!
//! Must not depend on the GUI (egui/eframe): the app reaches the engine only through this
//! module's public API, and the engine reports progress through callbacks, never widgets.

pub mod align;
pub mod annotate;
pub mod asr;
pub mod atomic;
pub mod blend;
pub mod compose;
pub mod data_dir;
pub mod espeak_lib;
pub mod eval;
pub mod export;
pub mod face;
pub mod job;
pub mod media;
pub mod neural;
pub mod nle;
pub mod onnx_runtime;
pub mod output_guard;
pub mod phonetics;
pub mod project;
pub mod render;
pub mod search;
pub mod signing;
pub mod train;
pub mod transcribe;
pub mod voice;
/// The watermark: its own crate (`crates/watermark/`, optimized in test builds too), with its
/// source in `src/engine/watermark/`.
pub use retake_watermark as watermark;
