//! Shared helpers for integration tests: where the real clips are, running the binary,
//! and frame comparison.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

pub mod ui;
pub mod x11;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The folder with the real clips: `RETAKE_MEDIA`, default `../shared/media`.
pub fn media_dir() -> PathBuf {
    match std::env::var_os("RETAKE_MEDIA") {
        Some(p) => PathBuf::from(p),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/media"),
    }
}

/// Path of clip `name` (e.g. "clip-a.mp4"), or `None` when the clips are absent. When
/// `RETAKE_MEDIA` is set (CI sets it) a missing clip fails the test; otherwise the test is
/// skipped, loudly.
pub fn clip(name: &str) -> Option<PathBuf> {
    let p = media_dir().join(name);
    if p.is_file() {
        return Some(p);
    }
    if std::env::var_os("RETAKE_MEDIA").is_some() {
        panic!("RETAKE_MEDIA is set but {} is missing", p.display());
    }
    eprintln!(
        "\n*** SKIPPED: test clip {} not found (set RETAKE_MEDIA to the clips folder) ***\n",
        p.display()
    );
    None
}

/// Text of media file `name` (a transcript), with the same rule as [`clip`]: missing fails
/// when `RETAKE_MEDIA` is set, else skips loudly.
pub fn media_text(name: &str) -> Option<String> {
    let p = clip(name)?;
    match std::fs::read_to_string(&p) {
        Ok(text) => Some(text),
        Err(e) => panic!("cannot read {}: {e}", p.display()),
    }
}

pub const ALL_CLIPS: [&str; 5] = [
    "clip-a.mp4",
    "clip-b.mp4",
    "clip-c.mp4",
    "clip-d.mp4",
    "clip-e.mpg",
];

pub fn retake() -> Command {
    Command::new(env!("CARGO_BIN_EXE_retake"))
}

/// `retake --render` of `project` with the edited `transcript` into `out`, with a consent
/// statement.
pub fn render_cmd(project: &Path, transcript: &Path, out: &Path) -> Command {
    let mut cmd = retake();
    cmd.args(["--render", "--project"])
        .arg(project)
        .arg("--transcript")
        .arg(transcript)
        .arg("--out")
        .arg(out)
        .args(["--consent", "the speaker, who agreed"]);
    cmd
}

