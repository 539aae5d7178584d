//! The open document: the project's original (aligned) words, the edited words, and the
//! undo history as invertible transactions (not snapshots). One typing burst is one step;
//! the dirty flag compares the revision with the saved one.
//!
//! Must not draw UI and must not decode media; saving goes through the project store.

use std::time::{Duration, Instant};

use crate::engine::project::{EditsDoc, Project, ProjectError};
use crate::timeline::Word;
use crate::transcript::{words_from_text, EditError, Piece, Transaction};

/// One undoable step: the transaction that made it and the one that takes it back.
#[derive(Debug, Clone)]
struct Step {
    forward: Transaction,
    backward: Transaction,
    label: &'static str,
    at: Instant,
    /// Where a typing burst's next word would go (for merging keystrokes into one step).
    typing_end: Option<usize>,
}

/// Typing within this time of the previous insert, right after it, joins the same step.
const BURST: Duration = Duration::from_millis(1500);

pub struct Document {
    pub project: Project,
    words: Vec<Word>,
    undo: Vec<Step>,
    redo: Vec<Step>,
    revision: u64,
    saved_revision: u64,
    /// Whether the edits came from a crash-recovery autosave.
    pub recovered: bool,
}

impl Document {
    /// Open `project` with its saved edits, or with unsaved edits recovered from the
    /// autosave when one exists.
    pub fn open(project: Project) -> Result<Self, ProjectError> {
        let (words, recovered) = match project.load_autosave()? {
            Some(a) => (a.words, true),
            None => match project.load_edits()? {
                Some(e) => (e.words, false),
                None => (project.transcript.words.clone(), false),
            },
        };
        Ok(Self {
            project,
            words,
            undo: Vec::new(),
            redo: Vec::new(),
            revision: u64::from(recovered),
            saved_revision: 0,
            recovered,
        })
    }

    pub fn words(&self) -> &[Word] {
        &self.words
    }

    pub fn original_words(&self) -> &[Word] {
        &self.project.transcript.words
    }

    /// Changes with every edit, undo and redo.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    pub fn is_dirty(&self) -> bool {
        self.revision != self.saved_revision
    }

    /// Whether the words differ from the project's original transcript (an export then
    /// contains synthesized frames).
    pub fn is_edited(&self) -> bool {
        !crate::transcript::diff(self.original_words(), &self.words).is_identity()
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The edited transcript as plain text (what `--render --transcript` takes).
    pub fn text(&self) -> String {
        EditsDoc::new(self.words.clone()).text
    }

    fn apply(
        &mut self,
        forward: Transaction,
        label: &'static str,
        typing_end: Option<usize>,
    ) -> Result<(), EditError> {
        if forward.is_identity() {
            return Ok(());
        }
        let backward = forward.invert(&self.words)?;
        let next = forward.apply(&self.words)?;
        let merge = typing_end.is_some()
            && self.undo.last().is_some_and(|s| {
                s.label == "Type"
                    && s.at.elapsed() < BURST
                    && s.typing_end == Some(insert_at(&forward))
            });
        if merge {
            if let Some(prev) = self.undo.pop() {
                let before = prev.backward.apply(&self.words)?;
                let forward = prev.forward.compose(&forward)?;
                let backward = forward.invert(&before)?;
                self.undo.push(Step {
                    forward,
                    backward,
                    label,
                    at: Instant::now(),
                    typing_end,
                });
            }
        } else {
            self.undo.push(Step {
                forward,
                backward,
                label,
                at: Instant::now(),
                typing_end,
            });
        }
        self.words = next;
        self.redo.clear();
        self.revision += 1;
        Ok(())
    }

    /// Delete words `range` of the edited transcript.
    pub fn delete(&mut self, range: std::ops::Range<usize>) -> Result<(), EditError> {
        let n = self.words.len();
        let range = range.start.min(n)..range.end.min(n);
        let tx = Transaction::from_pieces(
            n,
            vec![
                Piece::Source {
                    start: 0,
                    end: range.start,
                },
                Piece::Source {
                    start: range.end,
                    end: n,
                },
            ],
        )?;
        self.apply(tx, "Delete", None)
    }

    /// Insert the words of `text` before word `at`. Consecutive inserts right after each other
    /// form one undo step (a typing burst).
    pub fn insert_text(&mut self, at: usize, text: &str) -> Result<usize, EditError> {
        let new = words_from_text(text);
        let count = new.len();
        if count == 0 {
            return Ok(0);
        }
        let n = self.words.len();
        let at = at.min(n);
        let tx = Transaction::from_pieces(
            n,
            vec![
                Piece::Source { start: 0, end: at },
                Piece::New { words: new },
                Piece::Source { start: at, end: n },
            ],
        )?;
        self.apply(tx, "Type", Some(at + count))?;
        Ok(count)
    }

    /// Move words `range` so that they start before word `to` (an index before the move).
    pub fn move_words(
        &mut self,
        range: std::ops::Range<usize>,
        to: usize,
    ) -> Result<(), EditError> {
        let n = self.words.len();
        if range.is_empty() || range.end > n || (range.start..=range.end).contains(&to) {
            return Ok(());
        }
        let moved = Piece::Source {
            start: range.start,
            end: range.end,
        };
        let pieces = if to < range.start {
            vec![
                Piece::Source { start: 0, end: to },
                moved,
                Piece::Source {
                    start: to,
                    end: range.start,
                },
                Piece::Source {
                    start: range.end,
                    end: n,
                },
            ]
        } else {
            vec![
                Piece::Source {
                    start: 0,
                    end: range.start,
                },
                Piece::Source {
                    start: range.end,
                    end: to.min(n),
                },
                moved,
                Piece::Source {
                    start: to.min(n),
                    end: n,
                },
            ]
        };
        self.apply(Transaction::from_pieces(n, pieces)?, "Move", None)
    }

    pub fn undo(&mut self) -> Result<bool, EditError> {
        let Some(step) = self.undo.pop() else {
            return Ok(false);
        };
        self.words = step.backward.apply(&self.words)?;
        self.redo.push(step);
        self.revision += 1;
        Ok(true)
    }

    pub fn redo(&mut self) -> Result<bool, EditError> {
        let Some(step) = self.redo.pop() else {
            return Ok(false);
        };
        self.words = step.forward.apply(&self.words)?;
        self.undo.push(step);
        self.revision += 1;
        Ok(true)
    }

    /// Save the edits into the project (`edits.json`, atomic).
    pub fn save(&mut self) -> Result<(), ProjectError> {
        self.project
            .save_edits(&EditsDoc::new(self.words.clone()))?;
        self.saved_revision = self.revision;
        self.recovered = false;
        Ok(())
    }

    /// Write the crash-recovery copy when there are unsaved edits.
    pub fn autosave(&self) -> Result<(), ProjectError> {
        if self.is_dirty() {
            self.project
                .autosave_edits(&EditsDoc::new(self.words.clone()))?;
        }
        Ok(())
    }
}

