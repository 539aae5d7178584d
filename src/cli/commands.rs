//! The subcommands: thin adapters from arguments to engine calls and from results to text.

use anyhow::Result;
use std::path::Path;

use retake::engine::align;
use retake::engine::annotate::{self, AnnotateRequest};
use retake::engine::media::{self, MediaInfo};
use retake::engine::render;
use retake::engine::transcribe::{self, TranscribeOptions};

use super::progress::stderr_context;

pub fn info(video: &Path, json: bool) -> Result<()> {
    let info = media::probe(video)?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        out!("{}", describe(video, &info));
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
    ) + &match i.unsupported() {
        Some(why) => format!("  editing:  not supported: {why}\n"),
        None => String::new(),
    }
}

pub fn annotate(
    video: &Path,
    transcript_file: Option<&Path>,
    out: &Path,
    lang: Option<&str>,
    force: bool,
) -> Result<()> {
    let req = AnnotateRequest {
        video: video.to_path_buf(),
        transcript: transcript_file.map(Path::to_path_buf),
        out: out.to_path_buf(),
        language: lang.map(str::to_owned),
        replace: force,
    };
    let project = annotate::annotate(&req, &stderr_context("annotate"))?;
    if let Some(a) = &project.transcript.alignment {
        warn_if_poor_match(&a.words);
        let n = a.unaligned_words.len();
        if n > 0 {
            eprintln!(
                "retake: note: {n} of {} words could not be aligned to the speech (they have no times and cannot be edited until the transcript matches what is said)",
                a.words.len()
            );
        }
    }
    eprintln!(
        "annotate: wrote {} ({} words, {} frames)",
        project.dir().display(),
        project.transcript.words.len(),
        project.meta.media.frames
    );
    Ok(())
}

/// Mean goodness of pronunciation below which a transcript is probably not of the
/// recording: real transcripts of the test clips align at 0.29–0.47, unrelated words at
/// about 0.02.
const POOR_MATCH_CONFIDENCE: f32 = 0.1;

/// A note on stderr when the aligned words fit the speech very poorly.
fn warn_if_poor_match(words: &[retake::engine::align::AlignedWord]) {
    let conf: Vec<f32> = words.iter().filter_map(|w| w.confidence).collect();
    if conf.is_empty() {
        return;
    }
    let mean = conf.iter().sum::<f32>() / conf.len() as f32;
    if mean < POOR_MATCH_CONFIDENCE {
        eprintln!(
            "retake: warning: the words fit the speech very poorly (mean confidence {mean:.2}, usually 0.3 or more): check that the transcript is of this recording"
        );
    }
}

pub fn align(media: &Path, transcript: &Path, json: bool, textgrid: Option<&Path>) -> Result<()> {
    if let Some(out) = textgrid {
        use retake::engine::output_guard::{check_output, OutputKind};
        check_output(
            out,
            OutputKind::Other,
            &[("recording", media), ("transcript", transcript)],
            None,
        )?;
    }
    let text = render::read_transcript_text(transcript)?;
    render::require_words(transcript, &text)?;
    let words = retake::transcript::words_from_text(&text);
    let result = align::align_file(media, &words, &stderr_context("align"))?;
    let a = &result.alignment;
    anyhow::ensure!(
        a.words.is_empty() || a.unaligned_words.len() < a.words.len(),
        "{}: none of its {} words could be aligned to the speech in {}; is it the transcript of this recording?",
        transcript.display(),
        a.words.len(),
        media.display()
    );
    warn_if_poor_match(&a.words);
    if let Some(out) = textgrid {
        let grid = retake::transcript::interchange::textgrid_from_words(&a.timed_words())
            .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
        retake::engine::atomic::write_atomic(out, grid.as_bytes())
            .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    }
    if json {
        let report = serde_json::json!({
            "words": a.words,
            "phones": a.phones,
            "unaligned_words": a.unaligned_words,
            "pieces": result.pieces,
            "audio_s": result.audio_s,
            "speed_x_realtime": result.speed_x_realtime(),
        });
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        for w in &a.words {
            match (w.start, w.end) {
                (Some(s), Some(e)) => outln!(
                    "{s:8.3} {e:8.3}  {:<20} conf {:.2}",
                    w.text,
                    w.confidence.unwrap_or(0.0)
                ),
                _ => outln!("       -        -  {:<20} (not aligned)", w.text),
            }
        }
        eprintln!(
            "align: {} words, {} unaligned, {:.1} s of audio at {:.1}x real time",
            a.words.len(),
            a.unaligned_words.len(),
            result.audio_s,
            result.speed_x_realtime()
        );
    }
    Ok(())
}

