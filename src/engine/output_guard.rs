//! Checks an output path before anything is written to it: never one of the command's
//! inputs (the source video, the transcript — through any path, symlink or hard link), never
//! a file inside the project folder (its store), and for videos a name that says MP4.
//!
//! Every command that writes a file the user named calls [`check_output`] first; the writes
//! themselves are atomic (`engine::atomic`), so a refused or failed command changes nothing.

use std::path::{Path, PathBuf};

/// Why an output path was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputConflict {
    #[error("{}: refusing to overwrite the {what} ({})", out.display(), input.display())]
    IsAnInput {
        out: PathBuf,
        what: &'static str,
        input: PathBuf,
    },
    #[error(
        "{}: is inside the project folder {}; refusing to write into the project's store (choose a path outside it)",
        out.display(),
        project.display()
    )]
    InsideProject { out: PathBuf, project: PathBuf },
    #[error(
        "{}: the output is an MP4 video; give it a .mp4, .m4v or .mov name",
        out.display()
    )]
    NotAVideoName { out: PathBuf },
    #[error(
        "{}: the folder {} does not exist (create it first, or choose another place)",
        out.display(),
        folder.display()
    )]
    NoSuchFolder { out: PathBuf, folder: PathBuf },
    #[error("{}: {} is a file, not a folder", out.display(), folder.display())]
    ParentNotAFolder { out: PathBuf, folder: PathBuf },
    #[error("{}: cannot look at the folder {}: {reason}", out.display(), folder.display())]
    FolderUnreadable {
        out: PathBuf,
        folder: PathBuf,
        reason: String,
    },
    #[error("{}: is a folder; expected the name of a file to write", out.display())]
    IsAFolder { out: PathBuf },
    #[error("{}: is a file; expected a folder to write into (or a name that does not exist yet)", out.display())]
    IsAFile { out: PathBuf },
}

/// What kind of file the output is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// An MP4 video: the name must end in .mp4, .m4v or .mov.
    Video,
    /// Anything else (JSON, TextGrid, PNG…).
    Other,
    /// A folder the command fills (made with its parents when missing).
    Folder,
}

