//! kill -9 at a random moment (issue 27): `retake annotate` and `retake --render` on clip-e,
//! killed at seeded random points of a run (`RETAKE_KILLS` per command, default 3; the seed
//! is `RETAKE_FAULT_SEED`). After each kill the destination is absent or complete (a
//! project that opens, a video whose packet index holds the reference's frame count), the source
//! video and the project's saved edits are byte-identical to before, and the same command
//! run again succeeds and leaves nothing of the killed run behind. `retake train` (the
//! `tiny` preset, 3 steps, on clip-e) killed the same way keeps a whole installed model and
//! leaves no trainer running.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use retake::engine::media::VideoReader;
use retake::engine::project::Project;

fn kills() -> usize {
    common::env_count("RETAKE_KILLS", 3)
}

/// Fractions in 0.05..0.95 of a run, from the seed.
fn moments(n: usize) -> Vec<f64> {
    let mut rng = common::Rng(common::fault_seed());
    (0..n)
        .map(|_| 0.05 + 0.9 * rng.below(10_000) as f64 / 10_000.0)
        .collect()
}

fn quiet(mut cmd: Command) -> Command {
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    cmd
}

/// Run `cmd` to the end; how long it took.
fn timed(mut cmd: Command) -> Duration {
    let t = Instant::now();
    let status = cmd.status().unwrap();
    assert!(status.success(), "the reference run succeeds");
    t.elapsed()
}

/// Start `cmd`, SIGKILL it after `after` (unless it finished first); whether the kill ended
/// it (it may finish in the moment between the last check and the kill).
fn kill_after(mut cmd: Command, after: Duration) -> bool {
    use std::os::unix::process::ExitStatusExt;
    let mut child = cmd.spawn().unwrap();
    let t = Instant::now();
    while t.elapsed() < after {
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    child.wait().unwrap().signal() == Some(9)
}

/// Names in `dir` that mention `stem` (the destination and anything staged for it).
fn traces_of(dir: &Path, stem: &str) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(stem))
        .collect()
}

/// Set what a killed run left for `stem` a minute into the past.
fn age_traces(dir: &Path, stem: &str) {
    let past = std::time::SystemTime::now() - Duration::from_secs(60);
    for name in traces_of(dir, stem) {
        let p = dir.join(name);
        if p.is_file() {
            let f = std::fs::File::options().write(true).open(&p).unwrap();
            f.set_modified(past).unwrap();
        }
    }
}

fn annotate(video: &Path, transcript: &Path, out: &Path) -> Command {
    let mut cmd = common::retake();
    cmd.arg("annotate")
        .arg(video)
        .arg("--transcript")
        .arg(transcript)
        .arg("--out")
        .arg(out);
    quiet(cmd)
}

fn render(project: &Path, transcript: &Path, out: &Path) -> Command {
    quiet(common::render_cmd(project, transcript, out))
}

fn frames(video: &Path) -> u32 {
    VideoReader::open(video).unwrap().frame_count()
}

/// clip-e copied into `d` with its transcript: (video, its bytes, transcript); `None`
/// without the media folder.
fn clip_e_in(d: &Path) -> Option<(PathBuf, Vec<u8>, PathBuf)> {
    let src = common::clip("clip-e.mpg")?;
    let video = d.join("clip-e.mpg");
    std::fs::copy(&src, &video).unwrap();
    let bytes = std::fs::read(&video).unwrap();
    let transcript = d.join("e.txt");
    std::fs::write(&transcript, "set white with p two soon\n").unwrap();
    Some((video, bytes, transcript))
}

#[test]
fn killed_annotates_and_renders_leave_nothing_half_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let Some((video, source_bytes, transcript)) = clip_e_in(d) else {
        return;
    };

    // annotate
    let reference = d.join("ref.retake");
    let full = timed(annotate(&video, &transcript, &reference));
    let annotate_s = full.as_secs_f64();
    let mut killed_annotates = 0;
    for (k, f) in moments(kills()).into_iter().enumerate() {
        let out = d.join(format!("k{k}.retake"));
        let stem = format!("k{k}.retake");
        let killed = kill_after(annotate(&video, &transcript, &out), full.mul_f64(f));
        killed_annotates += usize::from(killed);
        if out.exists() {
            Project::open(&out).unwrap_or_else(|e| {
                panic!("kill {k} at {f:.2} of a run: a half-written project: {e}")
            });
        }
        assert_eq!(
            std::fs::read(&video).unwrap(),
            source_bytes,
            "source untouched"
        );
        // The next run replaces a complete project only with --force; make it fresh.
        if out.exists() {
            std::fs::remove_dir_all(&out).unwrap();
        }
        assert!(annotate(&video, &transcript, &out)
            .status()
            .unwrap()
            .success());
        Project::open(&out).unwrap();
        assert_eq!(
            traces_of(d, &stem),
            vec![stem.clone()],
            "kill {k} at {f:.2}: the rerun left only its project"
        );
    }

    // --render of an edit, with saved edits in the project
    let mut doc = retake::app::Document::open(Project::open(&reference).unwrap()).unwrap();
    doc.delete(2..3).unwrap();
    doc.save().unwrap();
    let project_files = |p: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        ["project.json", "transcript.json", "edits.json"]
            .iter()
            .map(|n| (p.join(n), std::fs::read(p.join(n)).unwrap()))
            .collect()
    };
    let saved = project_files(&reference);
    let edited = d.join("edited.txt");
    std::fs::write(&edited, "set white with two soon\n").unwrap();
    let ref_mp4 = d.join("ref.mp4");
    let full = timed(render(&reference, &edited, &ref_mp4));
    let want = frames(&ref_mp4);
    let mut killed_renders = 0;
    for (k, f) in moments(kills() + 7).into_iter().skip(7).enumerate() {
        let out = d.join(format!("r{k}.mp4"));
        let stem = format!("r{k}.mp4");
        let killed = kill_after(render(&reference, &edited, &out), full.mul_f64(f));
        killed_renders += usize::from(killed);
        if out.exists() {
            assert_eq!(frames(&out), want, "kill {k} at {f:.2}: a partial video");
        }
        assert_eq!(project_files(&reference), saved, "the project is untouched");
        assert_eq!(
            std::fs::read(&video).unwrap(),
            source_bytes,
            "source untouched"
        );
        if out.exists() {
            std::fs::remove_file(&out).unwrap();
        }
        // The killed run's temporary file is removed by a later write once it is 30 s old
        // (younger, it may be another namespace's live writer): age it.
        age_traces(d, &stem);
        assert!(render(&reference, &edited, &out)
            .status()
            .unwrap()
            .success());
        assert_eq!(frames(&out), want);
        let mut left = traces_of(d, &stem);
        left.retain(|n| !n.ends_with(".provenance.json"));
        assert_eq!(
            left,
            vec![stem.clone()],
            "kill {k} at {f:.2}: the rerun left only its video"
        );
    }
    eprintln!(
        "annotate ({annotate_s:.1} s a run): {killed_annotates} of {} runs killed; --render ({:.1} s): {killed_renders} of {} killed",
        kills(),
        full.as_secs_f64(),
        kills()
    );
}

