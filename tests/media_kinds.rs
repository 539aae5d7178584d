//! Unusual but valid videos (issue 27): which kinds retake edits and which it refuses, each
//! made from clip-c with ffmpeg and taken through `info`, `annotate` and `--render` of an
//! edit (a word deleted, one inserted). The table is pinned: a kind that changes side fails.
//!
//! | kind | outcome |
//! |---|---|
//! | variable frame rate (every 7th frame dropped, `-fps_mode vfr`) | refused by annotate, naming the file and how to convert it |
//! | rotated-phone metadata (display matrix 90°) | refused by annotate, naming the file and how to re-encode it upright |
//! | 513×511 (H.264 4:4:4) | edited; the export is 512×510 (4:2:0 needs even sizes) |
//! | 10-bit HEVC | edited (every frame re-encoded, 8-bit H.264) |
//! | NTSC 30000/1001 with B-frames | edited at exactly 30000/1001 |
//! | audio track starting 0.4 s after the video (its own edit list) | edited; the words are placed 0.4 s later than in clip-c |
//! | audio shorter than the video (3 of 10 s) | edited; the aligner times the words it hears, the rest get the fallback's times within the 3 s, with a note |
//!
//! Stream-copied trims whose edit list starts mid-GOP are `tests/random_access.rs`; damaged
//! files are `tests/corrupt_media.rs`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};

use retake::engine::project::Project;

