//! Issue 9, acceptance 5: the real editor process, driven by the keyboard under Xvfb, is
//! killed with SIGKILL a few seconds after an edit; reopening the project recovers the edit
//! from the autosave (at most the last ~3 s are lost). Needs `Xvfb` and `xdotool` (installed
//! by `make setup`); without them the test is skipped loudly, unless RETAKE_MEDIA is set
//! (CI), where it fails.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use retake::engine::annotate::{annotate, AnnotateRequest};
use retake::engine::job::JobContext;
use retake::engine::project::Project;

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn have(tool: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {tool}"))
        .output()
        .is_ok_and(|o| o.status.success())
}

fn xdotool(display: &str, args: &[&str]) -> std::process::Output {
    Command::new("xdotool")
        .env("DISPLAY", display)
        .args(args)
        .output()
        .expect("run xdotool")
}

#[test]
fn kill_9_during_editing_keeps_the_edit() {
    let Some(video) = common::clip("clip-d.mp4") else {
        return;
    };
    if !have("Xvfb") || !have("xdotool") {
        assert!(
            std::env::var_os("RETAKE_MEDIA").is_none(),
            "Xvfb and xdotool are needed (make setup installs them)"
        );
        eprintln!("\n*** SKIPPED: Xvfb or xdotool missing ***\n");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let transcript = dir.path().join("t.txt");
    std::fs::write(
        &transcript,
        std::fs::read_to_string(common::media_dir().join("clip-d.transcript.auto.txt")).unwrap(),
    )
    .unwrap();
    let project = dir.path().join("d.retake");
    annotate(
        &AnnotateRequest {
            video,
            transcript: Some(transcript),
            out: project.clone(),
            language: Some("en".into()),
            replace: false,
        },
        &JobContext::silent(),
    )
    .unwrap();
    let before = Project::open(&project).unwrap().transcript.words.len();

    let display = format!(":{}", 90 + std::process::id() % 9);
    let _xvfb = Killed(
        Command::new("Xvfb")
            .args([
                display.as_str(),
                "-screen",
                "0",
                "1400x900x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start Xvfb"),
    );
    std::thread::sleep(Duration::from_millis(800));
    let home = dir.path().join("home");
    let runtime = dir.path().join("run");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    let mut editor = Killed(
        common::retake()
            .arg("open")
            .arg(&project)
            .env("DISPLAY", &display)
            .env("HOME", &home)
            .env("XDG_RUNTIME_DIR", &runtime)
            .env("XDG_CONFIG_HOME", home.join(".config"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start the editor"),
    );
    // Wait for the window, focus it, then select the first word and delete it.
    let started = Instant::now();
    let window = loop {
        let o = xdotool(&display, &["search", "--name", "retake"]);
        let id = String::from_utf8_lossy(&o.stdout)
            .lines()
            .last()
            .map(str::to_owned);
        if let Some(id) = id.filter(|s| !s.is_empty()) {
            break id;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the editor window never appeared"
        );
        assert!(editor.0.try_wait().unwrap().is_none(), "the editor exited");
        std::thread::sleep(Duration::from_millis(300));
    };
    std::thread::sleep(Duration::from_secs(3));
    xdotool(&display, &["windowfocus", "--sync", &window]);
    for key in ["shift+Right", "Delete"] {
        xdotool(&display, &["key", "--window", &window, key]);
        std::thread::sleep(Duration::from_millis(400));
    }
    // The autosave runs every 3 s; give it one period and a margin, then SIGKILL.
    std::thread::sleep(Duration::from_secs(5));
    let pid = editor.0.id().to_string();
    let o = Command::new("kill").args(["-9", &pid]).output().unwrap();
    assert!(o.status.success());
    let _ = editor.0.wait();

    let reopened = Project::open(&project).unwrap();
    let recovered = reopened
        .load_autosave()
        .unwrap()
        .expect("an autosave survived the kill");
    assert_eq!(
        recovered.words.len(),
        before - 1,
        "the deleted word is gone in the recovered edit"
    );
    assert_eq!(
        reopened.transcript.words.len(),
        before,
        "the saved transcript is untouched (the edit was never saved)"
    );
}
