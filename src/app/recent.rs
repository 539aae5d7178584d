//! Recently opened projects, most recent first, for File ▸ Open recent and the empty
//! window. Kept in `$XDG_STATE_HOME/retake/recent.json` (else
//! `~/.local/state/retake/recent.json`) as `{"projects": ["/path/a.retake", …]}`, written
//! atomically after every open. A missing file is an empty list; a damaged one is reported
//! (naming the file) and replaced on the next open. Projects that no longer exist are
//! listed as missing, not dropped silently.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// How many projects the list keeps.
pub const RECENT_MAX: usize = 10;

/// The list, most recent first.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Recent {
    pub projects: Vec<PathBuf>,
}

impl Recent {
    /// Where the list lives for this user.
    pub fn default_path() -> Option<PathBuf> {
        Some(super::xdg::base_dir("XDG_STATE_HOME", ".local/state")?.join("retake/recent.json"))
    }

    /// The list in `path`; a problem reading it comes back as a message (and an empty list).
    pub fn load(path: &Path) -> (Self, Option<String>) {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return (Self::default(), None),
            Err(e) => {
                return (
                    Self::default(),
                    Some(format!(
                        "{}: cannot read the recent projects: {e}",
                        path.display()
                    )),
                )
            }
        };
        match serde_json::from_str::<Self>(&text) {
            Ok(mut r) => {
                r.projects.truncate(RECENT_MAX);
                (r, None)
            }
            Err(e) => (
                Self::default(),
                Some(format!(
                    "{}: not a recent-projects list (expected {{\"projects\": [paths]}}): {e}",
                    path.display()
                )),
            ),
        }
    }

    /// `project` becomes the most recent (once), the oldest beyond [`RECENT_MAX`] drop.
    pub fn push(&mut self, project: PathBuf) {
        self.projects.retain(|p| *p != project);
        self.projects.insert(0, project);
        self.projects.truncate(RECENT_MAX);
    }

    /// Write the list to `path` atomically (creating its folder).
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let json = serde_json::to_vec_pretty(self).map_err(std::io::Error::other)?;
        crate::engine::atomic::write_atomic(path, &json)
    }
}

/// Whether `project` is still a project folder.
pub fn exists(project: &Path) -> bool {
    project.join("project.json").is_file()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_moves_to_the_front_once_and_keeps_the_newest() {
        let mut r = Recent::default();
        for i in 0..RECENT_MAX + 3 {
            r.push(PathBuf::from(format!("/p/{i}.retake")));
        }
        assert_eq!(r.projects.len(), RECENT_MAX);
        assert_eq!(
            r.projects[0],
            PathBuf::from(format!("/p/{}.retake", RECENT_MAX + 2))
        );
        r.push(PathBuf::from("/p/5.retake"));
        assert_eq!(r.projects[0], PathBuf::from("/p/5.retake"));
        assert_eq!(r.projects.len(), RECENT_MAX);
        let n = r
            .projects
            .iter()
            .filter(|p| p.ends_with("5.retake"))
            .count();
        assert_eq!(n, 1);
    }

    #[test]
    fn saves_and_loads_and_names_a_damaged_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state/retake/recent.json");
        assert_eq!(Recent::load(&path), (Recent::default(), None));
        let mut r = Recent::default();
        r.push(PathBuf::from("/a.retake"));
        r.push(PathBuf::from("/b.retake"));
        r.save(&path).unwrap();
        assert_eq!(Recent::load(&path), (r, None));
        std::fs::write(&path, "{not json").unwrap();
        let (empty, problem) = Recent::load(&path);
        assert!(empty.projects.is_empty());
        let problem = problem.unwrap();
        assert!(
            problem.contains("recent.json") && problem.contains("expected"),
            "{problem}"
        );
    }
}
