//! Issue #25 acceptance 1: `retake eval PROJECT --leave-one-out [--fraction F] [--json]` on
//! clip-a (20 s; annotating it takes most of this test's time, each evaluation under a
//! second in release): the JSON report's shape, the planned mouth following the real one,
//! seams no rougher than the footage, a smaller corpus measurably worse, and clear refusals.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

/// clip-a annotated once for all tests of this file.
fn clip_a() -> Option<&'static Path> {
    static P: OnceLock<Option<PathBuf>> = OnceLock::new();
    P.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        common::annotated("clip-a.mp4", &dir)
    })
    .as_deref()
}

/// `retake eval PROJECT --leave-one-out --json` with `extra` arguments, parsed.
fn report(project: &Path, extra: &[&str]) -> Value {
    let o = common::run(
        common::retake()
            .arg("eval")
            .arg(project)
            .args(["--leave-one-out", "--json"])
            .args(extra),
    );
    assert!(o.status.success(), "eval failed: {}", common::stderr(&o));
    serde_json::from_slice(&o.stdout).expect("the report is JSON")
}

fn full_report() -> Option<&'static Value> {
    static R: OnceLock<Option<Value>> = OnceLock::new();
    R.get_or_init(|| clip_a().map(|p| report(p, &[]))).as_ref()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// The report has the documented fields, the totals are the sentences' (frame-weighted).
fn check_shape(v: &Value, fraction: f64) {
    for k in ["r", "mae", "seam_ratio", "frames", "fraction", "sentences"] {
        assert!(v.get(k).is_some(), "the report lacks {k}: {v}");
    }
    assert_eq!(num(v, "fraction"), fraction);
    let sentences = v["sentences"].as_array().expect("sentences is a list");
    assert!(!sentences.is_empty());
    let (mut frames, mut r_sum, mut abs_sum, mut last_end) = (0u64, 0.0, 0.0, f64::MIN);
    for s in sentences {
        for k in ["text", "frames", "r", "mae", "start_s", "end_s"] {
            assert!(s.get(k).is_some(), "a sentence lacks {k}: {s}");
        }
        assert!(!s["text"].as_str().unwrap().is_empty());
        let n = s["frames"].as_u64().unwrap();
        assert!(n >= 5, "{s}");
        let (r, mae) = (num(s, "r"), num(s, "mae"));
        assert!((-1.0..=1.0).contains(&r) && mae >= 0.0, "{s}");
        let (a, b) = (num(s, "start_s"), num(s, "end_s"));
        assert!(a < b && a >= last_end, "sentences in source order: {s}");
        last_end = b;
        frames += n;
        r_sum += r * n as f64;
        abs_sum += mae * n as f64;
    }
    assert_eq!(v["frames"].as_u64().unwrap(), frames);
    assert!((num(v, "r") - r_sum / frames as f64).abs() < 1e-9);
    assert!((num(v, "mae") - abs_sum / frames as f64).abs() < 1e-9);
    assert!(num(v, "seam_ratio") > 0.0);
}

/// The whole corpus. Measured (the method of `tests/plan.rs`'s leave-one-out test,
/// which now calls the same engine function): r 0.644 over 523 frames of 5 sentences, mae
/// 0.0278 (mean real opening 0.077), seam ratio 0.562 (before the mouth model's ridge
/// penalty was chosen by cross-validation and its weight raised to 0.7: 0.619, 0.0293,
/// 0.799). Issue 25 asks r ≥ 0.65, which the footage alone does not meet (the prior of
/// other speakers does, see below); this holds 0.62, the measured value less a margin for
/// the run-to-run noise of the parallel fit.
#[test]
fn leave_one_out_json_report_on_clip_a() {
    let Some(v) = full_report() else { return };
    check_shape(v, 1.0);
    let r = num(v, "r");
    eprintln!(
        "clip-a leave-one-out: r {r:.3}, mae {:.4}, seam ratio {:.3}, {} frames",
        num(v, "mae"),
        num(v, "seam_ratio"),
        v["frames"]
    );
    assert!(
        r >= 0.62,
        "planned mouth follows the real one too little: r {r:.3} < 0.62"
    );
    let seams = num(v, "seam_ratio");
    assert!(
        seams <= 1.0,
        "seams rougher than the footage: p99 ratio {seams:.3} > 1"
    );
}

