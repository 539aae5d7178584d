//! What commands write, on a real clip (clip-e, 3 s, copied into a temp folder so a failure
//! cannot touch the shared clips): an output is never one of the inputs or inside the
//! project, `annotate --force` replaces a project whole, a transcript of something else is
//! refused, reenactments carry their provenance record and a stale record is not kept, an
//! interrupted render leaves no file, and a closed stdout ends a command quietly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

/// clip-e copied into `dir`, its transcript, and an annotated project of it.
fn annotated(dir: &Path) -> Option<(PathBuf, PathBuf, PathBuf)> {
    let src = common::clip("clip-e.mpg")?;
    let video = dir.join("clip-e.mpg");
    std::fs::copy(&src, &video).unwrap();
    let transcript = dir.join("e.txt");
    std::fs::write(&transcript, "set white with p two soon\n").unwrap();
    let project = dir.join("e.retake");
    let o = annotate(&video, &transcript, &project, false);
    assert!(o.status.success(), "{}", common::stderr(&o));
    Some((video, transcript, project))
}

fn annotate(video: &Path, transcript: &Path, project: &Path, force: bool) -> Output {
    let mut cmd = common::retake();
    cmd.arg("annotate")
        .arg(video)
        .arg("--transcript")
        .arg(transcript)
        .arg("-o")
        .arg(project);
    if force {
        cmd.arg("--force");
    }
    common::run(&mut cmd)
}

fn render(project: &Path, transcript: &Path, out: &Path) -> std::process::Command {
    common::render_cmd(project, transcript, out)
}

/// Exit 1 with an error line containing `what`.
fn refused(o: &Output, what: &str) {
    let err = common::stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("retake: error: ") && l.contains(what)),
        "expected an error with \"{what}\": {err}"
    );
}

#[test]
fn outputs_are_never_inputs_or_inside_the_project() {
    let dir = tempfile::tempdir().unwrap();
    let Some((video, transcript, project)) = annotated(dir.path()) else {
        return;
    };
    let video_bytes = std::fs::read(&video).unwrap();
    let edited = dir.path().join("edited.txt");
    std::fs::write(&edited, "set white with two soon\n").unwrap();
    let edited_bytes = std::fs::read(&edited).unwrap();
    let hard_link = dir.path().join("same-video.mp4");
    std::fs::hard_link(&video, &hard_link).unwrap();

    let o = common::run(
        common::retake()
            .arg("reenact")
            .arg(&project)
            .args(["--frames", "0..3", "--consent", "ok", "--out"])
            .arg(&hard_link),
    );
    refused(&o, "refusing to overwrite the source video");
    let o = common::run(
        common::retake()
            .arg("align")
            .arg(&video)
            .arg("--transcript")
            .arg(&transcript)
            .arg("--textgrid")
            .arg(&transcript),
    );
    refused(&o, "refusing to overwrite the transcript");
    let o = common::run(
        common::retake()
            .arg("track")
            .arg(&video)
            .arg("--json")
            .arg(&video)
            .args(["--max-frames", "1"]),
    );
    refused(&o, "refusing to overwrite the video");
    refused(
        &common::run(&mut render(&project, &edited, &edited)),
        "refusing to overwrite the edited transcript",
    );
    refused(
        &common::run(&mut render(
            &project,
            &edited,
            &project.join("project.json"),
        )),
        "inside the project folder",
    );
    refused(
        &common::run(&mut render(&project, &edited, &dir.path().join("x.txt"))),
        "give it a .mp4",
    );
    assert_eq!(std::fs::read(&video).unwrap(), video_bytes);
    assert_eq!(std::fs::read(&edited).unwrap(), edited_bytes);
    assert!(!dir.path().join("x.txt").exists());
    retake::engine::project::Project::open(&project).expect("the project still opens");
}

