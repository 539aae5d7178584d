//! A search for the damaged project files nobody thought of (issue 27): generated
//! corruptions of a real project's `project.json`, `transcript.json`, `edits.json`, face
//! store (`face/model.bin`, `frames.bin`, `lighting.bin`) and trained renderer's sidecar
//! (`renderer/model.json`) — truncation, bit flips, a value of the wrong type, huge numbers,
//! NaN and infinities, deep nesting, huge counts in binary headers. Each is loaded the way
//! the editor and `--render` load it (open the project, its saved edits as a document, the
//! face rig, the renderer's sidecar); each must load or be refused with an error that names
//! the damaged file — never a panic, a hang or an allocation of more than 1 GB.
//! `make test` tries `RETAKE_FAULT_CASES` (default 120) corruptions spread over the seven
//! files, `make bench-faults` 1200.
//!
//! The sidecar is the one `retake train` installs (written by `model_training`'s
//! `export.sidecar`, every field of CONTRACT §2, for this project's source video). Its ONNX
//! model is not made: a tiny one needs the training environment, and the loader reads and
//! checks the whole sidecar ([`Sidecar::load`], the source check, the ONNX path) before it
//! opens the ONNX file — the part of `NeuralModel::load` this search exercises, with no
//! ONNX Runtime or GPU.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// The counting allocator below is the one use of `unsafe` in the tests.
#![allow(unsafe_code)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use retake::app::Document;
use retake::engine::compose::FaceRig;
use retake::engine::neural::{self, Sidecar};
use retake::engine::project::Project;

