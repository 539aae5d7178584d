//! Reading and writing a project folder.

use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::io;
use std::path::{Path, PathBuf};

use super::hash::{cached_sha256, remember, sha256_with_identity};
use super::{ProjectError, SourceRef};
use crate::engine::align::Alignment;
use crate::engine::atomic;
use crate::engine::media::MediaInfo;
use crate::timeline::Word;

/// The project format this build writes; it reads this and every older version.
/// 2: `transcript.json` of a machine transcript has `language` and `word_facts`.
pub const FORMAT_VERSION: u32 = 2;

const PROJECT_FILE: &str = "project.json";
const TRANSCRIPT_FILE: &str = "transcript.json";
const EDITS_FILE: &str = "edits.json";
const AUTOSAVE_FILE: &str = "cache/autosave.json";
/// The source video's hash as last computed, with its size and modification time then
/// (opening a project re-hashes only when they changed).
const SOURCE_HASH_CACHE: &str = "cache/source-hash.json";
/// A small file in every project folder that file managers open with retake (its own MIME
/// type, `application/x-retake-project`, in the package's shared-mime-info entry), since a
/// folder opens as a folder.
pub const OPEN_MARKER: &str = "open.retake-project";

/// The project folder `path` names: the folder around it when it is a project's
/// [`OPEN_MARKER`] (or any `*.retake-project` file), else `path` itself.
pub fn project_folder_of(path: &Path) -> &Path {
    let is_marker = path.extension().is_some_and(|e| e == "retake-project") && !path.is_dir();
    match path.parent() {
        Some(parent) if is_marker && !parent.as_os_str().is_empty() => parent,
        Some(_) if is_marker => Path::new("."),
        _ => path,
    }
}

/// `project.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProjectMeta {
    pub format_version: u32,
    /// Version of retake that wrote the project.
    pub written_by: String,
    pub source: SourceRef,
    pub media: MediaInfo,
    /// BCP-47-like language code of the speech (e.g. "en", "de").
    pub language: String,
}

/// Where the transcript's words came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TranscriptOrigin {
    /// Given by the user (`--transcript FILE`).
    User { file: PathBuf },
    /// No transcript was given; the words are Whisper's recognition (PocketSphinx's before
    /// format 2), a draft for the user to check.
    Draft,
    /// No transcript and no recognizable speech; the word list is empty.
    None,
}

/// `transcript.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TranscriptDoc {
    pub format_version: u32,
    pub origin: TranscriptOrigin,
    /// The transcript as the user wrote it.
    pub text: String,
    /// The words, timed and with phones once aligned.
    pub words: Vec<Word>,
    /// The forced alignment (per-word confidence, chosen pronunciation, every phone and
    /// silence as `sp`), when one was made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<Alignment>,
    /// Language of a machine transcript as the recognizer detected it (format 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub language: Option<String>,
    /// What the recognizer knows of each word of a machine transcript, in the order of
    /// `words` (format 2; empty for a user's transcript).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub word_facts: Vec<WordFacts>,
}

/// Confidence and kind of one word of a machine transcript.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WordFacts {
    /// In [0, 1]: the lower of Whisper's probability and the aligner's fit.
    pub confidence: f32,
    /// A hesitation ("um", "uh") heard in a pause or written by the recognizer.
    #[serde(default)]
    pub filler: bool,
}

/// `edits.json` (and the autosave copy in `cache/`): the edited transcript. Words copied from
/// the original keep their times; new words have none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EditsDoc {
    pub format_version: u32,
    pub text: String,
    pub words: Vec<Word>,
    /// The edit itself (original → `words`), when the editor wrote the file: reopening then
    /// needs no diff. Older files have none (their edit is the diff of the words).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edit: Option<crate::transcript::Transaction>,
    /// Spoken words shown with another case or punctuation: original index → text.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub respelled: std::collections::BTreeMap<usize, String>,
}

impl EditsDoc {
    pub fn new(words: Vec<Word>) -> Self {
        let text = words
            .iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" ");
        Self {
            format_version: FORMAT_VERSION,
            text,
            words,
            edit: None,
            respelled: Default::default(),
        }
    }

    /// The edited words with the edit that made them.
    pub fn with_edit(
        words: Vec<Word>,
        edit: crate::transcript::Transaction,
        respelled: std::collections::BTreeMap<usize, String>,
    ) -> Self {
        Self {
            edit: Some(edit),
            respelled,
            ..Self::new(words)
        }
    }
}

/// An open project: its folder and its documents.
#[derive(Debug, Clone, PartialEq)]
pub struct Project {
    dir: PathBuf,
    pub meta: ProjectMeta,
    pub transcript: TranscriptDoc,
}