#[test]
fn annotate_force_replaces_the_whole_project_and_refuses_early() {
    let dir = tempfile::tempdir().unwrap();
    let Some((video, transcript, project)) = annotated(dir.path()) else {
        return;
    };
    std::fs::create_dir_all(project.join("renderer")).unwrap();
    std::fs::write(project.join("renderer/model.json"), "junk").unwrap();
    std::fs::write(project.join("edits.json"), "{}").unwrap();
    refused(
        &annotate(&video, &transcript, &project, false),
        "already exists",
    );
    let o = annotate(&video, &transcript, &project, true);
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(!project.join("renderer").exists(), "old renderer survived");
    assert!(!project.join("edits.json").exists(), "old edits survived");
    retake::engine::project::Project::open(&project).unwrap();
    // Nothing but the project and the inputs is left in the folder (no staging folders).
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["clip-e.mpg", "e.retake", "e.txt"]);
    // A plain file in the way is not a project to replace, even with --force; refused
    // before any work (no "align" progress).
    let file = dir.path().join("f.retake");
    std::fs::write(&file, "mine").unwrap();
    let o = annotate(&video, &transcript, &file, true);
    refused(&o, "is not a retake project");
    assert!(
        !common::stderr(&o).contains("align"),
        "{}",
        common::stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
    // --force would delete a video kept inside the project: refused.
    let inside = project.join("talk.mpg");
    std::fs::copy(&video, &inside).unwrap();
    refused(
        &annotate(&inside, &transcript, &project, true),
        "is inside the project folder",
    );
    assert!(inside.exists());
    // A name without .retake is refused before any work, naming it.
    let o = annotate(&video, &transcript, &dir.path().join("myproj"), false);
    refused(&o, "myproj: project folder name must end in .retake");
    assert!(
        !common::stderr(&o).contains("align"),
        "{}",
        common::stderr(&o)
    );
}

#[test]
fn a_transcript_none_of_whose_words_align_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let Some(src) = common::clip("clip-e.mpg") else {
        return;
    };
    // The GRID alignment file (times and labels), passed by mistake as the transcript.
    let Some(wrong) = common::clip("clip-e.transcript.txt") else {
        return;
    };
    let project = dir.path().join("g.retake");
    let o = annotate(&src, &wrong, &project, false);
    refused(&o, "none of its");
    assert!(common::stderr(&o).contains("clip-e.transcript.txt"));
    assert!(!project.exists(), "no project made");
}

#[test]
fn reenactments_carry_provenance_and_stale_records_are_not_kept() {
    let dir = tempfile::tempdir().unwrap();
    let Some((_, transcript, project)) = annotated(dir.path()) else {
        return;
    };
    let out = dir.path().join("r.mp4");
    let o = common::run(
        common::retake()
            .arg("reenact")
            .arg(&project)
            .args([
                "--frames",
                "0..5",
                "--consent",
                "the speaker, who agreed",
                "--out",
            ])
            .arg(&out),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let record = retake::engine::export::provenance_path(&out);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&record).expect("provenance written")).unwrap();
    assert_eq!(json["reenacted_source_frames"], serde_json::json!([0, 5]));
    assert_eq!(json["consent"], "the speaker, who agreed");
    let verify = |file: &Path| {
        let o = common::run(common::retake().arg("verify").arg(file).arg("--json"));
        assert!(o.status.success(), "{}", common::stderr(&o));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let v = verify(&out);
    assert_eq!(v["watermarked"], true);
    assert!(v["metadata"]["provenance"].is_object(), "{v}");
    // Reenacted frames are synthesized: the file is signed too, and says so.
    assert_eq!(v["c2pa"]["valid"], true, "{}", v["c2pa"]);
    assert_eq!(v["c2pa"]["synthetic_ranges"][0][0], 0.0, "{}", v["c2pa"]);
    // The unedited transcript re-encodes the source over it: the record goes.
    let o = common::run(&mut render(&project, &transcript, &out));
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(!record.exists(), "stale provenance kept");
    // A record that describes another file is not attached.
    let other = dir.path().join("other.mp4");
    std::fs::copy(&out, &other).unwrap();
    std::fs::write(
        retake::engine::export::provenance_path(&other),
        r#"{"output": {"sha256": "0000"}}"#,
    )
    .unwrap();
    let v = verify(&other);
    assert!(v["metadata"]["provenance"].is_null(), "{v}");
    assert!(v["metadata"]["provenance_problem"]
        .as_str()
        .unwrap()
        .contains("describes another file"));
}

