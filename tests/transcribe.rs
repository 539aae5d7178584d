//! Whisper transcription (engine::asr + the aligner): word error rate on the real clips,
//! the JSON of `retake transcribe`, and recordings without speech. Accuracy, not speed:
//! the speed benchmark is `bench_transcribe_speed` (`make bench`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use retake::engine::job::JobContext;
use retake::engine::transcribe::{transcribe_file, Draft, TranscribeOptions};

fn draft_of(path: &std::path::Path) -> Draft {
    transcribe_file(path, &TranscribeOptions::default(), &JobContext::silent()).unwrap()
}

/// The spoken words of a draft (fillers left out), as the WER compares them.
fn spoken_text(d: &Draft) -> String {
    d.words
        .iter()
        .filter(|w| !w.filler)
        .map(|w| w.text.as_str())
        .collect::<Vec<_>>()
        .join(" ")
}

fn human_transcript_of_clip_d() -> Option<String> {
    let text = common::media_text("clip-d.transcript.txt")?;
    Some(
        text.lines()
            .next()?
            .trim_start_matches("Text:")
            .trim()
            .to_string(),
    )
}

#[test]
fn word_error_rate_against_whisper_references_and_a_human_transcript() {
    let mut cases: Vec<(&str, String, f64)> = Vec::new();
    for stem in ["clip-a", "clip-b", "clip-c"] {
        let Some(reference) = common::media_text(&format!("{stem}.transcript.auto.txt")) else {
            return;
        };
        cases.push((stem, reference, 0.08));
    }
    let Some(human) = human_transcript_of_clip_d() else {
        return;
    };
    cases.push(("clip-d", human, 0.15));
    for (stem, reference, limit) in cases {
        let clip = common::clip(&format!("{stem}.mp4")).unwrap();
        let d = draft_of(&clip);
        let wer = common::word_error_rate(&reference, &spoken_text(&d));
        eprintln!(
            "{stem}: WER {:.1} % ({} words, language {} p={:.2}, {:.1}x real time)\n  {}",
            wer * 100.0,
            d.words.len(),
            d.language,
            d.language_probability,
            d.speed_x_realtime(),
            d.text
        );
        assert_eq!(d.language, "en", "{stem}: language");
        assert!(wer <= limit, "{stem}: WER {wer:.3} > {limit}");
        // English drafts are aligned: every word has a time and phones.
        let untimed: Vec<&str> = d
            .words
            .iter()
            .filter(|w| w.start.is_none())
            .map(|w| w.text.as_str())
            .collect();
        assert!(
            untimed.is_empty(),
            "{stem}: words without times: {untimed:?}"
        );
        assert!(d.words.iter().all(|w| (0.0..=1.0).contains(&w.confidence)));
    }
}

#[test]
fn long_recording_is_transcribed_across_windows() {
    let (Some(clip), Some(reference)) = (
        common::clip("clip-f.mp4"),
        common::media_text("clip-f.transcript.auto.txt"),
    ) else {
        return;
    };
    let d = draft_of(&clip);
    let wer = common::word_error_rate(&reference, &spoken_text(&d));
    eprintln!(
        "clip-f: WER {:.1} % over {} windows, {:.1}x real time",
        wer * 100.0,
        d.windows.len(),
        d.speed_x_realtime()
    );
    let fillers: Vec<(&str, f64)> = d
        .words
        .iter()
        .filter(|w| w.filler)
        .map(|w| (w.text.as_str(), w.start.unwrap_or(f64::NAN)))
        .collect();
    eprintln!("clip-f: fillers heard, for a person to check: {fillers:.2?}");
    assert!(
        d.windows.len() >= 3,
        "71 s needs at least three 30 s windows"
    );
    assert!(wer <= 0.08, "clip-f: WER {wer:.3}");
}

/// Recordings with no speech give an empty draft, not invented words.
#[test]
fn silence_tone_and_noise_give_no_words() {
    let dir = tempfile::tempdir().unwrap();
    for (name, source) in [
        ("silence", "anullsrc=r=44100:cl=mono"),
        ("tone", "sine=frequency=440:sample_rate=44100"),
        (
            "noise",
            "anoisesrc=color=white:amplitude=0.3:sample_rate=44100",
        ),
    ] {
        let path = dir.path().join(format!("{name}.m4a"));
        let ok = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-y", "-f", "lavfi", "-i", source, "-t", "8"])
            .arg(&path)
            .status()
            .unwrap()
            .success();
        assert!(ok, "ffmpeg {name}");
        let out = common::run(common::retake().arg("transcribe").arg("--json").arg(&path));
        assert!(out.status.success(), "{name}: {}", common::stderr(&out));
        let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let words = report["words"].as_array().unwrap();
        assert!(words.is_empty(), "{name}: heard {}", report["text"]);
        assert!(
            common::stderr(&out).contains("no speech heard"),
            "{name}: {}",
            common::stderr(&out)
        );
    }
}

