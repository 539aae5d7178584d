//! Timeline interchange (issue 23, acceptance 4): `retake timeline` of an edit of clip-b
//! (an insertion and a deletion) as OpenTimelineIO, FCPXML 1.8 and CMX3600, read back by the
//! Python `opentimelineio` package (0.18) and its `fcpx_xml` and `cmx_3600` adapters (a venv
//! made by `installer/nle_venv.sh`, run by `make test`): on every track the clips add up to
//! the plan's frames, each source clip's in/out is the plan's source range, and each
//! synthesized clip's media exists, is watermarked (`retake verify`) and lasts the region.
//! The adapters round rates, so the FCPXML is also parsed here for exact rational times on a
//! 30000/1001 variant of the clip. When RETAKE_MEDIA is set (CI) a missing venv fails.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use retake::timeline::plan::RegionKind;

const READER: &str = r#"
import json, sys
import opentimelineio as otio
path, adapter, num, den = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
rate = num / den
kw = {"rate": rate} if adapter == "cmx_3600" else {}
tl = otio.adapters.read_from_file(path, adapter_name=adapter, **kw)
if isinstance(tl, otio.schema.SerializableCollection):
    found = [t for t in tl.find_children(descended_from_type=otio.schema.Timeline)]
    found += [t for t in tl if isinstance(t, otio.schema.Timeline)]
    tl = found[0]
tracks = []
for t in tl.tracks:
    clips = []
    for c in t.find_clips():
        r = c.source_range
        ref = c.media_reference
        clips.append({
            "name": c.name,
            "url": getattr(ref, "target_url", None),
            "start": round(r.start_time.rescaled_to(rate).value),
            "duration": round(r.duration.rescaled_to(rate).value),
            "rate": r.duration.rate,
        })
    tracks.append({"kind": str(t.kind), "clips": clips,
                   "duration": round(t.duration().rescaled_to(rate).value)})
print(json.dumps(tracks))
"#;

fn nle_python() -> Option<PathBuf> {
    let p = std::env::var_os("RETAKE_NLE_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            let cache = std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap()).join(".cache"));
            cache.join("retake/nle-venv")
        })
        .join("bin/python");
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var_os("RETAKE_MEDIA").is_none(),
        "RETAKE_MEDIA is set but the NLE venv is missing ({}); run installer/nle_venv.sh",
        p.display()
    );
    eprintln!("\n*** SKIPPED: no NLE venv at {} ***\n", p.display());
    None
}

/// What a timeline should hold: per clip (synthesized?, media start, length).
fn expected_clips(project: &Path, text: &str) -> (Vec<(bool, u32, usize)>, usize) {
    let plan = common::plan_of(project, text);
    let synthesized = |k: usize| {
        plan.frames[k]
            .region
            .and_then(|r| plan.regions.iter().find(|x| x.id == r))
            .is_some_and(|r| r.kind != RegionKind::Copy)
    };
    let mut out: Vec<(bool, u32, usize)> = Vec::new();
    for k in 0..plan.frames.len() {
        let bg = plan.frames[k].background.0;
        let s = synthesized(k);
        match out.last_mut() {
            Some((true, _, len)) if s && synthesized(k - 1) => *len += 1,
            Some((false, start, len)) if !s && *start + *len as u32 == bg => *len += 1,
            _ => out.push((s, if s { 0 } else { bg }, 1)),
        }
    }
    (out, plan.frames.len())
}

