//! The open document: the project's original (aligned) words and the edit of them — a
//! transaction (original → edited) plus respellings — with the undo history as the edit
//! before and after each step (transactions are a few pieces, not copies of the words). One
//! typing burst is one step; the dirty flag compares the revision with the saved one.
//!
//! The edit is what the planner gets (`Document::edit`): the text is never re-split and
//! diffed to find out what changed. Must not draw UI and must not decode media; saving goes
//! through the project store.

use std::ops::Range;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::engine::project::{EditsDoc, Project, ProjectError};
use crate::timeline::Word;
use crate::transcript::word_edit::{self, Origin, Respell, Respellings};
use crate::transcript::{words_from_text, EditError, Splice, Transaction};

/// One undoable step: the edit before and after it and the respellings it changed.
#[derive(Debug, Clone)]
struct Step {
    before: Transaction,
    after: Transaction,
    respell: Vec<Respell>,
    label: &'static str,
    at: Instant,
    /// The first edited word the step touched (the caret goes there on undo/redo).
    first: usize,
    /// Words a typing burst produced so far (a next keystroke inside joins the step).
    typed: Option<Range<usize>>,
}

/// Typing within this time of the previous keystroke, inside what it typed, joins the step.
const BURST: Duration = Duration::from_millis(1500);

