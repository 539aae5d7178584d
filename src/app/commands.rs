//! Every user action as a named command with a label, a doc line, its menu and its default
//! shortcuts — one for when the caret is in the transcript (where plain keys type, so
//! playback moves to chords: Ctrl+Space, Alt+J/K/L, Alt+←/→) and one for elsewhere. Menus,
//! the command palette and the shortcut help are generated from [`Command::ALL`].
//!
//! Must not perform the actions (the app does); this is the single list of what exists.

use egui::{Key, KeyboardShortcut, Modifiers};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    Open,
    Save,
    Export,
    Verify,
    TrainRenderer,
    Undo,
    Redo,
    DeleteSelection,
    CutSelection,
    PasteMove,
    RemoveAllFillers,
    PlayPause,
    ShuttleBack,
    ShuttleStop,
    ShuttleForward,
    FrameBack,
    FrameForward,
    GoToStart,
    GoToEnd,
    SelectPrevWord,
    SelectNextWord,
    ZoomIn,
    ZoomOut,
    ShowDeletions,
    Palette,
}

impl Command {
    pub const ALL: [Command; 25] = [
        Command::Open,
        Command::Save,
        Command::Export,
        Command::Verify,
        Command::TrainRenderer,
        Command::Undo,
        Command::Redo,
        Command::DeleteSelection,
        Command::CutSelection,
        Command::PasteMove,
        Command::RemoveAllFillers,
        Command::PlayPause,
        Command::ShuttleBack,
        Command::ShuttleStop,
        Command::ShuttleForward,
        Command::FrameBack,
        Command::FrameForward,
        Command::GoToStart,
        Command::GoToEnd,
        Command::SelectPrevWord,
        Command::SelectNextWord,
        Command::ZoomIn,
        Command::ZoomOut,
        Command::ShowDeletions,
        Command::Palette,
    ];