/// A seeded xorshift generator for the fault searches: a failing case replays by its seed.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// The fault searches' seed: `RETAKE_FAULT_SEED`, else a fixed one.
pub fn fault_seed() -> u64 {
    std::env::var("RETAKE_FAULT_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5eed_2026)
}

/// The count in environment variable `name`, else `default`.
pub fn env_count(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

pub fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("run retake")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Peak signal-to-noise ratio in dB over all planes of two 8-bit frames of one format.
pub fn psnr_sse(
    a: &retake::engine::media::VideoFrame,
    b: &retake::engine::media::VideoFrame,
) -> (f64, u64) {
    assert_eq!(
        (a.width(), a.height(), a.format()),
        (b.width(), b.height(), b.format())
    );
    let mut sse = 0f64;
    let mut n = 0u64;
    for plane in 0..a.planes() {
        let (w, h) = (
            a.plane_width(plane) as usize,
            a.plane_height(plane) as usize,
        );
        let (sa, sb) = (a.stride(plane), b.stride(plane));
        let (da, db) = (a.data(plane), b.data(plane));
        for y in 0..h {
            let ra = &da[y * sa..y * sa + w];
            let rb = &db[y * sb..y * sb + w];
            for (x, z) in ra.iter().zip(rb) {
                let d = *x as f64 - *z as f64;
                sse += d * d;
            }
        }
        n += (w * h) as u64;
    }
    (sse, n)
}

pub fn psnr_from(sse: f64, n: u64) -> f64 {
    if sse == 0.0 {
        return f64::INFINITY;
    }
    10.0 * (255.0f64 * 255.0 / (sse / n as f64)).log10()
}

/// A hash of a frame's visible pixels (strides ignored).
pub fn frame_digest(f: &retake::engine::media::VideoFrame) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for plane in 0..f.planes() {
        let (w, rows) = (
            f.plane_width(plane) as usize,
            f.plane_height(plane) as usize,
        );
        let s = f.stride(plane);
        for y in 0..rows {
            f.data(plane)[y * s..y * s + w].hash(&mut h);
        }
    }
    h.finish()
}

/// Word error rate of `hypothesis` against `reference`: both split into display words,
/// lower-cased with surrounding punctuation stripped (`match_key`), unit-cost Levenshtein
/// over words divided by the reference's length.
pub fn word_error_rate(reference: &str, hypothesis: &str) -> f64 {
    let norm = |s: &str| -> Vec<String> {
        retake::transcript::words_from_text(s)
            .iter()
            .map(|w| retake::transcript::match_key(&w.text))
            .filter(|k| !k.is_empty())
            .collect()
    };
    let (r, h) = (norm(reference), norm(hypothesis));
    let mut prev: Vec<usize> = (0..=h.len()).collect();
    for (i, rw) in r.iter().enumerate() {
        let mut cur = vec![i + 1; h.len() + 1];
        for (j, hw) in h.iter().enumerate() {
            let sub = prev[j] + usize::from(rw != hw);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[h.len()] as f64 / r.len().max(1) as f64
}

/// A long recording made from a real clip: `clip` concatenated `times` times with ffmpeg's
/// concat demuxer (stream copy) into `dir`, and its transcript (`transcript` repeated).
pub fn repeated_clip(clip: &Path, transcript: &str, times: usize, dir: &Path) -> (PathBuf, String) {
    let list = dir.join(format!("list-{times}.txt"));
    let line = format!("file '{}'\n", clip.display());
    std::fs::write(&list, line.repeat(times)).unwrap();
    let ext = clip.extension().and_then(|e| e.to_str()).unwrap_or("mp4");
    let out = dir.join(format!("repeated-{times}.{ext}"));
    let ok = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-f", "concat", "-safe", "0", "-i"])
        .arg(&list)
        .args(["-c", "copy"])
        .arg(&out)
        .status()
        .unwrap()
        .success();
    assert!(ok, "ffmpeg concat of {}", clip.display());
    let text = vec![transcript.trim(); times].join(" ");
    (out, text)
}

/// The human word timings shipped with clip-d (LRS2) and clip-e (GRID): (word, start, end) in
/// seconds; `None` for other clips or when the clips are absent.
pub fn human_word_times(name: &str) -> Option<Vec<(String, f64, f64)>> {
    let text = match name {
        "clip-d.mp4" => media_text("clip-d.transcript.txt")?,
        "clip-e.mpg" => media_text("clip-e.transcript.txt")?,
        _ => return None,
    };
    let parse = |s: &str| s.parse::<f64>().ok();
    Some(if name == "clip-e.mpg" {
        // GRID .align: "start end word" in 1/25 000 s; "sil" is silence.
        text.lines()
            .filter_map(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                (f.len() == 3 && f[2] != "sil")
                    .then(|| {
                        Some((
                            f[2].to_string(),
                            parse(f[0])? / 25_000.0,
                            parse(f[1])? / 25_000.0,
                        ))
                    })
                    .flatten()
            })
            .collect()
    } else {
        text.lines()
            .skip_while(|l| !l.starts_with("WORD START END"))
            .skip(1)
            .filter_map(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                (f.len() >= 3)
                    .then(|| Some((f[0].to_string(), parse(f[1])?, parse(f[2])?)))
                    .flatten()
            })
            .collect()
    })
}

/// Run ffmpeg quietly with `args` (overwriting outputs); fails the test if it fails.
pub fn ffmpeg(args: &[&str]) {
    let ok = Command::new("ffmpeg")
        .args(["-v", "error", "-y"])
        .args(args)
        .status()
        .unwrap()
        .success();
    assert!(ok, "ffmpeg {args:?}");
}

/// Peak resident memory in MB from the stderr of `/usr/bin/time -v` (NaN when absent).
pub fn peak_mb(time_v_stderr: &str) -> f64 {
    time_v_stderr
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("Maximum resident set size (kbytes): ")
        })
        .and_then(|v| v.trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// `clip` (a file of the media folder) annotated with its automatic transcript
/// (`STEM.transcript.auto.txt`, English) as a fresh copy at `dir/STEM.retake` (alignment,
/// face tracking and the caches annotate fills); `None` when the clip is missing. The
/// annotation runs once per build, see [`annotated_entry`].
pub fn annotated(clip: &str, dir: &Path) -> Option<PathBuf> {
    let transcript = self::clip(&format!("{}.transcript.auto.txt", clip_stem(clip)))?;
    annotated_with(clip, &transcript, dir)
}

/// `clip` annotated with the transcript file `transcript` (English) as a fresh copy at
/// `dir/STEM.retake`; `None` when the clip is missing. See [`annotated_entry`].
pub fn annotated_with(clip: &str, transcript: &Path, dir: &Path) -> Option<PathBuf> {
    let entry = annotated_entry(clip, transcript, "en")?;
    let out = dir.join(format!("{}.retake", clip_stem(clip)));
    copy_project(&entry, &out);
    Some(out)
}

/// `clip` annotated with the transcript `text` (English) as a fresh copy at
/// `dir/STEM.retake`. The text is kept as a file named by its SHA-256 in the annotation cache
/// (written once), so that the same text finds the same entry.
pub fn annotated_text(clip: &str, text: &str, dir: &Path) -> Option<PathBuf> {
    use sha2::Digest;
    let texts = annotation_cache().join("texts");
    std::fs::create_dir_all(&texts).unwrap();
    let hex = format!("{:x}", sha2::Sha256::digest(text.as_bytes()));
    let file = texts.join(format!("{}.txt", &hex[..32]));
    if !file.is_file() {
        let part = tempfile::NamedTempFile::new_in(&texts).unwrap();
        std::fs::write(part.path(), text).unwrap();
        // A racing writer wrote the same bytes; either file is the one.
        part.persist(&file).unwrap();
    }
    annotated_with(clip, &file, dir)
}

/// `env!("CARGO_TARGET_TMPDIR")/annotated`: the annotation cache, shared by every test binary
/// of one build (`target/tmp` starts empty in CI's clean clone).
pub fn annotation_cache() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("annotated")
}

