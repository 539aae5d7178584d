//! Smart rendering (issue 23, acceptance 2, 3 and 5) on the real clips: a one-word insertion
//! before the middle word is exported by copying the unedited GOPs and re-encoding the rest.
//! Each output decodes without one FFmpeg error; its frame count and duration are the plan's;
//! every copied frame decodes bit-identical to the source frame the plan shows there, and every
//! re-encoded frame that is not synthesized is that source frame within encoding loss; the
//! audio is copied where unedited (the source's decoded samples exactly) and encoded around
//! each edit, every join within the grid shift (< half an audio frame) of the full re-encode's
//! timing; `retake verify` finds the synthesized seconds and nothing in the copies.
//! H.264 (clip-b, keyframes every 250 frames), HEVC with open GOPs (clip-a, CRA keyframes with
//! leading pictures), one keyframe (clip-c: re-encoded whole, with a note), MPEG-1 (clip-e:
//! the old path, with a note), the unedited render (a stream copy) and a stream-copied trim
//! that starts mid-GOP. Speed is `make bench` (`smart_export_speed`, ignored here).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use retake::engine::media::{AudioReader, VideoFrame, VideoReader};
use retake::engine::project::Project;

/// The clip's automatic transcript with "really" inserted before its middle word.
fn one_word_insertion(text: &str) -> String {
    let words = text.split_whitespace().count();
    insertion_at(text, words / 2)
}

/// `text` with "really" inserted before word `at`.
fn insertion_at(text: &str, at: usize) -> String {
    let mut words: Vec<&str> = text.split_whitespace().collect();
    words.insert(at.min(words.len()), "really");
    words.join(" ")
}

