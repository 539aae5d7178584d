//! The real editor window under Xvfb: a virtual display, the editor process on it, xdotool
//! for input (no window manager: focus the window before typing) and ffmpeg's x11grab for
//! screenshots. `usable()` says whether the tools are there (CI must have them).

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A child process killed (and reaped) when dropped.
pub struct Killed(pub Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn have(tool: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {tool}"))
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Whether Xvfb and xdotool are installed; without them a test skips loudly, unless
/// RETAKE_MEDIA is set (CI), where that is a failure.
pub fn usable() -> bool {
    if have("Xvfb") && have("xdotool") {
        return true;
    }
    assert!(
        std::env::var_os("RETAKE_MEDIA").is_none(),
        "Xvfb and xdotool are needed (make setup installs them)"
    );
    eprintln!("\n*** SKIPPED: Xvfb or xdotool missing ***\n");
    false
}

pub fn xdotool(display: &str, args: &[&str]) -> std::process::Output {
    Command::new("xdotool")
        .env("DISPLAY", display)
        .args(args)
        .output()
        .expect("run xdotool")
}

/// A 1400x900 virtual display `:N` (N from `seed`, so tests in parallel differ).
pub fn start_display(seed: u32) -> (String, Killed) {
    let display = format!(":{}", 80 + (std::process::id() + seed) % 19);
    let xvfb = Killed(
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
    (display, xvfb)
}

/// The editor on `display` with `project` open, its home and runtime folders in `dir`;
/// returns the process and its window id once the window exists.
pub fn open_editor(project: &Path, display: &str, dir: &Path) -> (Killed, String) {
    let home = dir.join("home");
    let runtime = dir.join("run");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::create_dir_all(&runtime).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    let mut editor = Killed(
        super::retake()
            .arg("open")
            .arg(project)
            .env("DISPLAY", display)
            .env("HOME", &home)
            .env("XDG_RUNTIME_DIR", &runtime)
            .env("XDG_CONFIG_HOME", home.join(".config"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start the editor"),
    );
    let started = Instant::now();
    let window = loop {
        let o = xdotool(display, &["search", "--name", "retake"]);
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
    (editor, window)
}

/// One frame of the display through ffmpeg's x11grab (pointer not drawn), written as
/// `output` says; what ffmpeg wrote to stdout.
fn grab(display: &str, output: &[&std::ffi::OsStr]) -> Vec<u8> {
    let o = Command::new("ffmpeg")
        .args([
            "-loglevel",
            "error",
            "-y",
            "-f",
            "x11grab",
            "-draw_mouse",
            "0",
        ])
        .args(["-video_size", "1400x900", "-i"])
        .arg(display)
        .args(["-frames:v", "1"])
        .args(output)
        .output()
        .expect("run ffmpeg");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o.stdout
}

/// The whole display as a PNG at `out`.
pub fn screenshot(display: &str, out: &Path) {
    grab(display, &[out.as_os_str()]);
}

/// The whole display as RGB bytes (1400x900, row-major).
pub fn grab_rgb(display: &str) -> Vec<u8> {
    let raw = ["-f", "rawvideo", "-pix_fmt", "rgb24", "-"].map(std::ffi::OsStr::new);
    grab(display, &raw)
}
