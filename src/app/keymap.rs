//! Key bindings: each command's default shortcut (`Command::shortcut`), overridden by the
//! user's `$XDG_CONFIG_HOME/retake/keys.json` (else `~/.config/retake/keys.json`), e.g.
//!
//! ```json
//! { "export": "Ctrl+Shift+E", "play_pause": "K", "zoom_in": null }
//! ```
//!
//! Names are the commands' snake_case ids (the palette shows them); `null` unbinds. While
//! the caret is in the transcript the `text.` bindings apply instead (`"text.play_pause":
//! "Ctrl+Space"`); they need a modifier, as plain keys type there. A bad entry is reported
//! and skipped — the rest of the file still applies.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use egui::{Key, KeyboardShortcut, Modifiers};

use super::Command;

/// The command's id in the config file: its name in snake_case (`PlayPause` → `play_pause`).
pub fn command_id(c: Command) -> String {
    let mut out = String::new();
    for (i, ch) in format!("{c:?}").chars().enumerate() {
        if ch.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(ch.to_ascii_lowercase());
    }
    out
}

/// `Ctrl+Shift+P`, `Space`, `ArrowLeft`, `Alt+J` … (egui key names; `Cmd` = `Ctrl`).
pub fn parse_shortcut(s: &str) -> Result<KeyboardShortcut, String> {
    let parts: Vec<&str> = s.split('+').map(str::trim).collect();
    let (key, mods) = parts
        .split_last()
        .ok_or_else(|| format!("`{s}`: empty shortcut"))?;
    let mut m = Modifiers::NONE;
    for p in mods {
        match p.to_ascii_lowercase().as_str() {
            "ctrl" | "cmd" | "command" => m |= Modifiers::COMMAND,
            "shift" => m |= Modifiers::SHIFT,
            "alt" => m |= Modifiers::ALT,
            other => {
                return Err(format!(
                    "`{s}`: unknown modifier `{other}` (Ctrl, Shift, Alt)"
                ))
            }
        }
    }
    let key = Key::from_name(key)
        .or_else(|| {
            Key::ALL
                .iter()
                .copied()
                .find(|k| k.name().eq_ignore_ascii_case(key))
        })
        .ok_or_else(|| format!("`{s}`: unknown key `{key}` (e.g. A, F5, Space, ArrowLeft)"))?;
    Ok(KeyboardShortcut::new(m, key))
}

/// The shortcuts in effect.
#[derive(Debug, Clone)]
pub struct Keymap {
    map: HashMap<Command, Option<KeyboardShortcut>>,
    /// While the caret is in the transcript.
    text: HashMap<Command, Option<KeyboardShortcut>>,
}

impl Default for Keymap {
    fn default() -> Self {
        Self {
            map: Command::ALL.iter().map(|&c| (c, c.shortcut())).collect(),
            text: Command::ALL
                .iter()
                .map(|&c| (c, c.text_shortcut()))
                .collect(),
        }
    }
}

impl Keymap {
    pub fn shortcut(&self, c: Command) -> Option<KeyboardShortcut> {
        self.map.get(&c).copied().flatten()
    }

    /// The shortcut while the caret is in the transcript.
    pub fn text_shortcut(&self, c: Command) -> Option<KeyboardShortcut> {
        self.text.get(&c).copied().flatten()
    }

    /// Where the user's overrides live.
    pub fn config_path() -> Option<PathBuf> {
        Some(super::xdg::base_dir("XDG_CONFIG_HOME", ".config")?.join("retake/keys.json"))
    }

