//! The subcommands: thin adapters from arguments to engine calls and from results to text.

use anyhow::Result;
use std::path::{Path, PathBuf};

use retake::engine::annotate::{self, AnnotateRequest};
use retake::engine::media::{self, MediaInfo};
use retake::engine::render::{self, RenderRequest};

use super::progress::stderr_context;

pub fn info(video: &Path, json: bool) -> Result<()> {
    let info = media::probe(video)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        print!("{}", describe(video, &info));
    }
    Ok(())
}

fn describe(video: &Path, i: &MediaInfo) -> String {
    let audio = match &i.audio {
        Some(a) => format!("{} {} Hz, {} ch", a.codec, a.sample_rate, a.channels),
        None => "none".into(),
    };
    format!(
        "{}\n  video:    {} {}x{} {}, {} frames at {:.3} fps ({}/{})\n  duration: {:.3} s (video {:.3} s)\n  audio:    {audio}\n  container: {}\n",
        video.display(),
        i.video_codec,
        i.width,
        i.height,
        i.pixel_format,
        i.frames,
        i.fps,
        i.fps_rational.num,
        i.fps_rational.den,
        i.duration_s,
        i.video_duration_s,
        i.container,
    )
}

pub fn annotate(
    video: &Path,
    transcript_file: Option<&Path>,
    out: &Path,
    lang: &str,
    force: bool,
) -> Result<()> {
    let req = AnnotateRequest {
        video: video.to_path_buf(),
        transcript: transcript_file.map(Path::to_path_buf),
        out: out.to_path_buf(),
        language: lang.to_owned(),
        replace: force,
    };
    let project = annotate::annotate(&req, &stderr_context("annotate"))?;
    eprintln!(
        "annotate: wrote {} ({} words, {} frames)",
        project.dir().display(),
        project.transcript.words.len(),
        project.meta.media.frames
    );
    Ok(())
}

pub fn render(project: PathBuf, transcript: PathBuf, out: PathBuf) -> Result<()> {
    let ctx = stderr_context("render");
    let summary = render::render(
        &RenderRequest {
            project,
            transcript,
            out,
        },
        &ctx,
    )?;
    eprintln!(
        "render: wrote {} ({} frames)",
        summary.out.display(),
        summary.frames
    );
    Ok(())
}