/// Refuses `out` when it is one of `inputs` (`(what, path)`, e.g. `("source video", …)`),
/// lies inside `project` (a project folder), or, for [`OutputKind::Video`], has a name
/// that is not an MP4's; a file output also needs an existing parent folder and must not
/// name a folder, a [`OutputKind::Folder`] must not name a file.
pub fn check_output(
    out: &Path,
    kind: OutputKind,
    inputs: &[(&'static str, &Path)],
    project: Option<&Path>,
) -> Result<(), OutputConflict> {
    for &(what, input) in inputs {
        if same_file(out, input) {
            return Err(OutputConflict::IsAnInput {
                out: out.to_path_buf(),
                what,
                input: input.to_path_buf(),
            });
        }
    }
    if let Some(project) = project {
        if let (Some(out_abs), Ok(project_abs)) = (absolute(out), std::fs::canonicalize(project)) {
            if out_abs.starts_with(&project_abs) {
                return Err(OutputConflict::InsideProject {
                    out: out.to_path_buf(),
                    project: project.to_path_buf(),
                });
            }
        }
    }
    match kind {
        OutputKind::Folder => {
            if out.is_file() {
                return Err(OutputConflict::IsAFile {
                    out: out.to_path_buf(),
                });
            }
        }
        OutputKind::Video | OutputKind::Other => {
            if out.is_dir() {
                return Err(OutputConflict::IsAFolder {
                    out: out.to_path_buf(),
                });
            }
            let folder = out.parent().filter(|p| !p.as_os_str().is_empty());
            if let Some(folder) = folder.filter(|f| !f.is_dir()) {
                return Err(match std::fs::metadata(folder) {
                    Ok(_) => OutputConflict::ParentNotAFolder {
                        out: out.to_path_buf(),
                        folder: folder.to_path_buf(),
                    },
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                        OutputConflict::NoSuchFolder {
                            out: out.to_path_buf(),
                            folder: folder.to_path_buf(),
                        }
                    }
                    Err(e) => OutputConflict::FolderUnreadable {
                        out: out.to_path_buf(),
                        folder: folder.to_path_buf(),
                        reason: e.to_string(),
                    },
                });
            }
        }
    }
    if kind == OutputKind::Video {
        let ext = out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("mp4" | "m4v" | "mov")) {
            return Err(OutputConflict::NotAVideoName {
                out: out.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Whether `a` and `b` are the same existing file (same device and inode on Unix, so hard
/// links and symlinks count; the same canonical path elsewhere). A path that does not exist
/// is no existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        std::fs::canonicalize(a).ok() == std::fs::canonicalize(b).ok()
    }
}

/// `path` made absolute with symlinks resolved, through its deepest existing ancestor (the
/// folders below it, not created yet, appended as named).
fn absolute(path: &Path) -> Option<PathBuf> {
    let mut rest = Vec::new();
    let mut at = path;
    loop {
        let probe = if at.as_os_str().is_empty() {
            Path::new(".")
        } else {
            at
        };
        if let Ok(found) = std::fs::canonicalize(probe) {
            return Some(rest.iter().rev().fold(found, |p, name| p.join(name)));
        }
        rest.push(at.file_name()?);
        at = at.parent()?;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn an_input_is_refused_through_any_name() {
        let dir = tempfile::tempdir().unwrap();
        let video = dir.path().join("clip.mp4");
        std::fs::write(&video, b"video").unwrap();
        let link = dir.path().join("link.mp4");
        std::fs::hard_link(&video, &link).unwrap();
        let inputs = [("source video", video.as_path())];
        for out in [video.clone(), link, dir.path().join(".").join("clip.mp4")] {
            let err = check_output(&out, OutputKind::Video, &inputs, None).unwrap_err();
            assert!(
                err.to_string()
                    .contains("refusing to overwrite the source video"),
                "{err}"
            );
        }
        let fresh = dir.path().join("out.mp4");
        check_output(&fresh, OutputKind::Video, &inputs, None).unwrap();
    }

    #[test]
    fn the_project_folder_and_non_video_names_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let project = dir.path().join("p.retake");
        std::fs::create_dir_all(project.join("face")).unwrap();
        for out in [
            project.join("project.json"),
            project.join("face/new.mp4"),
            project.join("not/yet/made/x.png"),
        ] {
            assert!(matches!(
                check_output(&out, OutputKind::Other, &[], Some(&project)),
                Err(OutputConflict::InsideProject { .. })
            ));
        }
        let beside = dir.path().join("p.mp4");
        check_output(&beside, OutputKind::Video, &[], Some(&project)).unwrap();
        assert!(matches!(
            check_output(&dir.path().join("x.txt"), OutputKind::Video, &[], None),
            Err(OutputConflict::NotAVideoName { .. })
        ));
        check_output(&dir.path().join("x.MOV"), OutputKind::Video, &[], None).unwrap();
        check_output(&dir.path().join("x.txt"), OutputKind::Other, &[], None).unwrap();
    }

    #[test]
    fn missing_folders_and_folder_file_mixups_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nodir/x.mp4");
        match check_output(&missing, OutputKind::Video, &[], None) {
            Err(e @ OutputConflict::NoSuchFolder { .. }) => {
                assert!(e.to_string().contains("nodir"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            check_output(dir.path(), OutputKind::Other, &[], None),
            Err(OutputConflict::IsAFolder { .. })
        ));
        let file = dir.path().join("f.json");
        std::fs::write(&file, "{}").unwrap();
        assert!(matches!(
            check_output(&file.join("x.mp4"), OutputKind::Video, &[], None),
            Err(OutputConflict::ParentNotAFolder { .. })
        ));
        assert!(matches!(
            check_output(&file, OutputKind::Folder, &[], None),
            Err(OutputConflict::IsAFile { .. })
        ));
        check_output(
            &dir.path().join("new/deeper"),
            OutputKind::Folder,
            &[],
            None,
        )
        .unwrap();
        check_output(Path::new("relative.json"), OutputKind::Other, &[], None).unwrap();
    }
}