enum Expect {
    /// annotate fails with exit 1, its last line naming the file and containing this.
    Refused(&'static str),
    /// annotate and the render succeed; then this check of the output and project.
    Edited(fn(&Case)),
}

struct Case {
    name: &'static str,
    video: PathBuf,
    project: PathBuf,
    out: PathBuf,
}

fn probe(path: &Path, entries: &str) -> String {
    let o = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames"])
        .args(["-show_entries", entries, "-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

fn word_starts(project: &Path) -> Vec<Option<f64>> {
    Project::open(project)
        .unwrap()
        .transcript
        .words
        .iter()
        .map(|w| w.start.map(|s| s.0))
        .collect()
}

#[test]
fn unusual_videos_are_edited_or_refused_by_name() {
    let Some(clip) = common::clip("clip-c.mp4") else {
        return;
    };
    let text = common::media_text("clip-c.transcript.auto.txt").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let transcript = d.join("clip-c.txt");
    std::fs::write(&transcript, &text).unwrap();
    let mut words: Vec<&str> = text.split_whitespace().collect();
    words.insert(8, "really");
    words.remove(3);
    let edit = d.join("edit.txt");
    std::fs::write(&edit, words.join(" ")).unwrap();
    let c = clip.to_str().unwrap();
    let x264 = ["-c:v", "libx264", "-preset", "ultrafast"];
    let make: Vec<(&'static str, Vec<&str>, Expect)> = vec![
        (
            "vfr",
            [
                &[
                    "-i",
                    c,
                    "-vf",
                    r"select=not(eq(mod(n\,7)\,3))",
                    "-fps_mode",
                    "vfr",
                ][..],
                &x264,
                &["-c:a", "copy"],
            ]
            .concat(),
            Expect::Refused("variable frame rate"),
        ),
        (
            "rotated",
            vec!["-i", c, "-c", "copy", "-metadata:s:v:0", "rotate=90"],
            Expect::Refused("rotated by 90°"),
        ),
        (
            "odd-513x511",
            [
                &["-i", c, "-vf", "scale=513:511"][..],
                &x264,
                &["-pix_fmt", "yuv444p", "-c:a", "copy"],
            ]
            .concat(),
            Expect::Edited(|k| {
                assert_eq!(
                    probe(&k.out, "stream=width,height,pix_fmt"),
                    "512,510,yuv420p",
                    "{}",
                    k.name
                );
            }),
        ),
        (
            "hevc-10bit",
            vec![
                "-i",
                c,
                "-c:v",
                "libx265",
                "-preset",
                "ultrafast",
                "-x265-params",
                "log-level=error",
                "-pix_fmt",
                "yuv420p10le",
                "-c:a",
                "copy",
            ],
            Expect::Edited(|k| {
                assert_eq!(probe(&k.out, "stream=pix_fmt"), "yuv420p", "{}", k.name);
            }),
        ),
        (
            "ntsc-bframes",
            [
                &["-i", c, "-vf", "fps=30000/1001"][..],
                &x264,
                &["-bf", "3", "-c:a", "copy"],
            ]
            .concat(),
            Expect::Edited(|k| {
                assert_eq!(
                    probe(&k.video, "stream=has_b_frames"),
                    "2",
                    "{}: the source has B-frames",
                    k.name
                );
                let plan_frames = Project::open(&k.project).unwrap().meta.media.frames;
                let out = probe(&k.out, "stream=r_frame_rate,nb_read_frames");
                let (rate, frames) = out.split_once(',').unwrap();
                assert_eq!(rate, "30000/1001", "{}", k.name);
                let frames: u32 = frames.parse().unwrap();
                // One word out, one in: near the source's length, at the source's rate.
                assert!(
                    frames.abs_diff(plan_frames) < 30,
                    "{}: {frames} of {plan_frames}",
                    k.name
                );
            }),
        ),
        (
            "audio-after-video",
            vec![
                "-i",
                c,
                "-itsoffset",
                "0.4",
                "-i",
                c,
                "-map",
                "0:v",
                "-map",
                "1:a",
                "-c",
                "copy",
            ],
            Expect::Edited(|k| {
                let reference = k.project.with_file_name("reference.retake");
                let shifted = word_starts(&k.project);
                let base = word_starts(&reference);
                let deltas: Vec<f64> = shifted
                    .iter()
                    .zip(&base)
                    .filter_map(|(a, b)| Some(a.as_ref()? - b.as_ref()?))
                    .collect();
                assert!(
                    deltas.len() >= 15,
                    "{}: {} words timed in both",
                    k.name,
                    deltas.len()
                );
                let mean = deltas.iter().sum::<f64>() / deltas.len() as f64;
                assert!(
                    (mean - 0.4).abs() < 0.03,
                    "{}: words moved by {mean:.3} s, not 0.4",
                    k.name
                );
            }),
        ),
        (
            "audio-shorter",
            vec!["-i", c, "-af", "atrim=0:3", "-c:v", "copy", "-c:a", "aac"],
            Expect::Edited(|k| {
                let p = Project::open(&k.project).unwrap();
                let a = p.transcript.alignment.as_ref().unwrap();
                let aligned = a.words.iter().filter(|w| w.aligned).count();
                assert!(aligned > 0, "{}: nothing aligned", k.name);
                let unaligned = a.unaligned_words.len();
                assert!(unaligned >= 10, "{}: {unaligned} unaligned", k.name);
                let starts = word_starts(&k.project);
                let after = starts.iter().flatten().filter(|&&s| s >= 3.0).count();
                assert_eq!(after, 0, "{}: words placed after the audio", k.name);
            }),
        ),
    ];
    // clip-c itself: the reference the audio offset is measured against.
    let reference = d.join("reference.retake");
    let mut cmd = common::retake();
    cmd.arg("annotate")
        .arg(&clip)
        .arg("--transcript")
        .arg(&transcript)
        .arg("--out")
        .arg(&reference);
    let o = common::run(&mut cmd);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let mut table = Vec::new();
    for (name, args, expect) in make {
        let video = d.join(format!("{name}.mp4"));
        let mut args = args;
        args.push(video.to_str().unwrap());
        common::ffmpeg(&args);
        let case = Case {
            name,
            project: d.join(format!("{name}.retake")),
            out: d.join(format!("{name}-edited.mp4")),
            video,
        };
        let info = common::run(common::retake().arg("info").arg(&case.video));
        assert!(
            info.status.success(),
            "{name}: info: {}",
            common::stderr(&info)
        );
        let mut annotate = common::retake();
        annotate
            .arg("annotate")
            .arg(&case.video)
            .arg("--transcript")
            .arg(&transcript)
            .arg("--out")
            .arg(&case.project);
        let o = common::run(&mut annotate);
        let err = common::stderr(&o);
        assert!(!err.contains("panicked"), "{name}: {err}");
        match expect {
            Expect::Refused(why) => {
                assert_eq!(
                    o.status.code(),
                    Some(1),
                    "{name}: annotate should refuse it: {err}"
                );
                let last = err
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("");
                let file = case.video.file_name().unwrap().to_string_lossy();
                assert!(
                    last.starts_with("retake: error: ") && last.contains(file.as_ref()),
                    "{name}: {last}"
                );
                assert!(
                    last.contains(why),
                    "{name}: the error does not say {why:?}: {last}"
                );
                assert!(
                    !case.project.exists(),
                    "{name}: a refused annotate left a project"
                );
                let stdout = String::from_utf8_lossy(&info.stdout).to_string();
                assert!(
                    stdout.contains("not supported"),
                    "{name}: info does not say so: {stdout}"
                );
                table.push(format!("{name}: refused ({why})"));
            }
            Expect::Edited(check) => {
                assert!(o.status.success(), "{name}: annotate: {err}");
                let r = common::run(&mut common::render_cmd(&case.project, &edit, &case.out));
                assert!(r.status.success(), "{name}: render: {}", common::stderr(&r));
                check(&case);
                table.push(format!("{name}: edited"));
            }
        }
    }
    eprintln!("media kinds:\n  {}", table.join("\n  "));
}
