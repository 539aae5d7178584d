//! Alignment of recordings longer than one pass-1 search (90 s): the chunked walk in bounded
//! memory. clip-f (71 s) repeated gives a long recording whose every repeat must align like
//! the first, with no word left without a time. The 9.5-minute and hour-long measurements
//! (memory, speed) are `bench_long_alignment` (`make bench`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

fn align_json(media: &Path, text: &str, dir: &Path) -> (serde_json::Value, String) {
    let transcript = dir.join("t.txt");
    std::fs::write(&transcript, text).unwrap();
    let out = std::process::Command::new("/usr/bin/time")
        .arg("-v")
        .arg(env!("CARGO_BIN_EXE_retake"))
        .arg("align")
        .arg(media)
        .arg("--transcript")
        .arg(&transcript)
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", common::stderr(&out));
    (
        serde_json::from_slice(&out.stdout).unwrap(),
        common::stderr(&out),
    )
}

fn starts(report: &serde_json::Value) -> Vec<Option<f64>> {
    report["words"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["start"].as_f64())
        .collect()
}

/// Residuals of each repeat's word starts against repeat 1's, after the repeat's median
/// offset (the concatenated repeats are the same audio, a few ms of codec padding apart):
/// (median, 90th percentile), seconds.
fn repeat_consistency(starts: &[Option<f64>], times: usize) -> (f64, f64) {
    let n = starts.len() / times;
    let mut errs = Vec::new();
    for k in 1..times {
        let mut d: Vec<f64> = (0..n)
            .filter_map(|i| Some(starts[k * n + i]? - starts[i]?))
            .collect();
        d.sort_by(f64::total_cmp);
        let offset = d[d.len() / 2];
        errs.extend(d.iter().map(|x| (x - offset).abs()));
    }
    errs.sort_by(f64::total_cmp);
    (errs[errs.len() / 2], errs[errs.len() * 9 / 10])
}

#[test]
fn a_long_recording_aligns_every_word_like_its_short_repeats() {
    let (Some(clip), Some(text)) = (
        common::clip("clip-f.mp4"),
        common::media_text("clip-f.transcript.auto.txt"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (long, long_text) = common::repeated_clip(&clip, &text, 3, dir.path());
    let (report, time_v) = align_json(&long, &long_text, dir.path());
    let s = starts(&report);
    let untimed = s.iter().filter(|t| t.is_none()).count();
    let consistency = repeat_consistency(&s, 3);
    eprintln!(
        "clip-f x3 (213 s): {} words, {untimed} without a time, repeats agree to {:.1} ms median, {:.1} ms p90; peak {:.0} MB",
        s.len(),
        consistency.0 * 1e3,
        consistency.1 * 1e3,
        common::peak_mb(&time_v)
    );
    assert_eq!(untimed, 0, "every word gets a time");
    assert!(
        consistency.0 <= 0.010 && consistency.1 <= 0.030,
        "repeats disagree: {consistency:?} s"
    );
    // `--json` says how every piece of pass 2 went: they cover the recording's words, in
    // order, each with the beam it needed and its result.
    let pieces = report["pieces"].as_array().expect("pieces in --json");
    assert!(pieces.len() > 3, "{} pieces", pieces.len());
    let aligned: Vec<&serde_json::Value> =
        pieces.iter().filter(|p| p["result"] == "aligned").collect();
    let covered: u64 = aligned
        .iter()
        .map(|p| p["words"][1].as_u64().unwrap() - p["words"][0].as_u64().unwrap())
        .sum();
    assert!(
        covered as usize >= s.len() * 9 / 10,
        "{covered} of {} words",
        s.len()
    );
    for p in pieces {
        assert!(
            p["start"].as_f64().unwrap() < p["end"].as_f64().unwrap(),
            "{p}"
        );
        assert!(
            ["default", "wide", "widest"].contains(&p["beam"].as_str().unwrap()),
            "{p}"
        );
    }
    let beams: Vec<&str> = pieces.iter().filter_map(|p| p["beam"].as_str()).collect();
    eprintln!(
        "{} pieces, {} aligned at the default beam",
        pieces.len(),
        beams.iter().filter(|b| **b == "default").count()
    );
}

/// `make bench`: clip-f repeated 8× (9.5 min), and 50× (≈ 60 min) when RETAKE_BENCH_LONG=1.
#[test]
#[ignore = "benchmark: run with `make bench`"]
fn bench_long_alignment() {
    let (Some(clip), Some(text)) = (
        common::clip("clip-f.mp4"),
        common::media_text("clip-f.transcript.auto.txt"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut sizes = vec![8];
    if std::env::var_os("RETAKE_BENCH_LONG").is_some() {
        sizes.push(50);
    }
    for times in sizes {
        let (long, long_text) = common::repeated_clip(&clip, &text, times, dir.path());
        let started = std::time::Instant::now();
        let (report, time_v) = align_json(&long, &long_text, dir.path());
        let wall = started.elapsed().as_secs_f64();
        let s = starts(&report);
        let untimed = s.iter().filter(|t| t.is_none()).count();
        let minutes = 71.18 * times as f64 / 60.0;
        println!(
            "align peak_mb={:.0} speed_x_realtime={:.1} minutes={minutes:.1} words={} untimed={untimed}",
            common::peak_mb(&time_v),
            minutes * 60.0 / wall,
            s.len()
        );
    }
}