/// The cached project of `clip` (a file of the media folder) annotated by the library's
/// `annotate` with `transcript` in `language`, made now if absent; `None` when the clip is
/// missing. Hand it out only through a copy ([`annotated`], [`copy_project`]): it is shared.
///
/// The entry is `annotation_cache()/KEY/STEM.retake`, KEY being `CLIP-LANGUAGE-H`, H the first
/// 16 hex digits of a SHA-256 of: the clip's file name and path, its size and modification
/// time; the transcript file's path, size and modification time; the language; and the size
/// and modification time of `env!("CARGO_BIN_EXE_retake")`, which cargo relinks whenever the
/// library (and so annotate) changes. A changed clip, transcript or annotate gets a new
/// entry; models installed outside the build (`make setup`) are not part of the key.
///
/// Races: one lock file per entry (`KEY.lock`) makes threads and processes wait for the one
/// that annotates. Even without it (or after a kill) no half-made entry is seen: annotate
/// writes into a unique hidden staging folder beside the entry, which is renamed into place
/// when complete; when the rename finds the entry already there, the winner's is used and the
/// staging folder deleted.
pub fn annotated_entry(clip: &str, transcript: &Path, language: &str) -> Option<PathBuf> {
    use retake::engine::annotate::{annotate, AnnotateRequest};
    use sha2::Digest;
    let video = self::clip(clip)?;
    let identity = |p: &Path| {
        let m = std::fs::metadata(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let t = m.modified().unwrap();
        let t = t.duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        format!("{}|{}|{}", m.len(), t.as_secs(), t.subsec_nanos())
    };
    let key_text = [
        clip.to_owned(),
        video.display().to_string(),
        identity(&video),
        transcript.display().to_string(),
        identity(transcript),
        language.to_owned(),
        identity(Path::new(env!("CARGO_BIN_EXE_retake"))),
    ]
    .join("\n");
    let hex = format!("{:x}", sha2::Sha256::digest(key_text.as_bytes()));
    let key = format!("{clip}-{language}-{}", &hex[..16]);
    let root = annotation_cache();
    std::fs::create_dir_all(&root).unwrap();
    let entry = root.join(&key);
    let project = entry.join(format!("{}.retake", clip_stem(clip)));
    // Held until return (dropping the file unlocks). Best effort: the staging rename alone
    // is safe too, only slower (racers each annotate).
    let lock = std::fs::File::create(root.join(format!("{key}.lock"))).unwrap();
    let _ = lock.lock();
    if entry.exists() {
        return Some(project);
    }
    let staging = tempfile::Builder::new()
        .prefix(&format!(".{key}.staging-"))
        .tempdir_in(&root)
        .unwrap();
    annotate(
        &AnnotateRequest {
            video,
            transcript: Some(transcript.to_path_buf()),
            out: staging.path().join(format!("{}.retake", clip_stem(clip))),
            language: Some(language.to_owned()),
            replace: false,
        },
        &retake::engine::job::JobContext::silent(),
    )
    .unwrap();
    match std::fs::rename(staging.path(), &entry) {
        Ok(()) => drop(staging.keep()),
        // Lost the race: the winner's entry is complete (it was renamed in whole).
        Err(_) if entry.exists() => drop(staging),
        Err(e) => panic!("rename into {}: {e}", entry.display()),
    }
    Some(project)
}

/// A fresh recursive copy of the project folder `from` at `to` (which must not exist, or be
/// an empty folder, as for annotate). Nothing in a project names its own folder (the
/// absolute paths in it are the source video's and the transcript file's), so a copy opens
/// and edits like the original.
pub fn copy_project(from: &Path, to: &Path) {
    let empty = std::fs::read_dir(to).is_ok_and(|mut d| d.next().is_none());
    assert!(!to.exists() || empty, "{} already exists", to.display());
    copy_tree(from, to);
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type().unwrap().is_dir() {
            copy_tree(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap_or_else(|err| panic!("copy {}: {err}", src.display()));
        }
    }
}

/// "clip-a" of "clip-a.mp4".
fn clip_stem(clip: &str) -> &str {
    clip.split('.').next().unwrap_or(clip)
}

/// `video` annotated with the transcript `text` into `dir/NAME.retake`.
pub fn annotate_video(video: &Path, text: &str, dir: &Path, name: &str) -> PathBuf {
    use retake::engine::annotate::{annotate, AnnotateRequest};
    let t = dir.join(format!("{name}-transcript.txt"));
    std::fs::write(&t, text).unwrap();
    let project = dir.join(format!("{name}.retake"));
    annotate(
        &AnnotateRequest {
            video: video.to_path_buf(),
            transcript: Some(t),
            out: project.clone(),
            language: Some("en".into()),
            replace: false,
        },
        &retake::engine::job::JobContext::silent(),
    )
    .unwrap();
    project
}

/// A private `XDG_RUNTIME_DIR` for the GPU's and audio's libraries in test processes.
pub fn xdg_runtime() {
    let d = std::env::temp_dir().join("retake-xdg");
    let _ = std::fs::create_dir_all(&d);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700));
    }
    std::env::set_var("XDG_RUNTIME_DIR", d);
}