pub fn transcribe(media: &Path, json: bool, model: &str, lang: Option<&str>) -> Result<()> {
    let opts = TranscribeOptions {
        model: model.to_owned(),
        language: lang.map(str::to_owned),
    };
    let draft = transcribe::transcribe_file(media, &opts, &stderr_context("transcribe"))?;
    if draft.words.is_empty() {
        eprintln!(
            "transcribe: {}: no speech heard ({:.1} s of audio); the draft is empty",
            media.display(),
            draft.audio_s
        );
    }
    if json {
        let report = serde_json::json!({
            "draft": true,
            "note": "machine transcript (Whisper); check it before editing",
            "model": draft.model,
            "language": draft.language,
            "language_probability": draft.language_probability,
            "text": draft.text,
            "words": draft.words,
            "windows": draft.windows,
            "audio_s": draft.audio_s,
            "speed_x_realtime": draft.speed_x_realtime(),
        });
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        eprintln!(
            "transcribe: DRAFT ({} {}, {:.1}x real time) — machine transcript, check it before editing",
            draft.model,
            draft.language,
            draft.speed_x_realtime()
        );
        outln!("{}", draft.text);
    }
    Ok(())
}

fn print_report<T: serde::Serialize + std::fmt::Display>(report: &T, json: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string_pretty(report)?);
    } else {
        out!("{report}");
    }
    Ok(())
}

pub fn phonemes(text: &str, lang: &str, json: bool) -> Result<()> {
    print_report(&retake::engine::phonetics::phonemes(text, lang)?, json)
}

pub fn diff(original: &Path, edited: &Path, json: bool) -> Result<()> {
    let (a, b) = (
        render::read_transcript_text(original)?,
        render::read_transcript_text(edited)?,
    );
    print_report(&retake::engine::phonetics::diff_report(&a, &b), json)
}

pub fn fillers(transcript: &Path, json: bool) -> Result<()> {
    let text = render::read_transcript_text(transcript)?;
    print_report(&retake::engine::phonetics::fillers_report(&text), json)
}

/// `retake data`: the resolved data locations, each checked.
pub fn data() -> Result<()> {
    use retake::engine::data_dir::Layout;
    use retake::engine::face::{DETECTOR_FILE, LANDMARK_FILE};
    let layout = Layout::get();
    outln!("{}", layout.describe());
    let needed = [
        layout.face_models.join(DETECTOR_FILE),
        layout.face_models.join(LANDMARK_FILE),
        layout.ort_dylib.clone(),
        layout.pocketsphinx.join("en-us/en-us/mdef"),
        layout.pocketsphinx.join("en-us/cmudict-en-us.dict"),
        layout
            .whisper
            .join(retake::engine::asr::DEFAULT_MODEL)
            .join("model.bin"),
        layout.model_training.join("src/retake_train/__init__.py"),
    ];
    let missing: Vec<String> = needed
        .iter()
        .filter(|p| !p.is_file())
        .map(|p| p.display().to_string())
        .collect();
    anyhow::ensure!(
        missing.is_empty(),
        "missing: {}; {}",
        missing.join(", "),
        layout.remedy()
    );
    outln!("all present");
    Ok(())
}

/// `retake man-pages --out DIR`: retake.1 and retake-SUBCOMMAND.1, from the clap definitions.
pub fn man_pages(out: &Path) -> Result<()> {
    use clap::CommandFactory;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", out.display()))?;
    clap_mangen::generate_to(super::Cli::command(), out)
        .map_err(|e| anyhow::anyhow!("{}: cannot write the manual pages: {e}", out.display()))?;
    Ok(())
}
