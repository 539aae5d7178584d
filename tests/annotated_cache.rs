//! The tests' annotation cache (`common::annotated`): every caller gets its own copy, and
//! the cached project is what a fresh annotate makes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use retake::app::Document;
use retake::engine::annotate::{annotate, AnnotateRequest};
use retake::engine::job::JobContext;
use retake::engine::project::Project;

/// The shortest clip (GRID, 3 s).
const CLIP: &str = "clip-e.mpg";

/// Every file under `dir`, by path relative to it, with its bytes.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn transcript() -> Option<PathBuf> {
    common::clip("clip-e.transcript.auto.txt")
}

#[test]
fn two_calls_give_two_independent_copies_of_the_cache() {
    let Some(t) = transcript() else { return };
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    // At once, from two threads: the second waits for the first's annotation.
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| common::annotated(CLIP, d1.path()).unwrap());
        let b = s.spawn(|| common::annotated(CLIP, d2.path()).unwrap());
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(a, d1.path().join("clip-e.retake"));
    assert_eq!(b, d2.path().join("clip-e.retake"));
    let entry = common::annotated_entry(CLIP, &t, "en").unwrap();
    let cached = tree(&entry);
    assert!(cached.contains_key(Path::new("project.json")));
    assert!(cached.contains_key(Path::new("cache/cuts.json")));
    assert_eq!(tree(&a), cached, "the first copy is the cached project");
    assert_eq!(tree(&b), cached, "the second copy is the cached project");
    // No staging folder is left beside the entries.
    let root = common::annotation_cache();
    for e in std::fs::read_dir(&root).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !name.contains(".staging-"),
            "{name} left in {}",
            root.display()
        );
    }

    // Edit the first copy through the library, then damage it by hand.
    let p = Project::open(&a).unwrap();
    let mut doc = Document::open(p).unwrap();
    doc.delete(0..2).unwrap();
    doc.save().unwrap();
    assert!(a.join("edits.json").is_file());
    std::fs::write(a.join("transcript.json"), b"{ not json").unwrap();
    std::fs::remove_file(a.join("cache/cuts.json")).unwrap();
    std::fs::write(a.join("face/model.bin"), b"").unwrap();
    assert_ne!(tree(&a), cached);

    assert_eq!(tree(&b), cached, "the second copy is untouched");
    assert_eq!(tree(&entry), cached, "the cache is untouched");
    Project::open(&b).unwrap();
}

#[test]
fn the_cached_project_is_what_a_fresh_annotate_makes() {
    let Some(t) = transcript() else { return };
    let video = common::clip(CLIP).unwrap();
    let entry = common::annotated_entry(CLIP, &t, "en").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("fresh.retake");
    annotate(
        &AnnotateRequest {
            video,
            transcript: Some(t),
            out: fresh.clone(),
            language: Some("en".into()),
            replace: false,
        },
        &JobContext::silent(),
    )
    .unwrap();
    let (cached, made) = (tree(&entry), tree(&fresh));
    // Nothing in a project differs between two annotations of the same input (no creation
    // time, no path of the project folder itself): the documents are byte-identical.
    for doc in ["project.json", "transcript.json"] {
        let (c, m) = (&cached[Path::new(doc)], &made[Path::new(doc)]);
        assert_eq!(
            String::from_utf8_lossy(c),
            String::from_utf8_lossy(m),
            "{doc}"
        );
    }
    let sizes = |t: &BTreeMap<PathBuf, Vec<u8>>| -> Vec<(PathBuf, usize)> {
        t.iter().map(|(p, b)| (p.clone(), b.len())).collect()
    };
    assert_eq!(
        sizes(&cached),
        sizes(&made),
        "the same files, of the same sizes"
    );
}