/// The largest single allocation since the last reset; requests over 4 GB are refused
/// (reported as failed allocations) instead of being tried.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);
const ONE_GB: usize = 1 << 30;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if layout.size() > 4 * ONE_GB {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        if new_size > 4 * ONE_GB {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Spans of JSON scalars (numbers, strings, literals) in `text`.
fn scalars(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let start = i;
        if c == b'"' {
            i += 1;
            while i < text.len() && text[i] != b'"' {
                i += if text[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push((start, i.min(text.len())));
        } else if c == b'-' || c.is_ascii_digit() || c.is_ascii_alphabetic() {
            while i < text.len() && (text[i].is_ascii_alphanumeric() || b"+-.".contains(&text[i])) {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

const REPLACEMENTS: &[&str] = &[
    "\"x\"",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e999",
    "18446744073709551616",
    "4294967295",
    "NaN",
    "Infinity",
    "null",
    "true",
    "[]",
    "{}",
    "\"\"",
    "\"\\ud800\"",
];

/// One corruption of `bytes` (`json`: the file is JSON, so value-level mutations apply).
fn corrupt(bytes: &[u8], json: bool, rng: &mut common::Rng) -> (Vec<u8>, String) {
    let mut b = bytes.to_vec();
    let kinds = if json { 5 } else { 4 };
    match rng.below(kinds) {
        0 => {
            let at = rng.below(b.len());
            b.truncate(at);
            (b, format!("truncated at {at}"))
        }
        1 => {
            let flips = 1 + rng.below(4);
            for _ in 0..flips {
                let at = rng.below(b.len());
                b[at] ^= 1 << rng.below(8);
            }
            (b, format!("{flips} bit flips"))
        }
        2 if json => {
            let spans = scalars(&b);
            let (s, e) = spans[rng.below(spans.len())];
            let with = REPLACEMENTS[rng.below(REPLACEMENTS.len())];
            b.splice(s..e, with.bytes());
            (b, format!("value at {s} replaced by {with}"))
        }
        3 if json => {
            let spans = scalars(&b);
            let (s, e) = spans[rng.below(spans.len())];
            let depth = [200, 5_000, 100_000][rng.below(3)];
            let nest = "[".repeat(depth) + &"]".repeat(depth);
            b.splice(s..e, nest.bytes());
            (b, format!("value at {s} nested {depth} deep"))
        }
        4 if json => {
            let spans = scalars(&b);
            let (s, e) = spans[rng.below(spans.len())];
            let long = format!("\"{}\"", "w".repeat(1 << 20));
            b.splice(s..e, long.bytes());
            (b, format!("value at {s} replaced by a 1 MB string"))
        }
        _ => {
            // Binary: a 32-bit field set to a huge count or a non-finite float.
            let at = 4 * rng.below(b.len() / 4);
            let v: u32 = [
                u32::MAX,
                0x7fff_ffff,
                0x4000_0000,
                0x7fc0_0000,
                0x7f80_0000,
                0,
            ][rng.below(6)];
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            (b, format!("u32 at {at} set to {v:#x}"))
        }
    }
}

/// Load the project the way the editor does; the error's text, if any.
fn load(dir: &Path) -> Result<(), String> {
    let project = Project::open(dir).map_err(|e| e.to_string())?;
    project.load_edits().map_err(|e| e.to_string())?;
    Document::open(project.clone()).map_err(|e| e.to_string())?;
    FaceRig::load(dir).map_err(|e| e.to_string())?;
    // The trained renderer, as `neural::load_for_project` reads it before its ONNX file.
    if neural::has_trained_model(dir) {
        let path = neural::sidecar_path(dir);
        let sidecar = Sidecar::load(&path).map_err(|e| e.to_string())?;
        sidecar
            .check_source(&path, &project.meta.source.sha256)
            .map_err(|e| e.to_string())?;
        let _ = sidecar.onnx_path(&path).is_file();
    }
    Ok(())
}

/// `PROJECT/renderer/model.json` as `retake train` installs it for `project`: the object of
/// `model_training/src/retake_train/export.py`'s `sidecar()` (a tiny preset at crop 32),
/// written like its `atomic_write_json` (indent 2, final newline).
fn write_sidecar(project: &Path) {
    let sha = Project::open(project).unwrap().meta.source.sha256;
    let c = 32;
    let meta = serde_json::json!({
        "format": neural::SIDECAR_FORMAT,
        "version": 2,
        "onnx": "model.onnx",
        "input_name": "input",
        "output_name": "output",
        "input_shape": [1, neural::INPUT_CHANNELS, c, c],
        "output_shape": [1, 3, c, c],
        "crop_size": c,
        "history": neural::HISTORY,
        "input_layout": neural::INPUT_LAYOUT,
        "color_range": [-1.0, 1.0],
        "training_set": {
            "source_sha256": sha,
            "crop_size": c,
            "manifest_version": 2,
            "frames_trained": 60,
            "held_out_from": 500,
        },
        "config_hash": "3f".repeat(32),
        "preset": "tiny",
        "parameters": 61_459,
        "steps": 2,
        "torch_version": "2.5.1",
        "opset": 17,
    });
    let path = neural::sidecar_path(project);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let mut bytes = serde_json::to_vec_pretty(&meta).unwrap();
    bytes.push(b'\n');
    std::fs::write(&path, bytes).unwrap();
    let read = Sidecar::load(&path).expect("the sidecar fixture is one the loader accepts");
    assert_eq!(read.crop_size, c);
}

#[test]
fn generated_corruptions_of_project_files_load_or_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = common::annotated("clip-c.mp4", dir.path()) else {
        return;
    };
    // A saved edit, so that edits.json exists.
    let mut doc = Document::open(Project::open(&project).unwrap()).unwrap();
    doc.delete(2..4).unwrap();
    doc.save().unwrap();
    // A trained renderer, so that renderer/model.json exists.
    write_sidecar(&project);
    load(&project).expect("the pristine project loads");
    let files = [
        ("project.json", true),
        ("transcript.json", true),
        ("edits.json", true),
        ("face/model.bin", false),
        ("face/frames.bin", false),
        ("face/lighting.bin", false),
        ("renderer/model.json", true),
    ];
    let cases = common::env_count("RETAKE_FAULT_CASES", 120);
    let seed = common::fault_seed();
    let mut rng = common::Rng(seed);
    let (mut loaded, mut refused) = (0, 0);
    // Per file: (loaded, refused).
    let mut by_file = vec![(0, 0); files.len()];
    let mut slowest = Duration::ZERO;
    let mut largest = 0;
    for case in 0..cases {
        let (name, json) = files[case % files.len()];
        let path = project.join(name);
        let pristine = std::fs::read(&path).unwrap();
        let (bytes, what) = corrupt(&pristine, json, &mut rng);
        std::fs::write(&path, &bytes).unwrap();
        LARGEST.store(0, Ordering::Relaxed);
        let t = Instant::now();
        let result = std::panic::catch_unwind(|| load(&project));
        let took = t.elapsed();
        let biggest = LARGEST.load(Ordering::Relaxed);
        std::fs::write(&path, &pristine).unwrap();
        let label = format!("case {case} (seed {seed:#x}): {name} {what}");
        let result = result.unwrap_or_else(|_| panic!("{label}: the loader panicked"));
        assert!(took < Duration::from_secs(10), "{label}: took {took:?}");
        assert!(
            biggest <= ONE_GB,
            "{label}: allocated {biggest} bytes at once"
        );
        slowest = slowest.max(took);
        largest = largest.max(biggest);
        match result {
            Ok(()) => {
                loaded += 1;
                by_file[case % files.len()].0 += 1;
            }
            Err(e) => {
                let short: String = e.chars().take(400).collect();
                let file = Path::new(name).file_name().unwrap().to_string_lossy();
                // A damaged size or path in project.json reads as a missing or different
                // source video: that error names the project folder and the video.
                let names =
                    e.contains(&*file) || (name == "project.json" && e.contains("clip-c.retake"));
                assert!(names, "{label}: the error does not name {file}: {short}");
                assert!(!e.contains('\n'), "{label}: a one-line error: {short}");
                assert!(e.len() < 1200, "{label}: a {} byte error: {short}", e.len());
                refused += 1;
                by_file[case % files.len()].1 += 1;
            }
        }
    }
    eprintln!(
        "{cases} corruptions: {loaded} loaded, {refused} refused naming the file; slowest {:.0} ms, largest allocation {:.1} MB",
        slowest.as_secs_f64() * 1e3,
        largest as f64 / 1e6
    );
    for ((name, _), (l, r)) in files.iter().zip(&by_file) {
        eprintln!("  {name}: {l} loaded, {r} refused");
    }
    load(&project).expect("the restored project loads again");
}