    /// The defaults with the overrides of `json` applied; problems are returned as messages.
    pub fn with_overrides(json: &str, name: &Path) -> (Self, Vec<String>) {
        let mut km = Self::default();
        let mut problems = Vec::new();
        let value: serde_json::Value = match serde_json::from_str(json) {
            Ok(v) => v,
            Err(e) => {
                problems.push(format!(
                    "{}: not JSON ({e}); using the default keys",
                    name.display()
                ));
                return (km, problems);
            }
        };
        let Some(obj) = value.as_object() else {
            problems.push(format!(
                "{}: expected an object of command → shortcut",
                name.display()
            ));
            return (km, problems);
        };
        let ids: HashMap<String, Command> =
            Command::ALL.iter().map(|&c| (command_id(c), c)).collect();
        for (k, v) in obj {
            let (in_text, id) = match k.strip_prefix("text.") {
                Some(id) => (true, id),
                None => (false, k.as_str()),
            };
            let Some(&c) = ids.get(id) else {
                problems.push(format!("{}: unknown command `{k}`", name.display()));
                continue;
            };
            let map = if in_text { &mut km.text } else { &mut km.map };
            match v {
                serde_json::Value::Null => {
                    map.insert(c, None);
                }
                serde_json::Value::String(s) => match parse_shortcut(s) {
                    Ok(sc) if in_text && sc.modifiers.is_none() => problems.push(format!(
                        "{}: {k}: `{s}` would type in the transcript; use a chord (e.g. Alt+{s})",
                        name.display()
                    )),
                    Ok(sc) => {
                        map.insert(c, Some(sc));
                    }
                    Err(e) => problems.push(format!("{}: {k}: {e}", name.display())),
                },
                _ => problems.push(format!(
                    "{}: {k}: expected a shortcut string or null",
                    name.display()
                )),
            }
        }
        // Two commands on one shortcut: the override wins, the other loses its binding.
        let mut seen: HashMap<String, Command> = HashMap::new();
        for c in Command::ALL {
            let Some(s) = km.shortcut(c) else { continue };
            let key = format!("{s:?}");
            if let Some(&other) = seen.get(&key) {
                let loser = if obj.contains_key(&command_id(c)) {
                    other
                } else {
                    c
                };
                problems.push(format!(
                    "{}: {} and {} share a shortcut; {} is unbound",
                    name.display(),
                    command_id(other),
                    command_id(c),
                    command_id(loser)
                ));
                km.map.insert(loser, None);
            } else {
                seen.insert(key, c);
            }
        }
        (km, problems)
    }

    /// The keymap from the config file (defaults when there is none).
    pub fn load() -> (Self, Vec<String>) {
        let Some(path) = Self::config_path() else {
            return (Self::default(), Vec::new());
        };
        match std::fs::read_to_string(&path) {
            Ok(text) => Self::with_overrides(&text, &path),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => (Self::default(), Vec::new()),
            Err(e) => (
                Self::default(),
                vec![format!("{}: {e}; using the default keys", path.display())],
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_snake_case_and_unique() {
        assert_eq!(command_id(Command::PlayPause), "play_pause");
        assert_eq!(command_id(Command::Export), "export");
        let ids: std::collections::HashSet<String> =
            Command::ALL.iter().map(|&c| command_id(c)).collect();
        assert_eq!(ids.len(), Command::ALL.len());
    }

    #[test]
    fn shortcuts_parse_with_modifiers_and_errors_name_the_problem() {
        let s = parse_shortcut("Ctrl+Shift+P").unwrap();
        assert_eq!(
            s,
            KeyboardShortcut::new(Modifiers::COMMAND | Modifiers::SHIFT, Key::P)
        );
        assert_eq!(parse_shortcut("space").unwrap().logical_key, Key::Space);
        assert_eq!(
            parse_shortcut("ArrowLeft").unwrap().logical_key,
            Key::ArrowLeft
        );
        assert!(parse_shortcut("Hyper+P").unwrap_err().contains("Hyper"));
        assert!(parse_shortcut("Ctrl+Nope").unwrap_err().contains("Nope"));
    }

    #[test]
    fn overrides_apply_unbind_and_resolve_clashes() {
        let path = Path::new("keys.json");
        let (km, problems) = Keymap::with_overrides(
            r#"{"export": "Ctrl+Shift+E", "zoom_in": null, "play_pause": "K", "bogus": "A", "save": 3}"#,
            path,
        );
        assert_eq!(
            km.shortcut(Command::Export),
            Some(KeyboardShortcut::new(
                Modifiers::COMMAND | Modifiers::SHIFT,
                Key::E
            ))
        );
        assert_eq!(km.shortcut(Command::ZoomIn), None);
        // K was shuttle stop's: the override wins, shuttle stop is unbound and told so.
        assert_eq!(
            km.shortcut(Command::PlayPause).map(|s| s.logical_key),
            Some(Key::K)
        );
        assert_eq!(km.shortcut(Command::ShuttleStop), None);
        assert!(problems.iter().any(|p| p.contains("bogus")));
        assert!(problems.iter().any(|p| p.contains("save")));
        assert!(problems.iter().any(|p| p.contains("shuttle_stop")));
        // Unchanged commands keep their defaults.
        assert_eq!(km.shortcut(Command::Undo), Command::Undo.shortcut());
        let (km, problems) = Keymap::with_overrides(
            r#"{"text.play_pause": "Alt+P", "text.frame_back": "J"}"#,
            path,
        );
        assert_eq!(
            km.text_shortcut(Command::PlayPause),
            Some(KeyboardShortcut::new(Modifiers::ALT, Key::P))
        );
        assert_eq!(
            km.shortcut(Command::PlayPause),
            Command::PlayPause.shortcut()
        );
        assert!(problems[0].contains("would type"), "{problems:?}");
        let (_, bad) = Keymap::with_overrides("not json", path);
        assert!(bad[0].contains("keys.json"));
    }
}