#[test]
fn an_interrupted_render_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let Some((_, _, project)) = annotated(dir.path()) else {
        return;
    };
    let edited = dir.path().join("edited.txt");
    std::fs::write(&edited, "set white with two soon\n").unwrap();
    let outdir = dir.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    let mut child = render(&project, &edited, &outdir.join("x.mp4"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // Interrupted while frames are being rendered (about 2 s of work left on clip-e).
    let started: Vec<String> = lines
        .by_ref()
        .map_while(Result::ok)
        .take_while(|l| !l.starts_with("render: rendering"))
        .collect();
    // (Mesa's Vulkan loader may complain about XDG_RUNTIME_DIR; not ours.)
    assert!(
        started
            .iter()
            .all(|l| l.starts_with("render: ") || l.contains("XDG_RUNTIME_DIR")),
        "{started:?}"
    );
    let kill = std::process::Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(kill.success());
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{rest:?}");
    assert!(rest.iter().any(|l| l.contains("cancelled")), "{rest:?}");
    let left: Vec<_> = std::fs::read_dir(&outdir).unwrap().collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

#[test]
fn a_closed_stdout_ends_quietly() {
    let text = "the quick brown fox jumps over the lazy dog ".repeat(200);
    let mut child = common::retake()
        .args(["phonemes", "--json"])
        .arg(&text)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before reading anything (as `| head -c 0` does).
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("internal error"),
        "{err}"
    );
}

/// What a scripting user mistypes is refused before any work, with a line that names the
/// value and what was expected; and a GPU command prints nothing that looks like an error.
#[test]
fn mistyped_values_are_named_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let Some((_video, transcript, project)) = annotated(dir.path()) else {
        return;
    };
    let edited = dir.path().join("edited.txt");
    std::fs::write(&edited, "set white with two soon\n").unwrap();
    let plan = |voice: &str| {
        common::run(
            common::retake()
                .arg("plan")
                .arg(&project)
                .arg("--transcript")
                .arg(&edited)
                .args(["--voice", voice]),
        )
    };
    refused(
        &plan("bogus"),
        "--voice \"bogus\": there is no file bogus; expected own",
    );
    refused(&plan(""), "--voice \"\": it is empty");
    refused(&plan("tts:"), "not an espeak-ng voice name");
    // A folder that does not exist, a folder given for a file, a file given for a folder.
    let o = common::run(&mut render(
        &project,
        &edited,
        &dir.path().join("nodir/x.mp4"),
    ));
    refused(&o, "the folder");
    assert!(common::stderr(&o).contains("does not exist"));
    refused(
        &common::run(&mut render(&project, &edited, dir.path())),
        "is a folder",
    );
    let o = common::run(
        common::retake()
            .arg("corpus-stats")
            .arg(&project)
            .arg("--out")
            .arg(&transcript),
    );
    refused(&o, "is a file; expected a folder");
    // Too large a label names the option and a size that fits.
    let o = common::run(
        render(&project, &edited, &dir.path().join("big.mp4")).args(["--label-size", "0.25"]),
    );
    refused(&o, "use a label size (--label-size) of 0.");
    assert!(!dir.path().join("big.mp4").exists());
    // Donors can never be a second away: refused instead of reporting an error of 0.
    let o = common::run(common::retake().arg("reenact").arg(&project).args([
        "--frames",
        "0..10",
        "--train-frames",
        "0..10",
    ]));
    refused(&o, "--train-frames 0..10: no frame of it is a second");
    // A render that succeeds says nothing that reads as an error (Mesa's device-select
    // layer asking libwayland for a display on a headless machine).
    let o = common::run(&mut render(&project, &edited, &dir.path().join("ok.mp4")));
    let err = common::stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        !err.lines().any(|l| l.to_lowercase().contains("error")),
        "{err}"
    );
}