/// Issue 25 acceptance 1's floor on clip-a (r ≥ 0.65), met with a speaker-independent
/// prior (`--prior-from`, `blend/mouth_prior.rs`): the mouth model pulled towards one fitted
/// on four other speakers (clips b, c, d and f; their deformations, not their δ) instead
/// of towards zero. Measured: r 0.644 alone → 0.690 with the prior (median 0.687), seam
/// ratio 0.594; with clip-e as a fifth speaker 0.690 too. The test holds 0.65 (the issue's
/// floor) and a gain of 0.02 over the run without a prior; it names the recordings the
/// prior came from in the report.
#[test]
fn a_prior_from_other_speakers_lifts_clip_a_over_the_floor() {
    let (Some(p), Some(alone)) = (clip_a(), full_report()) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap().keep();
    let mut args: Vec<String> = Vec::new();
    for clip in ["clip-b.mp4", "clip-c.mp4", "clip-d.mp4", "clip-f.mp4"] {
        let Some(other) = common::annotated(clip, &dir) else {
            return;
        };
        args.push("--prior-from".into());
        args.push(other.display().to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let v = report(p, &args);
    prior_file_and_installed_prior(p, &args[..], num(&v, "r"));
    check_shape(&v, 1.0);
    let (with, without) = (num(&v, "r"), num(alone, "r"));
    let sources = v["mouth_prior"]["sources"]
        .as_array()
        .expect("the prior is reported");
    assert_eq!(sources.len(), 4, "{}", v["mouth_prior"]);
    assert!(
        num(&v["mouth_prior"], "frames") > 1000.0,
        "{}",
        v["mouth_prior"]
    );
    eprintln!(
        "clip-a leave-one-out r: alone {without:.3}, with the prior of 4 other speakers {with:.3} (seam ratio {:.3})",
        num(&v, "seam_ratio")
    );
    assert!(with >= 0.65, "r {with:.3} < 0.65 with the prior");
    assert!(
        with > without + 0.02,
        "the prior should help clip-a's 20 s: r {with:.3} with it, {without:.3} alone"
    );
    assert!(num(&v, "seam_ratio") <= 1.0);
    // The same video as its own prior is refused (it would see the held-out sentences).
    let o = common::run(
        common::retake()
            .arg("eval")
            .arg(p)
            .args(["--leave-one-out", "--prior-from"])
            .arg(p),
    );
    let err = common::stderr(&o);
    assert!(
        !o.status.success(),
        "its own project was accepted as a prior"
    );
    assert!(err.contains("same video"), "{err}");
}

/// The same prior saved by `retake mouth-prior -o FILE` gives the same leave-one-out r as
/// `--prior-from` (`r_from`), and installed (`--install`, under a temporary XDG_DATA_HOME)
/// it shapes `retake plan`'s new word (the plan says so on stderr) and is recorded in a
/// render's provenance; a file that is not a prior is refused naming it.
fn prior_file_and_installed_prior(project: &Path, prior_from: &[&str], r_from: f64) {
    let projects: Vec<&str> = prior_from
        .iter()
        .copied()
        .filter(|a| *a != "--prior-from")
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("prior.bin");
    let o = common::run(
        common::retake()
            .arg("mouth-prior")
            .args(&projects)
            .arg("-o")
            .arg(&file),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v = report(project, &["--mouth-prior", file.to_str().unwrap()]);
    let r = num(&v, "r");
    assert!(
        (r - r_from).abs() < 0.005,
        "from the file {r:.4}, fitted {r_from:.4}"
    );
    let bad = tmp.path().join("bad.bin");
    std::fs::write(&bad, b"not a prior").unwrap();
    let o = common::run(
        common::retake()
            .arg("eval")
            .arg(project)
            .args(["--leave-one-out", "--mouth-prior"])
            .arg(&bad),
    );
    let err = common::stderr(&o);
    assert!(
        !o.status.success() && err.contains("bad.bin") && err.contains("not a retake mouth prior"),
        "{err}"
    );

    // Installed: `retake plan` of a one-word insertion, with and without it.
    let text =
        std::fs::read_to_string(common::clip("clip-a.transcript.auto.txt").unwrap()).unwrap();
    let mut words: Vec<&str> = text.split_whitespace().collect();
    words.insert(5, "really");
    let edited = tmp.path().join("edited.txt");
    std::fs::write(&edited, words.join(" ")).unwrap();
    let plan = |data: &Path| {
        let o = common::run(
            common::retake()
                .env("XDG_DATA_HOME", data)
                .arg("plan")
                .arg(project)
                .arg("--transcript")
                .arg(&edited)
                .arg("--json"),
        );
        assert!(o.status.success(), "{}", common::stderr(&o));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        let frames: Vec<Value> = v["frames"].as_array().unwrap().clone();
        (frames, common::stderr(&o))
    };
    let (empty, with) = (tmp.path().join("empty"), tmp.path().join("data"));
    std::fs::create_dir_all(&empty).unwrap();
    let o = common::run(
        common::retake()
            .env("XDG_DATA_HOME", &with)
            .arg("mouth-prior")
            .arg("--install")
            .args(&projects),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(with.join("retake/mouth-prior.bin").is_file());
    let (alone, quiet) = plan(&empty);
    let (helped, said) = plan(&with);
    assert!(!quiet.contains("mouth prior"), "{quiet}");
    assert!(said.contains("installed mouth prior"), "{said}");
    assert_eq!(alone.len(), helped.len());
    let differ = alone
        .iter()
        .zip(&helped)
        .filter(|(a, b)| a["expression"] != b["expression"])
        .count();
    let edited_frames = alone.iter().filter(|f| !f["region"].is_null()).count();
    assert!(
        differ > 0 && differ <= edited_frames,
        "the prior changes the new word's frames only: {differ} of {} frames differ, {edited_frames} edited",
        alone.len()
    );

    // `--render` with it: the provenance says a prior of 4 recordings shaped the mouth,
    // naming them by hash only (no paths of the user's other videos).
    let out = tmp.path().join("out.mp4");
    let o = common::run(
        common::retake()
            .env("XDG_DATA_HOME", &with)
            .args(["--render", "--project"])
            .arg(project)
            .arg("--transcript")
            .arg(&edited)
            .arg("--out")
            .arg(&out)
            .args(["--consent", "test of the mouth prior"]),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let record: Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("out.provenance.json")).unwrap())
            .unwrap();
    let prior = &record["mouth_prior"];
    assert_eq!(prior["recordings"], 4, "{record}");
    assert_eq!(prior["source_sha256"].as_array().unwrap().len(), 4);
    assert!(!prior.to_string().contains('/'), "no paths: {prior}");
}

/// Half the footage as corpus: the same sentences are evaluated (each also held out), and
/// with less to match from the mouth follows the real one less (measured 0.553 vs 0.644).
#[test]
fn a_smaller_corpus_plans_a_worse_mouth() {
    let (Some(p), Some(full)) = (clip_a(), full_report()) else {
        return;
    };
    let half = report(p, &["--fraction", "0.5"]);
    check_shape(&half, 0.5);
    let texts = |v: &Value| -> Vec<String> {
        v["sentences"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["text"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(
        texts(&half),
        texts(full),
        "the same sentences are evaluated"
    );
    let (a, b) = (num(&half, "r"), num(full, "r"));
    eprintln!("clip-a leave-one-out r: half the corpus {a:.3}, all of it {b:.3}");
    assert!(a < b, "half the corpus gives r {a:.3}, all of it {b:.3}");
    assert!((num(&half, "corpus_end_s") - 0.5 * num(full, "corpus_end_s")).abs() < 1e-9);
}

/// `--fraction` outside (0, 1] and a project without face tracking are refused with one
/// line naming what is wrong; `--fraction` alone is not the renderer evaluation.
#[test]
fn bad_fractions_and_projects_without_a_face_are_refused() {
    let Some(p) = clip_a() else { return };
    for f in ["0", "1.5", "-0.2"] {
        let o = common::run(common::retake().arg("eval").arg(p).args([
            "--leave-one-out",
            "--json",
            &format!("--fraction={f}"),
        ]));
        let err = common::stderr(&o);
        assert!(!o.status.success(), "--fraction {f} was accepted");
        assert!(o.stdout.is_empty());
        assert!(
            err.contains(&format!("--fraction {f}")) && err.contains("(0, 1]"),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
    let o = common::run(
        common::retake()
            .arg("eval")
            .arg(p)
            .args(["--fraction", "0.5"]),
    );
    assert!(!o.status.success());
    assert!(common::stderr(&o).contains("--leave-one-out"));

    // The same project without its face/ folder.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("noface.retake");
    std::fs::create_dir_all(&copy).unwrap();
    for f in ["project.json", "transcript.json"] {
        std::fs::copy(p.join(f), copy.join(f)).unwrap();
    }
    let o = common::run(
        common::retake()
            .arg("eval")
            .arg(&copy)
            .arg("--leave-one-out"),
    );
    let err = common::stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("noface.retake") && err.contains("no face tracking"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

/// The plain-text report is a short table: a header, one row per sentence, the totals.
#[test]
fn plain_text_report_is_a_table() {
    let (Some(p), Some(full)) = (clip_a(), full_report()) else {
        return;
    };
    let o = common::run(common::retake().arg("eval").arg(p).arg("--leave-one-out"));
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    let n = full["sentences"].as_array().unwrap().len();
    assert!(
        out.lines()
            .any(|l| l.contains("mae") && l.contains("frames")),
        "{out}"
    );
    assert!(
        out.contains(&format!("frame-weighted over {n} sentences")),
        "{out}"
    );
    assert!(out.contains(&format!("{:.3}", num(full, "r"))), "{out}");
    assert!(out.contains("seam smoothness"), "{out}");
}