#[test]
fn json_names_language_and_timed_words_and_unknown_models_are_listed() {
    let Some(clip) = common::clip("clip-c.mp4") else {
        return;
    };
    // A `python`/`python3` first on PATH that leaves a mark if anything runs it.
    let trap = tempfile::tempdir().unwrap();
    let mark = trap.path().join("python-ran");
    for name in ["python", "python3"] {
        let script = trap.path().join(name);
        std::fs::write(
            &script,
            format!("#!/bin/sh\ntouch '{}'\nexit 1\n", mark.display()),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let path = format!(
        "{}:{}",
        trap.path().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = common::run(
        common::retake()
            .env("PATH", path)
            .arg("transcribe")
            .arg("--json")
            .arg(&clip),
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    assert!(!mark.exists(), "transcribe ran a Python interpreter");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["language"], "en");
    let words = report["words"].as_array().unwrap();
    assert!(words.len() > 10);
    for w in words {
        for key in ["text", "start", "end", "confidence", "filler"] {
            assert!(!w[key].is_null(), "{key} missing in {w}");
        }
        assert!(w["start"].as_f64().unwrap() < w["end"].as_f64().unwrap());
    }

    let out = common::run(
        common::retake()
            .args(["transcribe", "--model", "gigantic"])
            .arg(&clip),
    );
    assert!(!out.status.success());
    let err = common::stderr(&out);
    assert!(
        err.contains("gigantic") && err.contains("available: base"),
        "{err}"
    );
}

/// No Python at run time: the binary names no interpreter and the model is read in-process.
#[test]
fn no_python_in_the_binary() {
    let bin = std::fs::read(env!("CARGO_BIN_EXE_retake")).unwrap();
    for needle in [&b"/bin/python"[..], b"python3 ", b"faster_whisper"] {
        assert!(
            !bin.windows(needle.len()).any(|w| w == needle),
            "the binary mentions {}",
            String::from_utf8_lossy(needle)
        );
    }
}

/// Speed of base over clip-f (71 s) on this machine, and peak memory. `make bench`.
#[test]
#[ignore = "benchmark: run with `make bench`"]
fn bench_transcribe_speed() {
    let Some(clip) = common::clip("clip-f.mp4") else {
        return;
    };
    let out = std::process::Command::new("/usr/bin/time")
        .arg("-v")
        .arg(env!("CARGO_BIN_EXE_retake"))
        .arg("transcribe")
        .arg("--json")
        .arg(&clip)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", common::stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let err = common::stderr(&out);
    println!(
        "transcribe speed_x_realtime={:.2} peak_mb={:.0}",
        report["speed_x_realtime"].as_f64().unwrap_or(f64::NAN),
        common::peak_mb(&err)
    );
}

/// `annotate` without a transcript: Whisper's words, every one timed with phones, the
/// detected language and per-word confidence/filler facts stored (format 2); the project
/// opens again; a format-1 transcript (no facts) still loads.
#[test]
fn annotate_without_transcript_stores_whisper_draft() {
    use retake::engine::annotate::{annotate, AnnotateRequest};
    use retake::engine::project::{Project, TranscriptOrigin};
    let (Some(clip), Some(reference)) = (
        common::clip("clip-c.mp4"),
        common::media_text("clip-c.transcript.auto.txt"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.retake");
    let req = AnnotateRequest {
        video: clip,
        transcript: None,
        out: out.clone(),
        language: None,
        replace: false,
    };
    annotate(&req, &JobContext::silent()).unwrap();
    let project = Project::open(&out).unwrap();
    let t = &project.transcript;
    assert_eq!(t.origin, TranscriptOrigin::Draft);
    assert_eq!(t.language.as_deref(), Some("en"));
    assert_eq!(project.meta.language, "en");
    assert_eq!(t.word_facts.len(), t.words.len());
    let wer = common::word_error_rate(&reference, &t.text);
    assert!(wer <= 0.08, "WER {wer}");
    assert!(
        t.words.iter().all(|w| w.is_timed() && !w.phones.is_empty()),
        "every word timed with phones"
    );

    // The same transcript as format 1 wrote it (no language, no facts) opens.
    let path = out.join("transcript.json");
    let mut doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let obj = doc.as_object_mut().unwrap();
    obj.remove("language");
    obj.remove("word_facts");
    obj.insert("format_version".into(), 1.into());
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let old = Project::open(&out).unwrap();
    assert!(old.transcript.word_facts.is_empty());
    assert_eq!(old.transcript.words.len(), t.words.len());
}
