//! The module boundaries of DESIGN.md, checked on the sources: `timeline` and `transcript`
//! are pure (no I/O, no engine), `timeline` depends on nothing of ours, `engine` never
//! imports the GUI toolkit, and the editor hands the engine its edit as an edit — never the
//! transcript as text to be re-split and diffed again.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

fn violations(module: &str, forbidden: &[&str]) -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("src")
        .join(module);
    let files = rust_files(&root);
    assert!(!files.is_empty(), "no sources under {}", root.display());
    let mut found = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        found.extend(violations_in(&f.display().to_string(), &text, forbidden));
    }
    found
}

/// Lines of `text` (the file `name`) that use one of `forbidden`, outside comments.
fn violations_in(name: &str, text: &str, forbidden: &[&str]) -> Vec<String> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        for bad in forbidden {
            if code.contains(bad) {
                found.push(format!("{name}:{}: uses {bad}", n + 1));
            }
        }
    }
    found
}

/// What the editor must not do: plan or export from text (the planner's text entry points,
/// the text diff, a transcript re-made from text). Edits go as `Document::edit()`.
const TEXT_PLANNING: &[&str] = &[
    ".plan(&",
    "blend::plan(",
    "plan_words(",
    "transcript::diff(",
    "EditedTranscript::of_text",
    "edited_text",
];

const IO: &[&str] = &[
    "std::fs",
    "std::process",
    "std::net",
    "File::",
    "ffmpeg",
    "wgpu",
    "egui",
];

#[test]
fn timeline_is_pure_and_independent() {
    let mut forbidden = IO.to_vec();
    forbidden.extend([
        "crate::engine",
        "crate::transcript",
        "crate::app",
        "crate::gpu",
    ]);
    let v = violations("timeline", &forbidden);
    assert!(v.is_empty(), "{v:#?}");
}

#[test]
fn transcript_is_pure() {
    let mut forbidden = IO.to_vec();
    forbidden.extend(["crate::engine", "crate::app", "crate::gpu"]);
    let v = violations("transcript", &forbidden);
    assert!(v.is_empty(), "{v:#?}");
}

#[test]
fn engine_does_not_depend_on_the_gui() {
    let v = violations("engine", &["egui", "eframe", "crate::app"]);
    assert!(v.is_empty(), "{v:#?}");
}

#[test]
fn gpu_depends_on_nothing_of_ours() {
    let v = violations(
        "gpu",
        &[
            "crate::engine",
            "crate::app",
            "crate::timeline",
            "crate::transcript",
            "egui",
            "eframe",
        ],
    );
    assert!(
        v.is_empty(),
        "gpu must not know the rest of retake:\n{}",
        v.join("\n")
    );
}

#[test]
fn the_editor_plans_edits_not_text() {
    let v = violations("app", TEXT_PLANNING);
    assert!(
        v.is_empty(),
        "the editor re-plans from text:\n{}",
        v.join("\n")
    );
    // The checker sees the shortcut it forbids (the editor's old plan job did exactly this).
    let old = "let text = doc.text();\n    planner.plan(&text, jc).map_err(|e| e.to_string())";
    assert_eq!(violations_in("old.rs", old, TEXT_PLANNING).len(), 1);
}

#[test]
fn the_checker_catches_a_violation() {
    // The engine does use ffmpeg: the same scan must report it, or the checks above prove nothing.
    assert!(!violations("engine", &["ffmpeg"]).is_empty());
}

/// The code of `text` before its unit tests (`#[cfg(test)]`): what the build links.
fn code_before_tests(text: &str) -> &str {
    text.find("#[cfg(test)]").map_or(text, |at| &text[..at])
}

/// Lines of the file `src/<file>` (its non-test code) that name one of `forbidden`.
fn file_violations(file: &str, forbidden: &[&str]) -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    violations_in(file, code_before_tests(&text), forbidden)
}

/// Import cycles broken by moving the shared part out: `search/stats.rs` (numbers) does not
/// know `search/plot.rs` (pictures of them; `stats_files.rs` writes both),
/// `transcript/ipa.rs` (the IPA feature mapping) does not know `transcript/viseme.rs` (the
/// ARPABET table that dispatches to it; the `Viseme` type lives in `viseme_class.rs`), and
/// `engine/neural/` (the generator at run time) does not know `engine/compose/` (which runs
/// it; the training set that renders with `compose` lives in `engine/train/`).
#[test]
fn the_three_old_import_cycles_stay_broken() {
    let neural = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine/neural");
    for f in rust_files(&neural) {
        let text = std::fs::read_to_string(&f).unwrap();
        let v = violations_in(
            &f.display().to_string(),
            code_before_tests(&text),
            &["compose::", "train::"],
        );
        assert!(
            v.is_empty(),
            "neural imports compose again:\n{}",
            v.join("\n")
        );
    }
    let rules: [(&str, &[&str]); 2] = [
        ("engine/search/stats.rs", &["plot::", "stats_files::"]),
        ("transcript/ipa.rs", &["viseme::"]),
    ];
    for (file, forbidden) in rules {
        let v = file_violations(file, forbidden);
        assert!(v.is_empty(), "import cycle again:\n{}", v.join("\n"));
    }
    // The rules see the imports they forbid, and skip unit tests.
    let old_stats = "(dir.join(MATCH_PNG), super::plot::exact_match_png(stats)?),";
    assert_eq!(violations_in("stats.rs", old_stats, &["plot::"]).len(), 1);
    let old_crop = "use crate::engine::compose::{FaceRig, Posed};";
    assert_eq!(violations_in("crop.rs", old_crop, &["compose::"]).len(), 1);
    let old_ipa = "use super::viseme::Viseme;\n#[cfg(test)]\nuse super::viseme::x;";
    assert_eq!(
        violations_in("ipa.rs", code_before_tests(old_ipa), &["viseme::"]).len(),
        1
    );
}
