//! Fillers that are said: real spoken hesitations ("um", "uh" from espeak-ng) planted into
//! the pauses of clip-a and clip-f are found as filler words at their times, by
//! `retake transcribe` (the draft path annotate uses), though Whisper's text leaves them out.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// A hesitation spoken by espeak-ng, drawn out as people do, trimmed of silence, 16 kHz mono.
fn spoken(dir: &Path, word: &str) -> (PathBuf, f64) {
    let raw = dir.join(format!("{word}-raw.wav"));
    let ok = Command::new("espeak-ng")
        .args(["-s", "90", "-p", "35", "-w"])
        .arg(&raw)
        .arg(word)
        .status()
        .unwrap()
        .success();
    assert!(ok, "espeak-ng {word}");
    let out = dir.join(format!("{word}.wav"));
    let trim = "silenceremove=start_periods=1:start_threshold=-45dB,areverse,\
                silenceremove=start_periods=1:start_threshold=-45dB,areverse";
    common::ffmpeg(&[
        "-i",
        raw.to_str().unwrap(),
        "-af",
        trim,
        "-ar",
        "16000",
        "-ac",
        "1",
        out.to_str().unwrap(),
    ]);
    (out.clone(), duration(&out))
}

fn duration(path: &Path) -> f64 {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-show_entries",
            "format=duration",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
}

/// `clip`'s audio with `fillers[i]` inserted at source time `at[i]`; the planted spans in
/// the new recording's time.
fn plant(clip: &Path, fillers: &[(PathBuf, f64)], at: &[f64], out: &Path) -> Vec<(f64, f64)> {
    let mut args: Vec<String> = vec!["-i".into(), clip.display().to_string()];
    for (f, _) in fillers {
        args.extend(["-i".into(), f.display().to_string()]);
    }
    let mut graph = String::new();
    let mut labels = String::new();
    let mut prev = 0.0;
    let mut shift = 0.0;
    let mut spans = Vec::new();
    for (i, &t) in at.iter().enumerate() {
        graph.push_str(&format!(
            "[0:a]atrim={prev}:{t},asetpts=PTS-STARTPTS,aresample=16000,pan=mono|c0=c0[s{i}];"
        ));
        graph.push_str(&format!("[{}:a]aresample=16000[f{i}];", i + 1));
        labels.push_str(&format!("[s{i}][f{i}]"));
        spans.push((t + shift, t + shift + fillers[i].1));
        shift += fillers[i].1;
        prev = t;
    }
    graph.push_str(&format!(
        "[0:a]atrim={prev},asetpts=PTS-STARTPTS,aresample=16000,pan=mono|c0=c0[tail];{labels}[tail]concat=n={}:v=0:a=1[out]",
        at.len() * 2 + 1
    ));
    args.extend([
        "-filter_complex".into(),
        graph,
        "-map".into(),
        "[out]".into(),
    ]);
    args.push(out.display().to_string());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    common::ffmpeg(&refs);
    spans
}

fn transcribe(path: &Path) -> serde_json::Value {
    let out = common::run(common::retake().arg("transcribe").arg("--json").arg(path));
    assert!(out.status.success(), "{}", common::stderr(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn fillers_of(report: &serde_json::Value) -> Vec<(String, f64, f64)> {
    report["words"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w["filler"] == true)
        .map(|w| {
            (
                w["text"].as_str().unwrap_or("").to_string(),
                w["start"].as_f64().unwrap_or(f64::NAN),
                w["end"].as_f64().unwrap_or(f64::NAN),
            )
        })
        .collect()
}

#[test]
fn planted_fillers_are_found_at_their_times() {
    let (Some(a), Some(f)) = (common::clip("clip-a.mp4"), common::clip("clip-f.mp4")) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let um = spoken(dir.path(), "um");
    let uh = spoken(dir.path(), "uh");
    // Inside pauses between words of each clip (from its reference transcript's times).
    let cases = [(a, "a", [1.35, 5.93, 9.03]), (f, "f", [4.95, 10.42, 31.75])];
    let mut found_total = 0;
    let mut planted_total = 0;
    for (clip, name, at) in cases {
        let out = dir.path().join(format!("{name}-planted.wav"));
        let spans = plant(&clip, &[um.clone(), uh.clone(), um.clone()], &at, &out);
        let report = transcribe(&out);
        let heard = fillers_of(&report);
        eprintln!("clip-{name}: planted {spans:.2?}, heard {heard:.2?}");
        for &(s, _) in &spans {
            planted_total += 1;
            if heard.iter().any(|h| (h.1 - s).abs() <= 0.3) {
                found_total += 1;
            }
        }
        let extra = heard
            .iter()
            .filter(|h| !spans.iter().any(|&(s, _)| (h.1 - s).abs() <= 0.3))
            .count();
        assert!(
            extra <= 1,
            "clip-{name}: {extra} fillers where none was planted: {heard:?}"
        );
    }
    assert!(
        found_total >= 5,
        "found {found_total} of {planted_total} planted fillers"
    );
}

/// GRID (clip-e) has no hesitations: none is reported. (Unmodified clip-f's fillers are
/// listed by the transcribe test of clip-f, for a person to check.)
#[test]
fn a_recording_without_fillers_reports_none() {
    let Some(e) = common::clip("clip-e.mpg") else {
        return;
    };
    let heard = fillers_of(&transcribe(&e));
    assert!(heard.is_empty(), "clip-e (GRID, no fillers): {heard:?}");
}