fn insert_at(tx: &Transaction) -> usize {
    match tx.pieces().first() {
        Some(Piece::Source { start: 0, end }) => *end,
        _ => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::project::{TranscriptDoc, TranscriptOrigin, FORMAT_VERSION};
    use proptest::prelude::*;

    fn doc(text: &str) -> (tempfile::TempDir, Document) {
        let dir = tempfile::tempdir().unwrap();
        let source = dir.path().join("src.bin");
        std::fs::write(&source, b"not really a video, only hashed").unwrap();
        let media = crate::engine::media::MediaInfo {
            frames: 10,
            fps: 25.0,
            fps_rational: crate::timeline::Rational::new(25, 1).unwrap(),
            width: 2,
            height: 2,
            duration_s: 0.4,
            video_duration_s: 0.4,
            video_codec: "test".into(),
            pixel_format: "yuv420p".into(),
            container: "test".into(),
            audio: None,
        };
        let transcript = TranscriptDoc {
            format_version: FORMAT_VERSION,
            origin: TranscriptOrigin::None,
            text: text.into(),
            words: words_from_text(text),
            alignment: None,
            language: None,
            word_facts: Vec::new(),
        };
        let project = Project::create(
            &dir.path().join("p.retake"),
            &source,
            media,
            transcript,
            "en",
            false,
        )
        .unwrap();
        (dir, Document::open(project).unwrap())
    }

    fn texts(d: &Document) -> Vec<&str> {
        d.words().iter().map(|w| w.text.as_str()).collect()
    }

    #[test]
    fn delete_undo_redo() {
        let (_dir, mut d) = doc("hello wonderful big world");
        d.delete(1..3).unwrap();
        assert_eq!(texts(&d), ["hello", "world"]);
        assert!(d.is_dirty());
        d.undo().unwrap();
        assert_eq!(texts(&d), ["hello", "wonderful", "big", "world"]);
        d.redo().unwrap();
        assert_eq!(texts(&d), ["hello", "world"]);
    }

    #[test]
    fn typing_burst_is_one_step() {
        let (_dir, mut d) = doc("hello world");
        d.insert_text(1, "big").unwrap();
        d.insert_text(2, "blue").unwrap();
        assert_eq!(texts(&d), ["hello", "big", "blue", "world"]);
        d.undo().unwrap();
        assert_eq!(texts(&d), ["hello", "world"]);
        assert!(!d.can_undo());
    }

    #[test]
    fn move_and_save_and_recover() {
        let (_dir, mut d) = doc("one two three four");
        d.move_words(2..4, 0).unwrap();
        assert_eq!(texts(&d), ["three", "four", "one", "two"]);
        d.autosave().unwrap();
        let recovered = Document::open(Project::open(d.project.dir()).unwrap()).unwrap();
        assert!(recovered.recovered);
        assert_eq!(texts(&recovered), ["three", "four", "one", "two"]);
        d.save().unwrap();
        assert!(!d.is_dirty());
        let reopened = Document::open(Project::open(d.project.dir()).unwrap()).unwrap();
        assert!(!reopened.recovered);
        assert_eq!(texts(&reopened), ["three", "four", "one", "two"]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn undo_all_restores_original(ops in proptest::collection::vec((0u8..3, 0usize..8, 0usize..8), 1..12)) {
            let (_dir, mut d) = doc("a b c d e f g h");
            let original: Vec<String> = texts(&d).iter().map(|s| s.to_string()).collect();
            for (kind, x, y) in ops {
                let n = d.words().len();
                let (lo, hi) = (x.min(y).min(n), x.max(y).min(n));
                match kind {
                    0 => d.delete(lo..hi).unwrap(),
                    1 => { d.insert_text(lo, "zz").unwrap(); }
                    _ => d.move_words(lo..hi, (hi + 1).min(n)).unwrap(),
                }
            }
            while d.undo().unwrap() {}
            let now: Vec<String> = texts(&d).iter().map(|s| s.to_string()).collect();
            prop_assert_eq!(now, original);
        }
    }
}