impl Project {
    /// Create a new project folder `dir` (must end in `.retake`) for `source`. With `replace`,
    /// an existing project at `dir` is overwritten file by file (atomically).
    pub fn create(
        dir: &Path,
        source: &Path,
        media: MediaInfo,
        transcript: TranscriptDoc,
        language: &str,
        replace: bool,
    ) -> Result<Self, ProjectError> {
        if dir.extension().and_then(|e| e.to_str()) != Some("retake") {
            return Err(ProjectError::BadName {
                dir: dir.to_path_buf(),
            });
        }
        let source_abs = std::fs::canonicalize(source).map_err(|e| ProjectError::io(source, e))?;
        let existed = dir.exists();
        if existed {
            let is_project = dir.join(PROJECT_FILE).is_file();
            let is_empty = std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none());
            if !(is_empty || replace && is_project) {
                return Err(ProjectError::Exists {
                    dir: dir.to_path_buf(),
                });
            }
        }
        if let Ok(dir_abs) = std::fs::canonicalize(dir.parent().unwrap_or(Path::new("."))) {
            if dir_abs.join(dir.file_name().unwrap_or_default()) == source_abs {
                return Err(ProjectError::OverlapsSource {
                    dir: dir.to_path_buf(),
                });
            }
        }
        let (sha256, identity) =
            sha256_with_identity(&source_abs).map_err(|e| ProjectError::io(&source_abs, e))?;
        let size_bytes = std::fs::metadata(&source_abs)
            .map_err(|e| ProjectError::io(&source_abs, e))?
            .len();
        std::fs::create_dir_all(dir).map_err(|e| ProjectError::io(dir, e))?;
        let project = Self {
            dir: dir.to_path_buf(),
            meta: ProjectMeta {
                format_version: FORMAT_VERSION,
                written_by: format!("retake {}", env!("CARGO_PKG_VERSION")),
                source: SourceRef {
                    path: source_abs,
                    sha256,
                    size_bytes,
                },
                media,
                language: language.to_owned(),
            },
            transcript,
        };
        if let Err(e) = project.save() {
            if !existed {
                let _ = std::fs::remove_dir_all(dir);
            }
            return Err(e);
        }
        // The new project's first open need not hash the source again.
        let src = &project.meta.source;
        let cache = dir.join(SOURCE_HASH_CACHE);
        let _ = remember(&src.path, identity, &src.sha256, &cache);
        Ok(project)
    }

    /// The same project after its folder was renamed to `dir` (by whoever built it
    /// elsewhere and moved it into place).
    pub(crate) fn moved_to(mut self, dir: &Path) -> Self {
        self.dir = dir.to_path_buf();
        self
    }

    /// Open the project at `dir`, checking its format and that the source video is unchanged.
    pub fn open(dir: &Path) -> Result<Self, ProjectError> {
        let meta_path = dir.join(PROJECT_FILE);
        if !meta_path.is_file() {
            return Err(ProjectError::NotAProject {
                dir: dir.to_path_buf(),
            });
        }
        let meta: ProjectMeta = read_versioned(&meta_path)?;
        let (sha, path) = (&meta.source.sha256, &meta.source.path);
        let bad = if sha.len() != 64 || !sha.bytes().all(|b| b.is_ascii_hexdigit()) {
            Some("source.sha256 is not a SHA-256 hash (64 hex digits)")
        } else if !path.is_absolute() || path.as_os_str().len() > 4096 {
            Some("source.path is not an absolute path of at most 4096 bytes")
        } else {
            None
        };
        if let Some(detail) = bad {
            return Err(ProjectError::Corrupt {
                file: meta_path,
                detail: detail.into(),
            });
        }
        let transcript_path = dir.join(TRANSCRIPT_FILE);
        let transcript: TranscriptDoc = read_versioned(&transcript_path)?;
        let m = &meta.media;
        let longest = m
            .duration_s
            .max(m.video_duration_s)
            .max(m.audio.as_ref().map_or(0.0, |a| a.duration_s));
        crate::timeline::word::check_times(&transcript.words, longest + 0.05).map_err(
            |detail| ProjectError::Corrupt {
                file: transcript_path.clone(),
                detail,
            },
        )?;
        let facts = &transcript.word_facts;
        let bad_fact = facts
            .iter()
            .position(|f| !(0.0..=1.0).contains(&f.confidence));
        if (!facts.is_empty() && facts.len() != transcript.words.len()) || bad_fact.is_some() {
            return Err(ProjectError::Corrupt {
                file: transcript_path,
                detail: match bad_fact {
                    Some(i) => format!("word_facts[{i}] has a confidence outside 0..1"),
                    None => format!(
                        "word_facts has {} entries for {} words",
                        facts.len(),
                        transcript.words.len()
                    ),
                },
            });
        }
        let project = Self {
            dir: dir.to_path_buf(),
            meta,
            transcript,
        };
        project.verify_source()?;
        Ok(project)
    }

    /// Write every document of the project atomically.
    pub fn save(&self) -> Result<(), ProjectError> {
        self.save_with(|_| Ok(()))
    }

    /// [`Project::save`] with a hook run before each file's rename (tests simulate crashes).
    pub fn save_with(
        &self,
        mut before_rename: impl FnMut(&Path) -> io::Result<()>,
    ) -> Result<(), ProjectError> {
        write_json(
            &self.dir.join(TRANSCRIPT_FILE),
            &self.transcript,
            &mut before_rename,
        )?;
        let marker = self.dir.join(OPEN_MARKER);
        if !marker.exists() {
            let text =
                "This file opens the retake project around it (the folder is the project).\n";
            atomic::write_atomic(&marker, text.as_bytes())
                .map_err(|e| ProjectError::io(&marker, e))?;
        }
        // project.json last: a folder with it is a complete project.
        write_json(&self.dir.join(PROJECT_FILE), &self.meta, &mut before_rename)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Save the edited transcript (`edits.json`) atomically and drop the autosave.
    pub fn save_edits(&self, edits: &EditsDoc) -> Result<(), ProjectError> {
        write_json(&self.dir.join(EDITS_FILE), edits, &mut |_| Ok(()))?;
        self.discard_autosave()
    }

    /// Remove the crash-recovery copy (the user discarded the unsaved edits).
    pub fn discard_autosave(&self) -> Result<(), ProjectError> {
        let autosave = self.dir.join(AUTOSAVE_FILE);
        if autosave.exists() {
            std::fs::remove_file(&autosave).map_err(|e| ProjectError::io(&autosave, e))?;
        }
        Ok(())
    }

    /// Write the crash-recovery copy of unsaved edits (`cache/autosave.json`).
    pub fn autosave_edits(&self, edits: &EditsDoc) -> Result<(), ProjectError> {
        let cache = self.dir.join("cache");
        std::fs::create_dir_all(&cache).map_err(|e| ProjectError::io(&cache, e))?;
        write_json(&self.dir.join(AUTOSAVE_FILE), edits, &mut |_| Ok(()))
    }

    /// The saved edits, if any.
    pub fn load_edits(&self) -> Result<Option<EditsDoc>, ProjectError> {
        self.load_optional(EDITS_FILE)
    }

    /// Unsaved edits left by a session that did not close cleanly, if any.
    pub fn load_autosave(&self) -> Result<Option<EditsDoc>, ProjectError> {
        self.load_optional(AUTOSAVE_FILE)
    }

    fn load_optional(&self, name: &str) -> Result<Option<EditsDoc>, ProjectError> {
        let path = self.dir.join(name);
        if !path.is_file() {
            return Ok(None);
        }
        read_versioned(&path).map(Some)
    }

    pub fn source_path(&self) -> &Path {
        &self.meta.source.path
    }

    fn verify_source(&self) -> Result<(), ProjectError> {
        let src = &self.meta.source;
        if !src.path.is_file() {
            return Err(ProjectError::SourceMissing {
                dir: self.dir.clone(),
                source_path: src.path.clone(),
            });
        }
        let size = std::fs::metadata(&src.path)
            .map_err(|e| ProjectError::io(&src.path, e))?
            .len();
        let found = if size == src.size_bytes {
            cached_sha256(&src.path, &self.dir.join(SOURCE_HASH_CACHE))
                .map_err(|e| ProjectError::io(&src.path, e))?
        } else {
            format!("a file of {size} bytes instead of {}", src.size_bytes)
        };
        if found != src.sha256 {
            return Err(ProjectError::SourceChanged {
                dir: self.dir.clone(),
                source_path: src.path.clone(),
                expected: src.sha256.clone(),
                found,
            });
        }
        Ok(())
    }
}