fn timeline(project: &Path, text: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    let t = out.with_extension("txt");
    std::fs::write(&t, text).unwrap();
    let o = common::run(
        common::retake()
            .arg("timeline")
            .arg(project)
            .arg("--transcript")
            .arg(&t)
            .arg("--out")
            .arg(out)
            .args(["--consent", "the speaker, who agreed", "--json"])
            .args(extra),
    );
    assert!(o.status.success(), "timeline: {}", common::stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn read_back(python: &Path, file: &Path, adapter: &str, fps: (u64, u64)) -> serde_json::Value {
    let o = Command::new(python)
        .arg("-c")
        .arg(READER)
        .arg(file)
        .arg(adapter)
        .arg(fps.0.to_string())
        .arg(fps.1.to_string())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{adapter} could not read {}: {}",
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn path_of(url: &str, base: &Path) -> PathBuf {
    let decoded = percent_decode(url.strip_prefix("file://").unwrap_or(url));
    let p = PathBuf::from(decoded);
    if p.is_absolute() {
        p
    } else {
        base.join(p)
    }
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Ok(v) = u8::from_str_radix(&s[i + 1..i + 3], 16) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8(out).unwrap()
}

/// The checks of acceptance 4 on one timeline read back.
fn check_tracks(
    tracks: &serde_json::Value,
    expected: &[(bool, u32, usize)],
    frames: usize,
    source: &Path,
    base: &Path,
    what: &str,
) {
    let tracks = tracks.as_array().unwrap();
    assert!(!tracks.is_empty(), "{what}: no tracks");
    for t in tracks {
        let clips = t["clips"].as_array().unwrap();
        let sum: u64 = clips.iter().map(|c| c["duration"].as_u64().unwrap()).sum();
        assert_eq!(sum as usize, frames, "{what} {}: clip durations", t["kind"]);
        assert_eq!(
            t["duration"].as_u64().unwrap() as usize,
            frames,
            "{what}: track length"
        );
        assert_eq!(
            clips.len(),
            expected.len(),
            "{what} {}: clip count",
            t["kind"]
        );
        for (c, &(synth, start, len)) in clips.iter().zip(expected) {
            assert_eq!(c["duration"].as_u64().unwrap() as usize, len, "{what}: {c}");
            let media = path_of(c["url"].as_str().unwrap(), base);
            if synth {
                assert_eq!(c["start"].as_u64().unwrap(), 0, "{what}: {c}");
                assert!(
                    media.exists(),
                    "{what}: region media {} missing",
                    media.display()
                );
                let info = retake::engine::media::probe(&media).unwrap();
                assert_eq!(info.frames as usize, len, "{what}: region length");
            } else {
                assert_eq!(
                    c["start"].as_u64().unwrap(),
                    u64::from(start),
                    "{what}: {c}"
                );
                assert_eq!(
                    std::fs::canonicalize(&media).unwrap(),
                    std::fs::canonicalize(source).unwrap(),
                    "{what}: source clip media"
                );
            }
        }
    }
}

fn one_insertion_one_deletion(text: &str) -> String {
    let mut words: Vec<&str> = text.split_whitespace().collect();
    let n = words.len();
    words.drain(n * 3 / 4..n * 3 / 4 + 2);
    words.insert(n / 3, "really");
    words.join(" ")
}

#[test]
fn otio_fcpxml_and_edl_read_back_with_the_plans_clips() {
    let Some(python) = nle_python() else { return };
    let Some(source) = common::clip("clip-b.mp4") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let project = common::annotated("clip-b.mp4", dir.path()).unwrap();
    let text =
        one_insertion_one_deletion(&common::media_text("clip-b.transcript.auto.txt").unwrap());
    let (expected, frames) = expected_clips(&project, &text);
    let synthesized = expected.iter().filter(|c| c.0).count();
    assert!(
        synthesized >= 2 && expected.len() - synthesized >= 2,
        "an insertion and a deletion: {expected:?}"
    );
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    for (format, adapter) in [
        ("otio", "otio_json"),
        ("fcpxml", "fcpx_xml"),
        ("edl", "cmx_3600"),
    ] {
        let file = out.join(format!("edit.{format}"));
        let summary = timeline(&project, &text, &file, &[]);
        assert_eq!(summary["frames"].as_u64().unwrap() as usize, frames);
        let tracks = read_back(&python, &file, adapter, (30, 1));
        eprintln!(
            "{format}: {} tracks, {} clips each",
            tracks.as_array().unwrap().len(),
            expected.len()
        );
        check_tracks(&tracks, &expected, frames, &source, &out, format);
        // Region media: watermarked, with provenance.
        for r in summary["regions"].as_array().unwrap() {
            let r = PathBuf::from(r.as_str().unwrap());
            let v = common::run(common::retake().arg("verify").arg(&r).arg("--json"));
            let v: serde_json::Value = serde_json::from_slice(&v.stdout).unwrap();
            assert_eq!(v["watermarked"], true, "{}", r.display());
            assert_eq!(v["c2pa"]["valid"], true, "signed: {}", v["c2pa"]);
            assert!(r.with_extension("provenance.json").exists());
        }
    }
    // --relative: the timeline and its media folder move together.
    let file = out.join("moved.otio");
    timeline(&project, &text, &file, &["--relative"]);
    let body = std::fs::read_to_string(&file).unwrap();
    assert!(!body.contains("file://"), "relative references only");
    let tracks = read_back(&python, &file, "otio_json", (30, 1));
    check_tracks(&tracks, &expected, frames, &source, &out, "otio --relative");
}

/// Every `name="…s"` time attribute of an FCPXML in frames of `fps` (it must be a whole number).
fn fcpxml_frames(xml: &str, attr: &str, fps: (u64, u64)) -> Vec<u64> {
    let key = format!(" {attr}=\"");
    xml.match_indices(&key)
        .map(|(i, _)| {
            let rest = &xml[i + key.len()..];
            let v = &rest[..rest.find('"').unwrap()];
            let v = v.strip_suffix('s').unwrap();
            let (n, d) = v.split_once('/').unwrap_or((v, "1"));
            let (n, d): (u64, u64) = (n.parse().unwrap(), d.parse().unwrap());
            // frames = n/d seconds × num/den frames per second.
            let (num, den) = (n * fps.0, d * fps.1);
            assert_eq!(
                num % den,
                0,
                "{attr}=\"{v}s\" is not a whole frame at {}/{}",
                fps.0,
                fps.1
            );
            num / den
        })
        .collect()
}

#[test]
fn ntsc_rates_are_exact_in_fcpxml_and_otio() {
    let Some(python) = nle_python() else { return };
    let Some(b) = common::clip("clip-b.mp4") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let ntsc = dir.path().join("b-ntsc.mp4");
    common::ffmpeg(&[
        "-v",
        "error",
        "-y",
        "-i",
        b.to_str().unwrap(),
        "-vf",
        "fps=30000/1001",
        "-c:v",
        "libx264",
        "-crf",
        "18",
        "-c:a",
        "copy",
        ntsc.to_str().unwrap(),
    ]);
    let text = common::media_text("clip-b.transcript.auto.txt").unwrap();
    let project = common::annotate_video(&ntsc, &text, dir.path(), "n");
    let edit = one_insertion_one_deletion(&text);
    let (expected, frames) = expected_clips(&project, &edit);
    let file = dir.path().join("n.fcpxml");
    timeline(&project, &edit, &file, &[]);
    let xml = std::fs::read_to_string(&file).unwrap();
    assert!(xml.contains("frameDuration=\"1001/30000s\""), "{xml}");
    let fps = (30000, 1001);
    let offsets = fcpxml_frames(&xml, "offset", fps);
    let durations = fcpxml_frames(&xml, "duration", fps);
    let starts = fcpxml_frames(&xml, "start", fps);
    // offsets tile the output exactly: each clip starts where the previous ended.
    let clip_durations = &durations[durations.len() - expected.len()..];
    let mut at = 0;
    for (o, d) in offsets.iter().zip(clip_durations) {
        assert_eq!(*o, at);
        at += d;
    }
    assert_eq!(at as usize, frames);
    let clip_starts = &starts[starts.len() - expected.len()..];
    for ((synth, start, _), s) in expected.iter().zip(clip_starts) {
        if !synth {
            assert_eq!(*s, u64::from(*start));
        }
    }
    // The fcpx_xml adapter reads it (its float rate loses a frame over 29 s, so its sums are
    // not checked here; the exact times are, above).
    let tracks = read_back(&python, &file, "fcpx_xml", fps);
    assert_eq!(
        tracks[0]["clips"].as_array().unwrap().len(),
        expected.len(),
        "{tracks}"
    );

    let file = dir.path().join("n.otio");
    timeline(&project, &edit, &file, &[]);
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    assert_eq!(v["metadata"]["retake"]["rate"], "30000/1001");
    let rate = v["tracks"]["children"][0]["children"][0]["source_range"]["duration"]["rate"]
        .as_f64()
        .unwrap();
    assert_eq!(rate, 30000.0 / 1001.0);
    let tracks = read_back(&python, &file, "otio_json", fps);
    check_tracks(&tracks, &expected, frames, &ntsc, dir.path(), "ntsc otio");
}