pub struct Document {
    pub project: Project,
    edit: Transaction,
    respelled: Respellings,
    /// `edit` applied to the original, respelled (kept in step with every change; shared, so
    /// a plan job takes it without copying an hour's words).
    words: Arc<Vec<Word>>,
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
        let (saved, recovered) = match project.load_autosave()? {
            Some(a) => (Some(a), true),
            None => (project.load_edits()?, false),
        };
        let original = &project.transcript.words;
        let (edit, respelled) = match saved {
            Some(doc) => edit_of_saved(original, doc),
            None => (Transaction::identity(original.len()), Respellings::new()),
        };
        // `edit_of_saved` only returns an edit of these original words, so this renders; were
        // it ever not to, the document opens unedited rather than with words that disagree
        // with its edit.
        let (edit, respelled, words) = match word_edit::render(original, &edit, &respelled) {
            Ok(words) => (edit, respelled, words),
            Err(_) => (
                Transaction::identity(original.len()),
                Respellings::new(),
                original.clone(),
            ),
        };
        Ok(Self {
            project,
            edit,
            respelled,
            words: Arc::new(words),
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

    /// The words as a shared handle (no copy).
    pub fn shared_words(&self) -> Arc<Vec<Word>> {
        Arc::clone(&self.words)
    }

    pub fn original_words(&self) -> &[Word] {
        &self.project.transcript.words
    }

    /// The edit: original words → `words()` (what the planner plans).
    pub fn edit(&self) -> &Transaction {
        &self.edit
    }

    /// The edited transcript as the engine takes it (plan, export).
    pub fn edited(&self) -> word_edit::EditedTranscript {
        word_edit::EditedTranscript {
            edit: self.edit.clone(),
            words: self.words.to_vec(),
        }
    }

    /// Where each edited word comes from (spoken original word, or new).
    pub fn origins(&self) -> Vec<Origin> {
        word_edit::origins(&self.edit)
    }

    /// Changes with every edit, undo and redo.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    pub fn is_dirty(&self) -> bool {
        self.revision != self.saved_revision
    }

    /// Whether the words differ from the project's original transcript (an export then
    /// contains synthesized frames): the edit is not the identity.
    pub fn is_edited(&self) -> bool {
        word_edit::changes_video(&self.edit)
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The edited transcript as plain text (what `--render --transcript` takes).
    pub fn text(&self) -> String {
        EditsDoc::new(self.words.to_vec()).text
    }

    fn set(&mut self, edit: Transaction) -> Result<(), EditError> {
        self.words = Arc::new(word_edit::render(
            self.original_words(),
            &edit,
            &self.respelled,
        )?);
        self.edit = edit;
        self.revision += 1;
        Ok(())
    }

    fn respell(&mut self, changes: &[Respell], forward: bool) {
        for r in changes {
            let text = if forward { &r.after } else { &r.before };
            match text {
                Some(t) => self.respelled.insert(r.word, t.clone()),
                None => self.respelled.remove(&r.word),
            };
        }
    }

    /// Make `after` (with `respell`) the edit, as one undo step labelled `label`. A typing
    /// step (`typed`: the words it produced) inside the previous one's joins it.
    fn push(
        &mut self,
        after: Transaction,
        respell: Vec<Respell>,
        label: &'static str,
        first: usize,
        typed: Option<(Range<usize>, Range<usize>)>,
    ) -> Result<bool, EditError> {
        if after == self.edit && respell.is_empty() {
            return Ok(false);
        }
        let before = self.edit.clone();
        self.respell(&respell, true);
        self.set(after.clone())?;
        self.redo.clear();
        let joins = |s: &Step, replaced: &Range<usize>| {
            s.label == "Type"
                && s.at.elapsed() < BURST
                && s.typed.as_ref().is_some_and(|t| {
                    t.start <= replaced.start && replaced.start <= t.end && replaced.end <= t.end
                })
        };
        if let Some((replaced, produced)) = &typed {
            if let Some(prev) = self.undo.last_mut().filter(|s| joins(s, replaced)) {
                let t = prev.typed.clone().unwrap_or(0..0);
                let end = t.end - replaced.len() + produced.len();
                prev.typed = Some(t.start.min(produced.start)..end);
                prev.after = after;
                prev.at = Instant::now();
                prev.respell = merge_respell(std::mem::take(&mut prev.respell), respell);
                return Ok(true);
            }
        }
        self.undo.push(Step {
            before,
            after,
            respell,
            label,
            at: Instant::now(),
            first,
            typed: typed.map(|(_, produced)| produced),
        });
        Ok(true)
    }

    /// Apply a text editor's splice (typing, Backspace, paste of text). Returns whether the
    /// edit changed.
    pub fn splice(&mut self, splice: &Splice, label: &'static str) -> Result<bool, EditError> {
        let (after, respell) =
            word_edit::apply_splice(self.original_words(), &self.edit, &self.respelled, splice)?;
        let typed = (label == "Type").then(|| {
            let s = splice.words.start;
            (splice.words.clone(), s..s + splice.tokens.len())
        });
        self.push(after, respell, label, splice.words.start, typed)
    }

    /// Replace edited words `range` by `new` (origins), as one step.
    pub fn replace_origins(
        &mut self,
        range: Range<usize>,
        new: Vec<Origin>,
        label: &'static str,
    ) -> Result<bool, EditError> {
        let mut all = self.origins();
        let n = all.len();
        let range = range.start.min(n)..range.end.min(n);
        let first = range.start;
        all.splice(range, new);
        let after = word_edit::edit_from_origins(self.original_words().len(), &all)?;
        self.push(after, Vec::new(), label, first, None)
    }

    /// Delete words `range` of the edited transcript.
    pub fn delete(&mut self, range: Range<usize>) -> Result<(), EditError> {
        self.replace_origins(range, Vec::new(), "Delete")
            .map(|_| ())
    }

    /// Insert the words of `text` before word `at` (consecutive inserts right after each
    /// other form one undo step, a typing burst). Returns how many words were inserted.
    pub fn insert_text(&mut self, at: usize, text: &str) -> Result<usize, EditError> {
        let new: Vec<String> = words_from_text(text).into_iter().map(|w| w.text).collect();
        let count = new.len();
        let at = at.min(self.words.len());
        let splice = Splice {
            words: at..at,
            tokens: new,
            landing: crate::transcript::Landing::Gap(at + count),
        };
        self.splice(&splice, "Type")?;
        Ok(count)
    }

    /// Move words `range` so that they start before word `to` (an index before the move).
    pub fn move_words(&mut self, range: Range<usize>, to: usize) -> Result<(), EditError> {
        let n = self.words.len();
        if range.is_empty() || range.end > n || (range.start..=range.end).contains(&to) {
            return Ok(());
        }
        let mut all = self.origins();
        let moved: Vec<Origin> = all.drain(range.clone()).collect();
        let at = if to > range.end { to - range.len() } else { to };
        all.splice(at..at, moved);
        let after = word_edit::edit_from_origins(self.original_words().len(), &all)?;
        self.push(after, Vec::new(), "Move", at.min(range.start), None)
            .map(|_| ())
    }

    /// Undo the last step; the first word it touched, or `None` when there was none.
    pub fn undo(&mut self) -> Result<Option<usize>, EditError> {
        let Some(step) = self.undo.pop() else {
            return Ok(None);
        };
        self.respell(&step.respell, false);
        self.set(step.before.clone())?;
        let first = step.first;
        self.redo.push(step);
        Ok(Some(first))
    }

    /// Redo the last undone step; the first word it touched.
    pub fn redo(&mut self) -> Result<Option<usize>, EditError> {
        let Some(step) = self.redo.pop() else {
            return Ok(None);
        };
        self.respell(&step.respell, true);
        self.set(step.after.clone())?;
        let first = step.first;
        self.undo.push(step);
        Ok(Some(first))
    }

    fn edits_doc(&self) -> EditsDoc {
        EditsDoc::with_edit(
            self.words.to_vec(),
            self.edit.clone(),
            self.respelled.clone(),
        )
    }

    /// Save the edits into the project (`edits.json`, atomic).
    pub fn save(&mut self) -> Result<(), ProjectError> {
        self.project.save_edits(&self.edits_doc())?;
        self.saved_revision = self.revision;
        self.recovered = false;
        Ok(())
    }

    /// Write the crash-recovery copy when there are unsaved edits.
    pub fn autosave(&self) -> Result<(), ProjectError> {
        if self.is_dirty() {
            self.project.autosave_edits(&self.edits_doc())?;
        }
        Ok(())
    }
}

/// The edit of a saved `edits.json`: its transaction when it has one that yields its words,
/// else (older files) the diff of its words.
fn edit_of_saved(original: &[Word], doc: EditsDoc) -> (Transaction, Respellings) {
    if let Some(edit) = doc.edit {
        let same = word_edit::render(original, &edit, &doc.respelled).is_ok_and(|w| {
            w.iter()
                .map(|w| &w.text)
                .eq(doc.words.iter().map(|w| &w.text))
        });
        if same {
            return (edit, doc.respelled);
        }
    }
    word_edit::edit_of_words(original, &doc.words)
}

/// Respellings of two joined steps: the first's "before", the last's "after".
fn merge_respell(mut first: Vec<Respell>, next: Vec<Respell>) -> Vec<Respell> {
    for r in next {
        match first.iter_mut().find(|f| f.word == r.word) {
            Some(f) => f.after = r.after,
            None => first.push(r),
        }
    }
    first.retain(|r| r.before != r.after);
    first
}

#[cfg(test)]
#[path = "document_tests.rs"]
mod tests;