/// The plan `retake --render` makes of `text` (own voice) on `project`.
pub fn plan_of(project: &Path, text: &str) -> retake::timeline::plan::Plan {
    let p = retake::engine::project::Project::open(project).unwrap();
    let edited =
        retake::transcript::word_edit::EditedTranscript::of_text(&p.transcript.words, text);
    let (_, plan) = retake::engine::export::plan_for_export(
        &p,
        &edited,
        retake::engine::blend::VoiceChoice::Own,
        &retake::engine::job::JobContext::silent(),
    )
    .unwrap();
    plan
}

/// A long test video made from clip-f and its annotated project, cached between runs (the
/// 60-minute one takes most of an hour to annotate on 2 cores).
pub struct LongVideo {
    pub video: PathBuf,
    /// The repeated transcript.
    pub text: String,
    pub project: PathBuf,
    /// The annotate that made `project`: wall seconds and peak resident MB (of the `retake
    /// annotate` process, `/usr/bin/time -v`), and whether it ran now or is from the cache.
    pub annotate_s: f64,
    pub annotate_peak_mb: f64,
    pub annotated_now: bool,
}

/// Where long videos are cached: `$XDG_CACHE_HOME/retake` (default `~/.cache/retake`) /
/// `long-video/v<crate version>-p<project format>`, so a new release or project format makes
/// them again.
pub fn long_video_cache() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("retake").join("long-video").join(format!(
        "v{}-p{}",
        env!("CARGO_PKG_VERSION"),
        retake::engine::project::FORMAT_VERSION
    ))
}

