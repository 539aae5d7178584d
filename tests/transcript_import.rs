//! `--transcript` accepts SRT, WebVTT and Whisper JSON as well as plain text: files written
//! here from the clips' own transcripts (clip-d's human word timings, clip-c's faster-whisper
//! JSON) align like the plain text; a malformed file is refused naming the file and the line.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

/// clip-d's human transcript as (word, start, end).
fn clip_d_words() -> Option<Vec<(String, f64, f64)>> {
    let text = common::media_text("clip-d.transcript.txt")?;
    Some(
        text.lines()
            .skip_while(|l| !l.starts_with("WORD "))
            .skip(1)
            .filter_map(|l| {
                let mut f = l.split_whitespace();
                Some((
                    f.next()?.to_string(),
                    f.next()?.parse().ok()?,
                    f.next()?.parse().ok()?,
                ))
            })
            .collect(),
    )
}

fn stamp(t: f64, sep: char) -> String {
    let ms = (t * 1000.0).round() as u64;
    format!(
        "{:02}:{:02}:{:02}{sep}{:03}",
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000
    )
}

/// Cues of four words each, as SRT or WebVTT.
fn subtitles(words: &[(String, f64, f64)], vtt: bool) -> String {
    let sep = if vtt { '.' } else { ',' };
    let mut out = String::from(if vtt { "WEBVTT\n\n" } else { "" });
    for (i, cue) in words.chunks(4).enumerate() {
        if !vtt {
            out.push_str(&format!("{}\n", i + 1));
        }
        let text: Vec<&str> = cue.iter().map(|w| w.0.as_str()).collect();
        out.push_str(&format!(
            "{} --> {}\n{}\n\n",
            stamp(cue[0].1, sep),
            stamp(cue[cue.len() - 1].2, sep),
            text.join(" ")
        ));
    }
    out
}

fn aligned_words(clip: &Path, transcript: &Path) -> Vec<serde_json::Value> {
    let out = common::run(
        common::retake()
            .arg("align")
            .arg(clip)
            .arg("--transcript")
            .arg(transcript)
            .arg("--json"),
    );
    assert!(
        out.status.success(),
        "{}: {}",
        transcript.display(),
        common::stderr(&out)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    report["words"].as_array().cloned().unwrap_or_default()
}

#[test]
fn srt_vtt_and_whisper_json_transcripts_align() {
    let (Some(clip_d), Some(words)) = (common::clip("clip-d.mp4"), clip_d_words()) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("d.srt", subtitles(&words, false)),
        ("d.vtt", subtitles(&words, true)),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let aligned = aligned_words(&clip_d, &path);
        assert_eq!(aligned.len(), words.len(), "{name}: every word imported");
        let starts: Vec<f64> = aligned.iter().filter_map(|w| w["start"].as_f64()).collect();
        assert_eq!(starts.len(), words.len(), "{name}: every word aligned");
        let mut err: Vec<f64> = starts
            .iter()
            .zip(&words)
            .map(|(s, w)| (s - w.1).abs())
            .collect();
        err.sort_by(f64::total_cmp);
        assert!(
            err[err.len() / 2] < 0.05,
            "{name}: median start error {}",
            err[err.len() / 2]
        );
    }

    let (Some(clip_c), Some(json)) = (
        common::clip("clip-c.mp4"),
        common::media_text("clip-c.transcript.auto.json"),
    ) else {
        return;
    };
    let path = dir.path().join("c.json");
    std::fs::write(&path, &json).unwrap();
    let aligned = aligned_words(&clip_c, &path);
    let reference: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(aligned.len(), reference["words"].as_array().unwrap().len());
    assert!(
        aligned.iter().all(|w| w["start"].is_number()),
        "every word aligned"
    );
}

#[test]
fn malformed_transcripts_are_refused_naming_file_and_line() {
    let Some(clip) = common::clip("clip-e.mpg") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for (name, text, line) in [
        (
            "bad.srt",
            "1\n00:00:00,000 --> 00:00:01,000\nset white\n\n2\nsoon-ish\nwith p\n",
            "line 6",
        ),
        (
            "bad.vtt",
            "WEBVTT\n\n00:00.000 --> 00:01.000\nset white\n\nnonsense --> x\nsoon\n",
            "line 6",
        ),
        (
            "bad.json",
            "{\n  \"text\": \"set white\",\n  \"words\": [\n    {\"word\": \"set\",}\n  ]\n}\n",
            "line 4",
        ),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let out = common::run(
            common::retake()
                .arg("align")
                .arg(&clip)
                .arg("--transcript")
                .arg(&path),
        );
        assert!(!out.status.success(), "{name} should be refused");
        let err = common::stderr(&out);
        assert!(err.contains(name) && err.contains(line), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