    pub fn label(self) -> &'static str {
        match self {
            Command::Open => "Open…",
            Command::Save => "Save",
            Command::Export => "Export video…",
            Command::Verify => "Verify a video…",
            Command::TrainRenderer => "Train neural renderer",
            Command::Undo => "Undo",
            Command::Redo => "Redo",
            Command::DeleteSelection => "Delete selected words",
            Command::CutSelection => "Cut words (to move)",
            Command::PasteMove => "Paste (move cut words here)",
            Command::RemoveAllFillers => "Remove all fillers",
            Command::PlayPause => "Play / pause",
            Command::ShuttleBack => "Shuttle backward",
            Command::ShuttleStop => "Shuttle stop",
            Command::ShuttleForward => "Shuttle forward",
            Command::FrameBack => "Previous frame",
            Command::FrameForward => "Next frame",
            Command::GoToStart => "Go to start",
            Command::GoToEnd => "Go to end",
            Command::SelectPrevWord => "Extend selection left",
            Command::SelectNextWord => "Extend selection right",
            Command::ZoomIn => "Zoom tracks in",
            Command::ZoomOut => "Zoom tracks out",
            Command::ShowDeletions => "Show deletions",
            Command::Palette => "Command palette",
        }
    }

    pub fn doc(self) -> &'static str {
        match self {
            Command::Open => "Open a project folder (.retake) or a video to annotate",
            Command::Save => "Save the edited transcript into the project",
            Command::Export => "Render the edit to an MP4 (watermarked; asks for consent)",
            Command::Verify => {
                "Check any video for retake's mark and signed C2PA manifest: which ranges are synthesized"
            }
            Command::TrainRenderer => {
                "Train this project's neural renderer (cpu-small preset, 15 minutes, in the background)"
            }
            Command::Undo => "Undo the last edit (one typing burst is one step)",
            Command::Redo => "Redo the last undone edit",
            Command::DeleteSelection => "Remove the selected words; the video follows",
            Command::CutSelection => "Cut the selected words to move them elsewhere",
            Command::PasteMove => "Move the cut words before the selected word",
            Command::RemoveAllFillers => "Delete every suggested filler word and repetition",
            Command::PlayPause => "Start or stop playback",
            Command::ShuttleBack => "Play backward (J)",
            Command::ShuttleStop => "Stop shuttling (K)",
            Command::ShuttleForward => "Play forward, faster on repeat (L)",
            Command::FrameBack => "Step one frame back",
            Command::FrameForward => "Step one frame forward",
            Command::GoToStart => "Move the playhead to the start",
            Command::GoToEnd => "Move the playhead to the end",
            Command::SelectPrevWord => "Extend the word selection to the left",
            Command::SelectNextWord => "Extend the word selection to the right",
            Command::ZoomIn => "Show less time in the tracks",
            Command::ZoomOut => "Show more time in the tracks",
            Command::ShowDeletions => {
                "Show deleted words struck through in the transcript, or hide them"
            }
            Command::Palette => "List every command and its shortcut",
        }
    }

    /// The menu the command is listed in.
    pub fn menu(self) -> &'static str {
        use Command::*;
        match self {
            Open | Save | Export | Verify | TrainRenderer => "File",
            Undo | Redo | DeleteSelection | CutSelection | PasteMove | RemoveAllFillers
            | SelectPrevWord | SelectNextWord => "Edit",
            PlayPause | ShuttleBack | ShuttleStop | ShuttleForward | FrameBack | FrameForward
            | GoToStart | GoToEnd => "Play",
            ZoomIn | ZoomOut | ShowDeletions | Palette => "View",
        }
    }

    /// The menus in order.
    pub const MENUS: [&'static str; 4] = ["File", "Edit", "Play", "View"];

    /// The default shortcut while the caret is in the transcript: commands with a modifier
    /// keep theirs; playback moves to chords; what the text editor does itself (arrows,
    /// Delete, cut and paste, Home/End) has none.
    pub fn text_shortcut(self) -> Option<KeyboardShortcut> {
        let alt = |k| Some(KeyboardShortcut::new(Modifiers::ALT, k));
        match self {
            Command::PlayPause => Some(KeyboardShortcut::new(Modifiers::COMMAND, Key::Space)),
            Command::ShuttleBack => alt(Key::J),
            Command::ShuttleStop => alt(Key::K),
            Command::ShuttleForward => alt(Key::L),
            Command::FrameBack => alt(Key::ArrowLeft),
            Command::FrameForward => alt(Key::ArrowRight),
            Command::GoToStart
            | Command::GoToEnd
            | Command::DeleteSelection
            | Command::CutSelection
            | Command::PasteMove
            | Command::SelectPrevWord
            | Command::SelectNextWord => None,
            other => other.shortcut(),
        }
    }

    pub fn shortcut(self) -> Option<KeyboardShortcut> {
        let plain = |k| Some(KeyboardShortcut::new(Modifiers::NONE, k));
        let cmd = |k| Some(KeyboardShortcut::new(Modifiers::COMMAND, k));
        let cmd_shift = |k| {
            Some(KeyboardShortcut::new(
                Modifiers::COMMAND | Modifiers::SHIFT,
                k,
            ))
        };
        let shift = |k| Some(KeyboardShortcut::new(Modifiers::SHIFT, k));
        match self {
            Command::Open => cmd(Key::O),
            Command::Save => cmd(Key::S),
            Command::Export => cmd(Key::E),
            Command::Undo => cmd(Key::Z),
            Command::Redo => cmd_shift(Key::Z),
            Command::DeleteSelection => plain(Key::Delete),
            Command::CutSelection => cmd(Key::X),
            Command::PasteMove => cmd(Key::V),
            Command::RemoveAllFillers => None,
            Command::TrainRenderer => None,
            Command::Verify => None,
            Command::PlayPause => plain(Key::Space),
            Command::ShuttleBack => plain(Key::J),
            Command::ShuttleStop => plain(Key::K),
            Command::ShuttleForward => plain(Key::L),
            Command::FrameBack => plain(Key::ArrowLeft),
            Command::FrameForward => plain(Key::ArrowRight),
            Command::GoToStart => plain(Key::Home),
            Command::GoToEnd => plain(Key::End),
            Command::SelectPrevWord => shift(Key::ArrowLeft),
            Command::SelectNextWord => shift(Key::ArrowRight),
            Command::ZoomIn => cmd(Key::Plus),
            Command::ZoomOut => cmd(Key::Minus),
            Command::ShowDeletions => cmd_shift(Key::D),
            Command::Palette => cmd_shift(Key::P),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shortcuts_are_unique_and_every_command_is_listed() {
        let mut seen = std::collections::HashSet::new();
        for c in Command::ALL {
            assert!(!c.label().is_empty() && !c.doc().is_empty());
            if let Some(s) = c.shortcut() {
                assert!(seen.insert(format!("{:?}", s)), "{c:?} shares a shortcut");
            }
        }
        assert_eq!(
            Command::ALL.len(),
            seen.len() + 3,
            "only RemoveAllFillers, TrainRenderer and Verify have no default"
        );
        let mut in_text = std::collections::HashSet::new();
        for c in Command::ALL {
            assert!(Command::MENUS.contains(&c.menu()));
            if let Some(s) = c.text_shortcut() {
                assert!(!s.modifiers.is_none(), "{c:?}: a plain key would type");
                assert!(
                    in_text.insert(format!("{s:?}")),
                    "{c:?} shares a text shortcut"
                );
            }
        }
    }
}
