//! The project store: a folder `NAME.retake/` holding what annotate learned about one source
//! video (`project.json`: source path and content hash, media facts, language, format
//! version; `transcript.json`: the words) and, in later stages, `face/`, `edits.json`,
//! `renderer/` and `cache/` (the source's hash and its decoded audio, [`audio_cache`]).
//!
//! Every file is written atomically (temp file, fsync, rename), so an interrupted save leaves
//! the previous project loadable. Opening refuses a project whose source video changed. Must
//! never write into, or next to, the source video: a project lives where the user puts it.

pub mod audio_cache;
pub mod cuts_cache;
mod error;
mod hash;
mod mapped;
mod store;

pub use error::ProjectError;
pub use hash::{sha256_file, SourceRef};
pub(crate) use store::bounded;
pub use store::{
    project_folder_of, EditsDoc, Project, ProjectMeta, TranscriptDoc, TranscriptOrigin, WordFacts,
    FORMAT_VERSION, OPEN_MARKER,
};
