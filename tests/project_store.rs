//! Acceptance: project saves are atomic (an interrupted save leaves the previous project
//! loadable), and a project refuses to open against a changed source video.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use retake::engine::annotate::{annotate, AnnotateRequest};
use retake::engine::job::JobContext;
use retake::engine::project::{Project, ProjectError};
use std::path::{Path, PathBuf};

fn make_project(dir: &Path, source: &Path) -> PathBuf {
    let transcript = dir.join("t.txt");
    std::fs::write(&transcript, "It's a bit like beer that's gone off.").unwrap();
    let out = dir.join("clip.retake");
    annotate(
        &AnnotateRequest {
            video: source.to_path_buf(),
            transcript: Some(transcript),
            out: out.clone(),
            language: Some("en".into()),
            replace: false,
        },
        &JobContext::silent(),
    )
    .unwrap();
    out
}

fn copy_of_clip(dir: &Path) -> Option<PathBuf> {
    let src = common::clip("clip-d.mp4")?;
    let copy = dir.join("source.mp4");
    std::fs::copy(src, &copy).unwrap();
    Some(copy)
}

#[test]
fn annotate_stores_aligned_words_and_phones() {
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let project = Project::open(&make_project(dir.path(), &source)).unwrap();
    let words = &project.transcript.words;
    assert_eq!(words.len(), 8);
    assert!(
        words.iter().all(|w| w.is_timed() && !w.phones.is_empty()),
        "{words:?}"
    );
    let alignment = project.transcript.alignment.as_ref().unwrap();
    assert!(alignment.phones.iter().any(|p| p.label == "sp"));
    assert!(alignment.words.iter().all(|w| w.confidence.is_some()));
}

#[test]
fn interrupted_save_leaves_previous_project_loadable() {
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let path = make_project(dir.path(), &source);
    let before = Project::open(&path).unwrap();

    let mut edited = before.clone();
    edited.transcript.text = "changed".into();
    edited.meta.language = "de".into();
    // Fail after the data is written and synced, before the rename: a crash mid-save.
    let mut calls = 0;
    let result = edited.save_with(|tmp| {
        calls += 1;
        assert!(tmp.exists(), "temp file written before rename");
        Err(std::io::Error::other("simulated power loss"))
    });
    assert!(result.is_err());
    assert_eq!(calls, 1);
    let after = Project::open(&path).unwrap();
    assert_eq!(after, before, "previous project intact");
    let names: Vec<String> = std::fs::read_dir(&path)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.iter().all(|n| !n.contains(".tmp")),
        "temp left: {names:?}"
    );

    // A second interruption, now between the two files: transcript.json is new, project.json
    // old; the project still opens (each file is whole).
    let mut n = 0;
    let _ = edited.save_with(|_| {
        n += 1;
        if n == 2 {
            Err(std::io::Error::other("crash"))
        } else {
            Ok(())
        }
    });
    let mixed = Project::open(&path).unwrap();
    assert_eq!(mixed.meta, before.meta);
    assert_eq!(mixed.transcript.text, "changed");
}

#[test]
fn changed_source_is_refused_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let path = make_project(dir.path(), &source);
    assert!(Project::open(&path).is_ok());

    // Same size, one byte different.
    let mut bytes = std::fs::read(&source).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&source, &bytes).unwrap();
    let err = Project::open(&path).unwrap_err();
    assert!(matches!(err, ProjectError::SourceChanged { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("source.mp4") && msg.contains("changed"),
        "{msg}"
    );

    std::fs::remove_file(&source).unwrap();
    let err = Project::open(&path).unwrap_err();
    assert!(matches!(err, ProjectError::SourceMissing { .. }), "{err}");
}

#[test]
fn project_never_writes_next_to_the_source_and_source_is_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let src_dir = dir.path().join("footage");
    std::fs::create_dir(&src_dir).unwrap();
    let source_in = src_dir.join("clip.mp4");
    std::fs::rename(&source, &source_in).unwrap();
    let hash_before = retake::engine::project::sha256_file(&source_in).unwrap();
    let projects = dir.path().join("projects");
    std::fs::create_dir(&projects).unwrap();
    make_project(&projects, &source_in);
    let listing: Vec<_> = std::fs::read_dir(&src_dir).unwrap().collect();
    assert_eq!(listing.len(), 1, "nothing written beside the source");
    assert_eq!(
        retake::engine::project::sha256_file(&source_in).unwrap(),
        hash_before
    );
}

#[test]
fn newer_format_and_damaged_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let path = make_project(dir.path(), &source);
    let meta = path.join("project.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    let written = format!(
        "\"format_version\": {}",
        retake::engine::project::FORMAT_VERSION
    );
    assert!(text.contains(&written), "{text}");
    std::fs::write(&meta, text.replace(&written, "\"format_version\": 99")).unwrap();
    let msg = Project::open(&path).unwrap_err().to_string();
    assert!(
        msg.contains("project.json") && msg.contains("newer"),
        "{msg}"
    );
    std::fs::write(&meta, text.replace(&written, "\"format_version\": 0")).unwrap();
    let msg = Project::open(&path).unwrap_err().to_string();
    assert!(
        msg.contains("project.json") && msg.contains("format_version 0"),
        "{msg}"
    );
    std::fs::write(&meta, "{ not json").unwrap();
    let msg = Project::open(&path).unwrap_err().to_string();
    assert!(
        msg.contains("project.json") && msg.contains("damaged"),
        "{msg}"
    );
}

/// The progress an annotate job reports only goes forward, from 0 to 1 (the GUI's bar and
/// the terminal's percentages follow it).
#[test]
fn annotate_progress_never_goes_back() {
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let transcript = dir.path().join("t.txt");
    std::fs::write(&transcript, "It's a bit like beer that's gone off.").unwrap();
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(f32, String)>::new()));
    let sink = seen.clone();
    let ctx = JobContext::new(Default::default(), move |p| {
        sink.lock().unwrap().push((p.fraction, p.stage.clone()));
    });
    annotate(
        &AnnotateRequest {
            video: source,
            transcript: Some(transcript),
            out: dir.path().join("p.retake"),
            language: Some("en".into()),
            replace: false,
        },
        &ctx,
    )
    .unwrap();
    let seen = seen.lock().unwrap();
    assert!(seen.len() > 10, "{seen:?}");
    for w in seen.windows(2) {
        assert!(
            w[1].0 >= w[0].0,
            "progress went back: {:?} → {:?}",
            w[0],
            w[1]
        );
    }
    assert_eq!(seen.last().map(|p| p.0), Some(1.0));
}

/// Every project holds the file a file manager opens with retake, and that file names the
/// project folder around it.
#[test]
fn a_project_holds_its_open_marker_which_names_the_project() {
    use retake::engine::project::{project_folder_of, OPEN_MARKER};
    let dir = tempfile::tempdir().unwrap();
    let Some(source) = copy_of_clip(dir.path()) else {
        return;
    };
    let project = make_project(dir.path(), &source);
    let marker = project.join(OPEN_MARKER);
    assert!(marker.is_file(), "{} missing", marker.display());
    assert_eq!(project_folder_of(&marker), project.as_path());
    assert_eq!(project_folder_of(&project), project.as_path());
    assert_eq!(project_folder_of(&source), source.as_path());
    assert_eq!(
        Project::open(project_folder_of(&marker)).unwrap().dir(),
        project.as_path()
    );
}