/// clip-f concatenated `times` times (stream copy; 8 ≈ 9.5 min, 50 ≈ 60 min) with its
/// transcript repeated, annotated by the `retake` binary under `/usr/bin/time -v`; made once
/// into [`long_video_cache`]`/clip-f-{times}x/` and reused. `None` without the clip.
pub fn long_video(times: usize) -> Option<LongVideo> {
    let clip = clip("clip-f.mp4")?;
    let one = media_text("clip-f.transcript.auto.txt")?;
    let dir = long_video_cache().join(format!("clip-f-{times}x"));
    std::fs::create_dir_all(&dir).unwrap();
    let video = dir.join("video.mp4");
    let text = vec![one.trim(); times].join(" ");
    if !video.exists() {
        // Made beside and renamed, so a killed run never leaves half a video.
        let part = tempfile::tempdir_in(&dir).unwrap();
        let (made, _) = repeated_clip(&clip, &one, times, part.path());
        std::fs::rename(made, &video).unwrap();
    }
    let transcript = dir.join("transcript.txt");
    std::fs::write(&transcript, &text).unwrap();
    let project = dir.join("project.retake");
    let cost = dir.join("annotate-cost.json");
    let cached = std::fs::read(&cost)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .filter(|_| project.join("project.json").is_file());
    let (annotate_s, annotate_peak_mb, annotated_now) = match cached {
        Some(v) => (
            v["wall_s"].as_f64().unwrap_or(f64::NAN),
            v["peak_mb"].as_f64().unwrap_or(f64::NAN),
            false,
        ),
        None => {
            let t = std::time::Instant::now();
            let out = Command::new("/usr/bin/time")
                .arg("-v")
                .arg(env!("CARGO_BIN_EXE_retake"))
                .arg("annotate")
                .arg(&video)
                .arg("--transcript")
                .arg(&transcript)
                .arg("--out")
                .arg(&project)
                .arg("--force")
                .output()
                .unwrap();
            let wall = t.elapsed().as_secs_f64();
            let err = String::from_utf8_lossy(&out.stderr).to_string();
            assert!(
                out.status.success(),
                "annotate of {}: {err}",
                video.display()
            );
            let peak = peak_mb(&err);
            let json = serde_json::json!({ "wall_s": wall, "peak_mb": peak });
            std::fs::write(&cost, serde_json::to_vec(&json).unwrap()).unwrap();
            (wall, peak, true)
        }
    };
    // A project cached before a planning cache existed gets it now (annotate makes it).
    let opened = retake::engine::project::Project::open(&project).unwrap();
    retake::engine::annotate::warm_caches(&opened);
    // The cached project is handed out unedited: an editor opened on it by an earlier run
    // left its crash-recovery copy, which the next editor would restore (each run's typing
    // piled onto the last: the keystroke benchmark then planned hundreds of phones).
    opened.discard_autosave().unwrap();
    assert!(
        opened.load_edits().unwrap().is_none(),
        "the cached long video's project has saved edits: {}",
        project.display()
    );
    Some(LongVideo {
        video,
        text,
        project,
        annotate_s,
        annotate_peak_mb,
        annotated_now,
    })
}