fn write_json<T: Serialize>(
    path: &Path,
    value: &T,
    before_rename: &mut impl FnMut(&Path) -> io::Result<()>,
) -> Result<(), ProjectError> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|e| ProjectError::Corrupt {
        file: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    bytes.push(b'\n');
    atomic::write_atomic_with(path, &bytes, |tmp| before_rename(tmp))
        .map_err(|e| ProjectError::io(path, e))
}

#[derive(Deserialize)]
struct VersionProbe {
    format_version: u32,
}

/// At most this many characters of a parser's message go into an error: serde quotes the
/// offending value, which in a damaged file can be megabytes long.
const DETAIL_CHARS: usize = 240;

/// `detail` cut to [`DETAIL_CHARS`] characters (for an error's message).
pub(crate) fn bounded(detail: &str) -> String {
    match detail.char_indices().nth(DETAIL_CHARS) {
        Some((at, _)) => format!("{}…", &detail[..at]),
        None => detail.to_string(),
    }
}

fn read_versioned<T: DeserializeOwned>(path: &Path) -> Result<T, ProjectError> {
    let bytes = std::fs::read(path).map_err(|e| ProjectError::io(path, e))?;
    let corrupt = |e: serde_json::Error| ProjectError::Corrupt {
        file: path.to_path_buf(),
        detail: bounded(&e.to_string()),
    };
    let probe: VersionProbe = serde_json::from_slice(&bytes).map_err(corrupt)?;
    if probe.format_version == 0 {
        return Err(ProjectError::Corrupt {
            file: path.to_path_buf(),
            detail: format!(
                "format_version 0 is no retake format (expected 1 to {FORMAT_VERSION})"
            ),
        });
    }
    if probe.format_version > FORMAT_VERSION {
        return Err(ProjectError::NewerFormat {
            file: path.to_path_buf(),
            found: probe.format_version,
            supported: FORMAT_VERSION,
        });
    }
    serde_json::from_slice(&bytes).map_err(corrupt)
}