/// `retake --render --json` of `text`; the summary.
fn render(project: &Path, text: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    common::xdg_runtime();
    let t = out.with_extension("txt");
    std::fs::write(&t, text).unwrap();
    let o = common::run(
        common::render_cmd(project, &t, out)
            .arg("--json")
            .args(extra),
    );
    assert!(
        o.status.success(),
        "render {}: {}",
        out.display(),
        common::stderr(&o)
    );
    eprintln!(
        "{}",
        common::stderr(&o)
            .lines()
            .filter(|l| !l.contains('%'))
            .collect::<Vec<_>>()
            .join("\n")
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// FFmpeg's complaints when decoding all of `path` (empty when it is valid).
fn decode_errors(path: &Path) -> String {
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-f", "null", "-"])
        .output()
        .unwrap();
    assert!(o.status.success(), "ffmpeg failed on {}", path.display());
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The digest of every frame of `path`, in order (frames are not kept: 1080p clips are GBs).
fn digests_of(path: &Path) -> Vec<u64> {
    let mut r = VideoReader::open(path).unwrap();
    let mut out = Vec::new();
    while let Some((_, f)) = r.next_frame().unwrap() {
        out.push(common::frame_digest(&f));
    }
    out
}

/// The source frame each output frame of the edit shows.
fn plan_backgrounds(project: &Path, text: &str) -> Vec<u32> {
    let plan = common::plan_of(project, text);
    plan.frames.iter().map(|f| f.background.0).collect()
}

fn ranges(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| [r[0].as_f64().unwrap(), r[1].as_f64().unwrap()])
        .collect()
}

fn frame_ranges(secs: &[[f64; 2]], fps: f64) -> Vec<std::ops::Range<usize>> {
    secs.iter()
        .map(|r| (r[0] * fps).round() as usize..(r[1] * fps).round() as usize)
        .collect()
}

fn overlap(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let mut s = 0.0;
    for x in a {
        for y in b {
            s += (x[1].min(y[1]) - x[0].max(y[0])).max(0.0);
        }
    }
    s
}

fn verify(path: &Path) -> serde_json::Value {
    let o = common::run(common::retake().arg("verify").arg(path).arg("--json"));
    assert!(o.status.success(), "verify: {}", common::stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The audio of `path` at its own rate: (interleaved samples, channels).
fn audio(path: &Path) -> (Vec<f32>, usize) {
    let a = AudioReader::open(path, None, None)
        .unwrap()
        .expect("an audio track")
        .read_all()
        .unwrap();
    (a.data, a.channels as usize)
}

fn mono(x: &[f32], ch: usize) -> Vec<f32> {
    x.chunks_exact(ch)
        .map(|f| f.iter().sum::<f32>() / ch as f32)
        .collect()
}

/// The lag (samples, within ±`max_lag`) of `b` against `a` over `a[at..at + len]` that
/// maximizes their correlation, and that correlation (normalized); `None` in silence.
fn lag_at(a: &[f32], b: &[f32], at: usize, len: usize, max_lag: i64) -> Option<(i64, f64)> {
    let at = at.max(max_lag as usize);
    if at + len + max_lag as usize > a.len().min(b.len()) {
        return None;
    }
    let energy = |x: &[f32]| x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>();
    let ea = energy(&a[at..at + len]);
    if ea < 1e-3 * len as f64 * 1e-3 {
        return None;
    }
    let mut best = (0i64, f64::MIN);
    for lag in -max_lag..=max_lag {
        let s = (at as i64 + lag) as usize;
        let acc: f64 = a[at..at + len]
            .iter()
            .zip(&b[s..s + len])
            .map(|(x, y)| *x as f64 * *y as f64)
            .sum();
        let r = acc / (ea * energy(&b[s..s + len])).sqrt().max(1e-12);
        if r > best.1 {
            best = (lag, r);
        }
    }
    Some(best)
}

/// The sound of a smart export: copied where unedited, and there the source's own
/// decoded samples exactly; every join and every encoded piece within the report's
/// grid shift (under half an audio frame) of the full re-encode's timing, which is the
/// plan's; the length the plan's within one packet.
fn check_audio(
    clip: &str,
    video: &Path,
    out: &Path,
    summary: &serde_json::Value,
    project: &Path,
    text: &str,
    dir: &Path,
) {
    let au = &summary["video"]["audio"];
    assert!(au["note"].is_null(), "{clip}: audio not copied: {au}");
    let runs: Vec<[i64; 3]> = au["copied_runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let v: Vec<i64> = r
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_i64().unwrap())
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    assert!(!runs.is_empty(), "{clip}: {au}");
    let full = dir.join("full.mp4");
    let full_summary = render(project, text, &full, &["--reencode-all"]);
    assert_eq!(full_summary["video"]["mode"], "full");
    let ((a, ch), (b, _), (src, _)) = (audio(out), audio(&full), audio(video));
    let info = retake::engine::media::probe(out).unwrap();
    let rate = info.audio.as_ref().unwrap().sample_rate as f64;
    let packet = if info.audio.as_ref().unwrap().codec.contains("mp3") {
        1152
    } else {
        1024
    };
    assert!(
        (a.len() / ch).abs_diff(b.len() / ch) <= packet,
        "{clip}: audio {} samples against the plan's {}",
        a.len() / ch,
        b.len() / ch
    );
    // Copied stretches (but their first packet, which overlaps an encoded one) are the
    // source's decoded samples: bit for bit but for AAC's noise substitution, whose random
    // generator runs on from the encoded packets (differences around 1e-6).
    let (mut exact, mut checked_samples) = (0usize, 0usize);
    let mut worst_snr = f64::INFINITY;
    for &[o0, o1, s0] in &runs {
        let from = (o0 + packet as i64).max(0);
        let to = (o1 - packet as i64).min((a.len() / ch) as i64);
        let (mut signal, mut noise) = (0f64, 0f64);
        for i in from..to {
            let s = i - o0 + s0;
            for c in 0..ch {
                let (x, y) = (a[i as usize * ch + c], src[s as usize * ch + c]);
                signal += (y as f64).powi(2);
                noise += (x as f64 - y as f64).powi(2);
                exact += usize::from(x == y);
                checked_samples += 1;
            }
        }
        if to > from {
            worst_snr = worst_snr.min(10.0 * (signal / noise.max(1e-30)).log10());
        }
    }
    assert!(
        worst_snr >= 50.0,
        "{clip}: a copied audio stretch is only {worst_snr:.1} dB from the source's"
    );
    // Every join and the middle of every encoded piece: timed as the plan says (a window
    // across a join holds two shifts, so its best correlation is lower than 1).
    let max_shift = (au["max_shift_ms"].as_f64().unwrap() * rate / 1000.0).ceil() as i64;
    assert!(max_shift <= packet as i64 / 2, "{clip}: {au}");
    let (ma, mb) = (mono(&a, ch), mono(&b, ch));
    let mut points: Vec<f64> = Vec::new();
    for r in ranges(&au["encoded_ranges"]) {
        points.extend([r[0], (r[0] + r[1]) / 2.0, r[1]]);
    }
    let window = (0.1 * rate) as usize;
    let mut checked = 0;
    for t in points {
        let at = ((t * rate) as usize).saturating_sub(window / 2);
        let Some((lag, r)) = lag_at(&mb, &ma, at, window, packet as i64) else {
            continue;
        };
        assert!(
            lag.abs() <= max_shift + 2 && r > 0.5,
            "{clip}: at {t:.3} s the audio is {lag} samples off the plan (correlation {r:.3}; grid shift ≤ {max_shift})"
        );
        checked += 1;
    }
    eprintln!(
        "{clip}: audio {:.2} s copied ({exact} of {checked_samples} samples bit-exact, ≥ {worst_snr:.1} dB), {:.2} s encoded; {checked} joins within {max_shift} samples of the plan",
        au["copied_s"].as_f64().unwrap(),
        au["encoded_s"].as_f64().unwrap()
    );
    assert!(exact > 0 && checked > 0, "{clip}: nothing checked");
}

/// Everything acceptance 2 and 3 ask of a smart-rendered one-word insertion in `clip`.
fn check_smart_insertion(clip: &str, max_reencoded_s: f64) {
    let Some(video) = common::clip(clip) else {
        eprintln!("{clip} missing; skipped");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let project = common::annotated(clip, dir.path()).unwrap();
    let stem = clip.split('.').next().unwrap();
    let text = common::media_text(&format!("{stem}.transcript.auto.txt")).unwrap();
    check_insertion_in(clip, &video, &project, &text, dir.path(), max_reencoded_s);
}

/// [`check_smart_insertion`] of `video` (annotated as `project` with `transcript`).
fn check_insertion_in(
    clip: &str,
    video: &Path,
    project: &Path,
    transcript: &str,
    dir: &Path,
    max_reencoded_s: f64,
) {
    let (video, project) = (video.to_path_buf(), project.to_path_buf());
    let text = one_word_insertion(transcript);
    let out = dir.join("smart.mp4");
    let summary = render(&project, &text, &out, &[]);
    let v = &summary["video"];
    assert_eq!(v["mode"], "smart", "{clip}: {v}");
    let fps = retake::engine::media::probe(&video).unwrap().fps;
    let frames = summary["frames"].as_u64().unwrap() as usize;
    let (copied_s, reencoded_s) = (
        v["copied_s"].as_f64().unwrap(),
        v["reencoded_s"].as_f64().unwrap(),
    );
    assert_eq!(summary["copied_s"], v["copied_s"]);
    assert!((copied_s + reencoded_s - frames as f64 / fps).abs() < 1e-6);
    assert!(
        copied_s > 0.0 && reencoded_s <= max_reencoded_s,
        "{clip}: {v}"
    );

    // Valid, the plan's length.
    let errors = decode_errors(&out);
    assert!(errors.is_empty(), "{clip}: ffmpeg says\n{errors}");
    let info = retake::engine::media::probe(&out).unwrap();
    assert_eq!(info.frames as usize, frames, "{clip}: frames");
    assert!((info.video_duration_s - frames as f64 / fps).abs() < 1e-6);

    // Copied frames bit-exact; re-encoded unsynthesized frames the right source frames.
    let shown = plan_backgrounds(&project, &text);
    assert_eq!(shown.len(), frames);
    let got = digests_of(&out);
    let source = digests_of(&video);
    assert_eq!(got.len(), frames);
    let copied = frame_ranges(&ranges(&v["copied_ranges"]), fps);
    let mut exact = 0;
    for r in &copied {
        for k in r.clone() {
            assert_eq!(
                got[k], source[shown[k] as usize],
                "{clip}: copied output frame {k} is not source frame {}",
                shown[k]
            );
            exact += 1;
        }
    }
    let synthetic = ranges(&summary["synthetic_ranges"]);
    let synth_frames = frame_ranges(&synthetic, fps);
    let reencoded = frame_ranges(&ranges(&v["reencoded_ranges"]), fps);
    let mut worst = f64::INFINITY;
    let (mut outs, mut sources) = (
        VideoReader::open(&out).unwrap(),
        VideoReader::open(&video).unwrap(),
    );
    for k in reencoded.into_iter().flatten() {
        if synth_frames.iter().any(|s| s.contains(&k)) {
            continue;
        }
        let (a, b): (VideoFrame, VideoFrame) = (
            outs.frame_at(k as u32).unwrap(),
            sources.frame_at(shown[k]).unwrap(),
        );
        let (sse, n) = common::psnr_sse(&a, &b);
        worst = worst.min(common::psnr_from(sse, n));
    }
    eprintln!("{clip}: {exact} copied frames bit-exact; re-encoded source frames ≥ {worst:.1} dB");
    assert!(
        worst >= 35.0,
        "{clip}: a re-encoded frame at {worst:.1} dB: the wrong frame?"
    );

    check_audio(clip, &video, &out, &summary, &project, &text, dir);

    // The mark: every synthesized second found, nothing in the copied parts.
    let found = ranges(&verify(&out)["synthetic_ranges"]);
    let total: f64 = synthetic.iter().map(|r| r[1] - r[0]).sum();
    let hit = overlap(&synthetic, &found);
    let in_copies = overlap(&ranges(&v["copied_ranges"]), &found);
    eprintln!(
        "{clip}: verify found {hit:.2} of {total:.2} synthesized s; {in_copies:.2} s in copies"
    );
    assert!(
        hit >= 0.99 * total,
        "{clip}: {hit:.2} of {total:.2} s found"
    );
    assert!(
        in_copies <= 0.1,
        "{clip}: {in_copies:.2} s of marks found in copied frames"
    );
}

#[test]
fn h264_insertion_copies_unedited_gops_bit_exact() {
    // clip-b: 30 s, keyframes every 250 frames (8.3 s): at most two GOPs re-encoded.
    check_smart_insertion("clip-b.mp4", 2.0 * 250.0 / 30.0 + 0.5);
}

/// MP3 audio (MPEG-1 Layer III with a bit reservoir, as LAME writes it): clip-b with its
/// sound re-encoded so. The first frame copied after each encoded piece is rebuilt to stand
/// alone; the copies stay bit-exact.
#[test]
fn mp3_audio_is_copied_across_its_bit_reservoir() {
    let Some(b) = common::clip("clip-b.mp4") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("clip-b-mp3.mp4");
    common::ffmpeg(&[
        "-i",
        b.to_str().unwrap(),
        "-c:v",
        "copy",
        "-c:a",
        "libmp3lame",
        "-b:a",
        "128k",
        "-ar",
        "44100",
        "-ac",
        "2",
        video.to_str().unwrap(),
    ]);
    let text = common::media_text("clip-b.transcript.auto.txt").unwrap();
    let project = common::annotate_video(&video, &text, dir.path(), "clip-b-mp3");
    check_insertion_in(
        "clip-b (MP3)",
        &video,
        &project,
        &text,
        dir.path(),
        2.0 * 250.0 / 30.0 + 0.5,
    );
}

#[test]
fn hevc_open_gop_insertion_copies_around_cra_keyframes() {
    // clip-a: 20 s 1080x1920 HEVC, CRA keyframes every 250 frames with a leading picture.
    check_smart_insertion("clip-a.mp4", 2.0 * 250.0 / 30.0 + 0.5);
}

#[test]
fn sources_that_cannot_be_copied_are_re_encoded_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    for (clip, why) in [
        ("clip-c.mp4", "no whole GOP"),
        ("clip-e.mpg", "not H.264 or HEVC"),
    ] {
        let Some(project) = common::annotated(clip, dir.path()) else {
            continue;
        };
        let stem = clip.split('.').next().unwrap();
        let text = one_word_insertion(
            &common::media_text(&format!("{stem}.transcript.auto.txt")).unwrap(),
        );
        let out = dir.path().join(format!("{stem}.mp4"));
        let s = render(&project, &text, &out, &[]);
        assert_eq!(s["video"]["mode"], "full", "{clip}");
        let note = s["video"]["note"].as_str().unwrap();
        assert!(note.contains(why), "{clip}: {note}");
        assert_eq!(s["copied_s"], 0.0);
        assert!(decode_errors(&out).is_empty());
        assert_eq!(
            retake::engine::media::probe(&out).unwrap().frames as u64,
            s["frames"].as_u64().unwrap()
        );
    }
}

/// The unedited render of `video` annotated in `dir`: output path and summary.
fn unedited(clip_path: &Path, text: &str, dir: &Path, name: &str) -> (PathBuf, serde_json::Value) {
    let project = common::annotate_video(clip_path, text, dir, name);
    let text = Project::open(&project)
        .unwrap()
        .transcript
        .words
        .iter()
        .map(|w| w.text.clone())
        .collect::<Vec<_>>()
        .join(" ");
    let out = dir.join(format!("{name}.mp4"));
    let s = render(&project, &text, &out, &[]);
    (out, s)
}

#[test]
fn an_unedited_render_is_a_stream_copy_even_of_a_trim_starting_mid_gop() {
    let (Some(b), Some(f)) = (common::clip("clip-b.mp4"), common::clip("clip-f.mp4")) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let text = common::media_text("clip-b.transcript.auto.txt").unwrap();
    let (out, s) = unedited(&b, &text, dir.path(), "b");
    assert_eq!(s["video"]["mode"], "smart");
    assert_eq!(s["reencoded_s"], 0.0, "{s}");
    assert!(decode_errors(&out).is_empty());
    assert_eq!(
        digests_of(&out),
        digests_of(&b),
        "a stream copy is bit-exact"
    );
    // Its sound is the source's packets: the same samples (the last packet plays out whole).
    let ((got, _), (want, ch)) = (audio(&out), audio(&b));
    assert!(got.len() >= want.len() && got.len() - want.len() <= 1024 * ch);
    assert!(
        got[..want.len()] == want[..],
        "the copied audio decodes differently"
    );

    // A lossless trim whose first shown frame is not a keyframe (the pre-roll is marked
    // discard): the frames up to the first keyframe are re-encoded, the rest copied.
    let trimmed = dir.path().join("trimmed.mp4");
    common::ffmpeg(&[
        "-v",
        "error",
        "-y",
        "-ss",
        "3.3",
        "-i",
        f.to_str().unwrap(),
        "-t",
        "20",
        "-c",
        "copy",
        trimmed.to_str().unwrap(),
    ]);
    let text = common::media_text("clip-f.transcript.auto.txt").unwrap();
    let words: Vec<&str> = text.split_whitespace().collect();
    let (out, s) = unedited(&trimmed, &words[8..60].join(" "), dir.path(), "trim");
    let v = &s["video"];
    assert_eq!(v["mode"], "smart", "{s}");
    let re = v["reencoded_s"].as_f64().unwrap();
    assert!(re > 0.0 && re <= 10.0, "{s}");
    let errors = decode_errors(&out);
    assert!(errors.is_empty(), "trimmed: {errors}");
    let (got, want) = (digests_of(&out), digests_of(&trimmed));
    assert_eq!(got.len(), want.len());
    let fps = retake::engine::media::probe(&trimmed).unwrap().fps;
    for r in frame_ranges(&ranges(&v["copied_ranges"]), fps) {
        for k in r {
            assert_eq!(got[k], want[k], "frame {k}");
        }
    }
}

/// Seconds `cmd` took (it must succeed), and what it printed on stderr.
fn timed_with(cmd: &mut Command) -> (f64, String) {
    let t = std::time::Instant::now();
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    (t.elapsed().as_secs_f64(), common::stderr(&o))
}

/// Seconds `cmd` took (it must succeed).
fn timed(cmd: &mut Command) -> f64 {
    timed_with(cmd).0
}

/// One-word insertion before the middle word exported with smart rendering against
/// `ffmpeg -c:v libx264 -preset medium -crf 18 -c:a aac` of the whole clip, in the same run.
fn speed_case(name: &str, video: &Path, text: &str, at: usize, dir: &Path) -> (f64, f64) {
    let project = common::annotate_video(video, text, dir, name);
    let edited = dir.join(format!("{name}-edit.txt"));
    std::fs::write(&edited, insertion_at(text, at)).unwrap();
    common::xdg_runtime();
    let out = dir.join(format!("{name}-smart.mp4"));
    let (smart, said) = timed_with(&mut common::render_cmd(&project, &edited, &out));
    // The stage times and what was copied.
    for line in said.lines().filter(|l| {
        l.starts_with("render: wrote")
            || l.starts_with("render: video")
            || (l.starts_with("render: audio") && l.contains("copied"))
    }) {
        eprintln!("{name}: {}", line.rsplit("); ").next().unwrap_or(line));
    }
    let baseline = timed(
        Command::new("ffmpeg")
            .args(["-v", "error", "-y", "-i"])
            .arg(video)
            .args([
                "-c:v", "libx264", "-preset", "medium", "-crf", "18", "-c:a", "aac",
            ])
            .arg(dir.join(format!("{name}-ffmpeg.mp4"))),
    );
    let o = common::run(common::retake().arg("info").arg(&out).arg("--json"));
    assert!(o.status.success());
    eprintln!(
        "{name}: smart export {smart:.2} s, ffmpeg libx264 medium CRF 18 of the whole clip {baseline:.2} s, ratio {:.3}",
        smart / baseline
    );
    (smart, baseline)
}

/// `make bench`: acceptance 1 of issue 23 (times printed, not asserted).
#[test]
#[ignore = "benchmark: make bench"]
fn smart_export_speed() {
    let (Some(f), Some(a)) = (common::clip("clip-f.mp4"), common::clip("clip-a.mp4")) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let f_text = common::media_text("clip-f.transcript.auto.txt").unwrap();
    let a_text = common::media_text("clip-a.transcript.auto.txt").unwrap();
    let middle = |t: &str| t.split_whitespace().count() / 2;
    let (f_smart, _) = speed_case("clip-f", &f, &f_text, middle(&f_text), dir.path());
    speed_case("clip-a", &a, &a_text, middle(&a_text), dir.path());
    // The same edit in the long video: before clip-f's middle word, in the fifth of its
    // eight copies (so the edit is mid-video and its surroundings are the 71-s case's).
    let (long, long_text) = common::repeated_clip(&f, &f_text, 8, dir.path());
    let per_copy = f_text.split_whitespace().count();
    let at = 4 * per_copy + middle(&f_text);
    let (long_smart, _) = speed_case("clip-f-8x", &long, &long_text, at, dir.path());
    eprintln!(
        "clip-f 8x (9.5 min): smart export {long_smart:.2} s against {f_smart:.2} s for the 71 s clip ({:.2}x for 8x the length)",
        long_smart / f_smart
    );
}