/// The installed model of `project`: the sidecar's bytes and the bytes of the ONNX it names.
fn installed_model(project: &Path) -> Option<(Vec<u8>, Vec<u8>)> {
    let renderer = project.join("renderer");
    let sidecar = std::fs::read(renderer.join("model.json")).ok()?;
    let v: serde_json::Value = serde_json::from_slice(&sidecar)
        .unwrap_or_else(|e| panic!("a half-written renderer/model.json: {e}"));
    let onnx = v["onnx"].as_str().expect("the sidecar names its ONNX");
    let bytes = std::fs::read(renderer.join(onnx))
        .unwrap_or_else(|e| panic!("the sidecar names {onnx}, which is not there: {e}"));
    Some((sidecar, bytes))
}

/// Processes whose command line mentions `needle` (a trainer of this test's project).
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains(needle) {
                found.push(cmd);
            }
        }
    }
    found
}

fn train(project: &Path) -> Command {
    let mut cmd = common::retake();
    cmd.arg("train")
        .arg(project)
        .args(["--preset", "tiny", "--steps", "3", "--device", "cpu"]);
    quiet(cmd)
}

/// kill -9 of `retake train` at random moments (issue 27): the installed model is always a
/// whole one (the previous or the new: the sidecar is written last and names its ONNX by
/// content), the project's files and the source are untouched, the trainer does not outlive
/// retake, and the next run installs a model.
#[test]
fn killed_trainings_leave_a_whole_model_and_no_trainer_behind() {
    let python = retake::engine::train::trainer_python();
    if !python.is_file() {
        eprintln!(
            "\n*** SKIPPED: no training venv at {} ***\n",
            python.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let Some((video, source_bytes, transcript)) = clip_e_in(d) else {
        return;
    };
    let project = d.join("train.retake");
    timed(annotate(&video, &transcript, &project));
    let saved: Vec<Vec<u8>> = ["project.json", "transcript.json"]
        .iter()
        .map(|n| std::fs::read(project.join(n)).unwrap())
        .collect();
    let full = timed(train(&project));
    let mut before = installed_model(&project).expect("the reference run installed a model");
    let needle = project.join("renderer").display().to_string();
    let mut killed = 0;
    for (k, f) in moments(kills() + 14).into_iter().skip(14).enumerate() {
        killed += usize::from(kill_after(train(&project), full.mul_f64(f)));
        let now = installed_model(&project).expect("a model stays installed");
        assert!(
            now == before || now.0 != before.0,
            "kill {k} at {f:.2}: the old sidecar with another ONNX"
        );
        let t = Instant::now();
        while !processes_mentioning(&needle).is_empty() && t.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(100));
        }
        let left = processes_mentioning(&needle);
        assert!(
            left.is_empty(),
            "kill {k} at {f:.2}: the trainer outlived retake by 10 s: {left:?}"
        );
        for (n, bytes) in ["project.json", "transcript.json"].iter().zip(&saved) {
            assert_eq!(
                &std::fs::read(project.join(n)).unwrap(),
                bytes,
                "{n} untouched"
            );
        }
        assert_eq!(
            std::fs::read(&video).unwrap(),
            source_bytes,
            "source untouched"
        );
        assert!(
            train(&project).status().unwrap().success(),
            "kill {k}: the rerun trains"
        );
        before = installed_model(&project).expect("the rerun installed a model");
        let onnx: Vec<String> = std::fs::read_dir(project.join("renderer"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".onnx"))
            .collect();
        assert_eq!(
            onnx.len(),
            1,
            "kill {k}: one installed ONNX, none stale: {onnx:?}"
        );
    }
    eprintln!(
        "train ({:.1} s a run): {killed} of {} runs killed",
        full.as_secs_f64(),
        kills()
    );
}
