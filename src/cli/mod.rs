//! Command-line interface: one binary, subcommands for each engine entry point, and the
//! headless `--render` mode that runs the same render function as the editor's export.
//!
//! Errors are printed as one line naming the file and the problem; exit code 1 for failures,
//! 2 for usage errors (clap's own). Must not contain engine logic.

#[macro_use]
pub(crate) mod stdout;
mod analysis;
mod commands;
mod export_cmds;
mod neural_cmds;
mod progress;

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "retake",
    version,
    about = "Text-based editing of talking-head video",
    long_about = "Text-based editing of talking-head video.\n\n\
        Without arguments retake opens the editor window (`retake PATH` opens it on a project or a \
        video); every stage is also a subcommand, and \
        `retake --render` renders headless with the same engine function as the editor's export.",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    render: RenderArgs,
}

#[derive(Args, Debug)]
struct RenderArgs {
    /// Render headless: project + edited transcript → MP4 (the editor's export path).
    #[arg(long, requires_all = ["project", "transcript", "out"])]
    render: bool,
    /// The project folder (NAME.retake) to render from.
    #[arg(long, value_name = "PROJECT", requires = "render")]
    project: Option<PathBuf>,
    /// The edited transcript (plain text).
    #[arg(long, value_name = "EDITED.txt", requires = "render")]
    transcript: Option<PathBuf>,
    /// Output MP4 (written atomically; never the source video).
    #[arg(long, value_name = "OUT.mp4", requires = "render")]
    out: Option<PathBuf>,
    /// Print what was written (frames, synthesized ranges, stage timings) as JSON on stdout.
    #[arg(long = "json", requires = "render")]
    render_json: bool,
    #[command(flatten)]
    export: ExportArgs,
}

/// How an edit is rendered and labelled (the watermark itself is always applied).
#[derive(Args, Debug, Clone)]
pub struct ExportArgs {
    /// Renderer of edited frames: neural (the project's trained renderer; the default when
    /// there is one), transfer (photoreal without training; the default otherwise) or
    /// composite (the conditioning image).
    #[arg(long)]
    pub renderer: Option<retake::engine::compose::RendererKind>,
    /// Who speaks new words: own (the speaker's phones, default), tts (espeak-ng in the
    /// project's language, or tts:VOICE) or a recording of the new words (FILE.wav).
    #[arg(long, default_value = "own", value_name = "own|tts|FILE.wav")]
    pub voice: String,
    /// Who is shown and that they agreed to this synthetic edit (required for edits;
    /// recorded in the provenance file).
    #[arg(long, value_name = "STATEMENT")]
    consent: Option<String>,
    /// Corner of the visible "AI-edited" label: top-left, top-right, bottom-left, bottom-right.
    #[arg(long, default_value = "bottom-right", value_parser = ["top-left", "top-right", "bottom-left", "bottom-right"])]
    label_corner: String,
    /// Label text height as a fraction of the frame height (at least 0.03).
    #[arg(long, default_value_t = 0.04)]
    label_size: f32,
    /// Label opacity (at least 0.5).
    #[arg(long, default_value_t = 0.8)]
    label_opacity: f32,
    /// Where the label is shown: synthesized (edited frames only) or whole (every frame).
    #[arg(long, default_value = "synthesized", value_parser = ["synthesized", "whole"])]
    label_scope: String,
    /// Decode and re-encode every frame (H.264), instead of copying the source's unedited
    /// GOPs as they are (smart rendering, the default for H.264 and HEVC sources).
    #[arg(long)]
    pub reencode_all: bool,
    /// Sign the C2PA manifest with this certificate chain (PEM, end entity first) instead
    /// of retake's local one; needs --sign-key.
    #[arg(long, value_name = "CHAIN.pem", requires = "sign_key")]
    pub sign_cert: Option<PathBuf>,
    /// The private key of --sign-cert (PKCS#8 or SEC1 PEM, ECDSA P-256 or P-384).
    #[arg(long, value_name = "KEY.pem", requires = "sign_cert")]
    pub sign_key: Option<PathBuf>,
}

impl ExportArgs {
    /// Who signs the C2PA manifest.
    pub fn signing(&self) -> retake::engine::signing::IdentityChoice {
        match (&self.sign_cert, &self.sign_key) {
            (Some(cert), Some(key)) => retake::engine::signing::IdentityChoice::Files {
                cert: cert.clone(),
                key: key.clone(),
            },
            _ => retake::engine::signing::IdentityChoice::Local,
        }
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Where retake's models and libraries are (installed package, RETAKE_DATA_DIR or a
    /// development checkout), each checked; exit code 1 if one is missing.
    Data,
    /// Write the manual pages (retake.1 and one per subcommand) into a folder.
    ManPages {
        /// Folder to write into (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Print the facts of a video: frames, fps, size, duration, codecs, audio.
    Info {
        video: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Create a project for a video: media facts and the transcript's words.
    Annotate {
        video: PathBuf,
        /// Plain-text transcript of the speech.
        #[arg(long, value_name = "FILE")]
        transcript: Option<PathBuf>,
        /// Project folder to create (must end in .retake).
        #[arg(short = 'o', long = "out", value_name = "PROJECT")]
        out: PathBuf,
        /// Language of the speech: English (en, en-us, en-gb…); the aligner has an English model
        /// only. Default: English with --transcript, detected by Whisper without one.
        #[arg(long)]
        lang: Option<String>,
        /// Replace an existing project at the output path.
        #[arg(long)]
        force: bool,
    },
    /// Force-align a transcript to a recording: words and phones with times.
    Align {
        media: PathBuf,
        /// Plain-text transcript of the speech.
        #[arg(long, value_name = "FILE")]
        transcript: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
        /// Also write a Praat TextGrid (words and phones tiers).
        #[arg(long, value_name = "OUT")]
        textgrid: Option<PathBuf>,
    },
    /// Transcribe the speech with Whisper (offline, on the CPU), timed by the aligner for
    /// English: a draft to check, not the truth.
    Transcribe {
        media: PathBuf,
        /// Machine-readable output: language, words with times, confidence and filler flag.
        #[arg(long)]
        json: bool,
        /// Whisper model (an installed one: `base`).
        #[arg(long, default_value = retake::engine::asr::DEFAULT_MODEL)]
        model: String,
        /// Language of the speech (en, de, fr…); detected when left out.
        #[arg(long)]
        lang: Option<String>,
    },
    /// Phones and visemes of a text (CMUdict, espeak-ng for unknown words or --lang).
    Phonemes {
        text: String,
        /// Language (espeak-ng voice, e.g. en, de, fr).
        #[arg(long, default_value = "en")]
        lang: String,
        #[arg(long)]
        json: bool,
    },
    /// The edit operations that turn one transcript into another.
    Diff {
        original: PathBuf,
        edited: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Filler words and repetitions in a transcript, as suggestions (never applied).
    Fillers {
        transcript: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The synthesis plan of an edited transcript: every output frame and audio piece.
    Plan {
        project: PathBuf,
        /// The edited transcript (plain text).
        #[arg(long, value_name = "EDITED.txt")]
        transcript: PathBuf,
        /// Who speaks new words: own, tts[:VOICE] or a recording (FILE.wav).
        #[arg(long, default_value = "own", value_name = "own|tts|FILE.wav")]
        voice: String,
        #[arg(long)]
        json: bool,
    },
    /// Open the editor on a project folder or a video (the same as `retake PATH`).
    Open { path: PathBuf },
    /// Viseme search (paper sec. 3.3): the best corpus ranges for a query's phones.
    Search {
        #[arg(long, value_name = "PROJECT", conflicts_with = "corpus")]
        project: Option<PathBuf>,
        /// `{"phones":[{"label","start","end"}]}`
        #[arg(long, value_name = "PHONES.json")]
        corpus: Option<PathBuf>,
        /// ARPABET phones, e.g. "F AA1 K S".
        #[arg(long, conflicts_with = "text")]
        query: Option<String>,
        /// Words to pronounce and search for.
        #[arg(long)]
        text: Option<String>,
        /// Phone lengths in seconds, comma-separated (with --query).
        #[arg(long, requires = "query")]
        durations: Option<String>,
        #[arg(long)]
        json: bool,
    },
    /// Appendix A statistics of a project's phones: exact-match probabilities and viseme
    /// durations, as JSON and PNG plots.
    CorpusStats {
        project: PathBuf,
        /// Folder for corpus-stats.json and the plots (default: PROJECT/cache/corpus-stats).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// A speaker-independent mouth prior fitted on annotated projects of other speakers,
    /// written to FILE or installed for this user (then the editor's and --render's plans
    /// pull each speaker's mouth model towards it).
    MouthPrior {
        /// Annotated projects (`retake annotate`), one per speaker.
        #[arg(required = true)]
        projects: Vec<PathBuf>,
        /// Where to write the prior.
        #[arg(
            short,
            long,
            required_unless_present = "install",
            conflicts_with = "install"
        )]
        out: Option<PathBuf>,
        /// Write it to $XDG_DATA_HOME/retake/mouth-prior.bin, where every planner finds it.
        #[arg(long)]
        install: bool,
    },
    /// Benchmark the viseme search on a synthetic 1-hour corpus built from a real text.
    BenchSearch {
        /// English text to build the corpus from.
        #[arg(long, value_name = "FILE")]
        text: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Track the face in every frame: 468 MediaPipe landmarks per frame.
    Track {
        video: PathBuf,
        /// Write the per-frame landmarks as JSON.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
        /// Stop after this many frames.
        #[arg(long)]
        max_frames: Option<u32>,
    },
    /// Self-reenactment: render every frame of the project's clip from its own tracked
    /// parameters (donors ≥ 1 s away) and report the error against the real frames.
    Reenact {
        project: PathBuf,
        /// Source frames START..END (default: all).
        #[arg(long, value_name = "A..B")]
        frames: Option<String>,
        /// Take donors only from frames START..END.
        #[arg(long, value_name = "A..B")]
        train_frames: Option<String>,
        /// Save every 30th output frame as PNG into this folder.
        #[arg(long, value_name = "DIR")]
        png_dir: Option<PathBuf>,
        /// Also write the reenacted frames as a watermarked MP4.
        #[arg(long, value_name = "OUT.mp4")]
        out: Option<PathBuf>,
        #[command(flatten)]
        export: ExportArgs,
        #[arg(long)]
        json: bool,
    },
    /// The edit as a timeline for an NLE (Premiere, Resolve, Final Cut): the source file
    /// with frame-exact in/out points, and each synthesized region as a watermarked media
    /// file (with its provenance) beside the timeline. OpenTimelineIO, FCPXML 1.8 or CMX3600.
    Timeline {
        project: PathBuf,
        /// The edited transcript (plain text, SRT, WebVTT or Whisper JSON).
        #[arg(long)]
        transcript: PathBuf,
        /// otio, fcpxml or edl (default: from the --out extension).
        #[arg(long, value_parser = ["otio", "fcpxml", "edl"])]
        format: Option<String>,
        /// The timeline file; region media are written beside it.
        #[arg(long)]
        out: PathBuf,
        /// Reference media relative to the timeline's folder (a timeline that travels with
        /// its media folder) instead of by absolute file URL.
        #[arg(long)]
        relative: bool,
        #[command(flatten)]
        export: ExportArgs,
        #[arg(long)]
        json: bool,
    },
    /// Write the neural renderer's training set: per frame the composite, the transfer image,
    /// the real frame, the mouth weight mask and the blend mask, cropped, with a manifest (the
    /// last 20 % of the clip is marked held out).
    ExportTrainingSet {
        project: PathBuf,
        dir: PathBuf,
        /// Source frames START..END (default: all).
        #[arg(long, value_name = "A..B")]
        frames: Option<String>,
        /// Crop side in pixels (the model's input size).
        #[arg(long, default_value_t = 128)]
        crop: u32,
        /// Fraction of the clip, at its end, never used for training.
        #[arg(long, default_value_t = 0.2)]
        held_out: f64,
        #[arg(long)]
        json: bool,
    },
    /// Train the project's neural renderer (model_training/, Python) and install it in
    /// PROJECT/renderer/; exports then use it. `retake train --setup` first makes the
    /// training environment (PyTorch from PyPI, several GB; only training needs it).
    Train {
        #[arg(required_unless_present = "setup")]
        project: Option<PathBuf>,
        /// Make or update the training environment (~/.cache/retake/train-venv) and exit.
        #[arg(long, conflicts_with_all = ["resume", "frames", "steps", "minutes", "json"])]
        setup: bool,
        /// cpu-small (2 CPU cores, ~15 min), gpu-full (paper scale) or tiny (tests).
        #[arg(long, default_value = "cpu-small", value_parser = ["cpu-small", "gpu-full", "tiny"])]
        preset: String,
        /// Wall-clock budget in minutes (default 15 unless --steps is given).
        #[arg(long, value_parser = positive_minutes, conflicts_with = "steps")]
        minutes: Option<f64>,
        /// Train this many steps instead.
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        steps: Option<u64>,
        /// Continue from the last checkpoint.
        #[arg(long)]
        resume: bool,
        /// Source frames START..END for the training set (default: all).
        #[arg(long, value_name = "A..B")]
        frames: Option<String>,
        /// auto, cpu or cuda.
        #[arg(long, default_value = "auto", value_parser = ["auto", "cpu", "cuda"])]
        device: String,
        /// Trainer processes (1-64): more than 1 trains with PyTorch DDP through torchrun (one
        /// GPU each with cuda, gloo on CPU), the preset's batch split over them.
        #[arg(long, value_name = "N", default_value_t = 1,
              value_parser = clap::value_parser!(u32).range(1..=64))]
        nproc: u32,
        #[arg(long)]
        json: bool,
    },
    /// Self-reenactment of the held-out tail with every available renderer: RMSE, PSNR,
    /// SSIM, lip-aperture error, ms/frame, and a side-by-side strip. With --leave-one-out,
    /// the planned mouth instead: every sentence planned from its own text without its own
    /// frames, against the real one (r and error of the inner-lip distance, seam smoothness).
    Eval {
        project: PathBuf,
        /// Report folder (default PROJECT/cache/eval).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Evaluate at most this many held-out frames.
        #[arg(long)]
        max_frames: Option<u32>,
        /// Leave-one-out evaluation of the planned mouth (no renderer, nothing written).
        #[arg(long, conflicts_with_all = ["out", "max_frames"])]
        leave_one_out: bool,
        /// With --leave-one-out: the corpus is only the first F of the footage (0 < F ≤ 1);
        /// every sentence is still evaluated, each also held out.
        #[arg(long, value_name = "F", requires = "leave_one_out")]
        fraction: Option<f64>,
        /// With --leave-one-out: pull the speaker's mouth model towards one fitted on these
        /// other annotated projects (other speakers; repeat the option for each).
        #[arg(long, value_name = "PROJECT", requires = "leave_one_out")]
        prior_from: Vec<PathBuf>,
        /// With --leave-one-out: the same with a prior file (`retake mouth-prior`).
        #[arg(
            long,
            value_name = "FILE",
            requires = "leave_one_out",
            conflicts_with = "prior_from"
        )]
        mouth_prior: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Whether a video was made by retake and which time ranges are synthesized — from the
    /// invisible mark in the pixels, with its signed C2PA manifest (validated), MP4 tags and
    /// provenance reported when present.
    Verify {
        file: PathBuf,
        /// Also trust this CA certificate (PEM) as the issuer of C2PA signing certificates
        /// (retake's local CA is always trusted); repeatable.
        #[arg(long, value_name = "CA.pem")]
        trust: Vec<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

/// `retake PATH` is `retake open PATH`: a single argument that is no subcommand and no flag
/// but names something on disk (or looks like a path) opens the editor on it. Anything else
/// goes to clap unchanged, so a mistyped command still gets clap's usage error and its
/// did-you-mean tip.
fn with_open_shorthand(args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    use clap::CommandFactory;
    let [program, only] = args.as_slice() else {
        return args;
    };
    let text = only.to_string_lossy();
    let command = Cli::command();
    let is_subcommand = text == "help"
        || command
            .get_subcommands()
            .any(|c| c.get_name() == text || c.get_all_aliases().any(|a| a == text));
    let looks_like_a_path =
        std::path::Path::new(only).exists() || text.contains(['/', std::path::MAIN_SEPARATOR, '.']);
    if text.starts_with('-') || is_subcommand || !looks_like_a_path {
        return args;
    }
    vec![program.clone(), "open".into(), only.clone()]
}

pub fn run() -> ExitCode {
    let cli = Cli::parse_from(with_open_shorthand(std::env::args_os().collect()));
    let result = match cli.command {
        Some(Command::Info { video, json }) => commands::info(&video, json),
        Some(Command::Data) => commands::data(),
        Some(Command::ManPages { out }) => commands::man_pages(&out),
        Some(Command::Annotate {
            video,
            transcript,
            out,
            lang,
            force,
        }) => commands::annotate(&video, transcript.as_deref(), &out, lang.as_deref(), force),
        Some(Command::Align {
            media,
            transcript,
            json,
            textgrid,
        }) => commands::align(&media, &transcript, json, textgrid.as_deref()),
        Some(Command::Transcribe {
            media,
            json,
            model,
            lang,
        }) => commands::transcribe(&media, json, &model, lang.as_deref()),
        Some(Command::Phonemes { text, lang, json }) => commands::phonemes(&text, &lang, json),
        Some(Command::Diff {
            original,
            edited,
            json,
        }) => commands::diff(&original, &edited, json),
        Some(Command::Fillers { transcript, json }) => commands::fillers(&transcript, json),
        Some(Command::Plan {
            project,
            transcript,
            voice,
            json,
        }) => analysis::plan(&project, &transcript, &voice, json),
        Some(Command::Open { path }) => retake::app::run(Some(path)).map_err(Into::into),
        Some(Command::Search {
            project,
            corpus,
            query,
            text,
            durations,
            json,
        }) => analysis::search(analysis::SearchArgs {
            project: project.as_deref(),
            corpus: corpus.as_deref(),
            query: query.as_deref(),
            text: text.as_deref(),
            durations: durations.as_deref(),
            json,
        }),
        Some(Command::CorpusStats { project, out, json }) => {
            let out = out.unwrap_or_else(|| project.join("cache/corpus-stats"));
            analysis::corpus_stats_cmd(&project, &out, json)
        }
        Some(Command::MouthPrior { projects, out, .. }) => {
            neural_cmds::mouth_prior_cmd(&projects, out.as_deref())
        }
        Some(Command::BenchSearch { text, json }) => analysis::bench_search(&text, json),
        Some(Command::Track {
            video,
            json,
            max_frames,
        }) => analysis::track(&video, json.as_deref(), max_frames),
        Some(Command::Reenact {
            project,
            frames,
            train_frames,
            png_dir,
            out,
            export,
            json,
        }) => export_cmds::reenact_cmd(export_cmds::ReenactArgs {
            renderer: export
                .renderer
                .unwrap_or_else(|| retake::engine::export::default_renderer(&project)),
            project,
            frames,
            train_frames,
            png_dir,
            out,
            export,
            json,
        }),
        Some(Command::Verify { file, trust, json }) => export_cmds::verify_cmd(&file, &trust, json),
        Some(Command::Timeline {
            project,
            transcript,
            format,
            out,
            relative,
            export,
            json,
        }) => export_cmds::timeline_cmd(export_cmds::TimelineArgs {
            project,
            transcript,
            format,
            out,
            relative,
            export,
            json,
        }),
        Some(Command::ExportTrainingSet {
            project,
            dir,
            frames,
            crop,
            held_out,
            json,
        }) => neural_cmds::export_training_set_cmd(
            &project,
            &dir,
            frames.as_deref(),
            crop,
            held_out,
            json,
        ),
        Some(Command::Train { setup: true, .. }) => neural_cmds::train_setup_cmd(),
        Some(Command::Train {
            project: Some(project),
            preset,
            minutes,
            steps,
            resume,
            frames,
            device,
            nproc,
            json,
            setup: false,
        }) => neural_cmds::train_cmd(neural_cmds::TrainArgs {
            project,
            preset,
            minutes,
            steps,
            resume,
            frames,
            device,
            nproc,
            json,
        }),
        Some(Command::Train { project: None, .. }) => {
            Err(anyhow::anyhow!("train: a PROJECT is needed (or --setup)"))
        }
        Some(Command::Eval {
            project,
            leave_one_out: true,
            fraction,
            prior_from,
            mouth_prior,
            json,
            ..
        }) => neural_cmds::leave_one_out_cmd(
            &project,
            fraction.unwrap_or(1.0),
            &prior_from,
            mouth_prior.as_deref(),
            json,
        ),
        Some(Command::Eval {
            project,
            out,
            max_frames,
            json,
            ..
        }) => neural_cmds::eval_cmd(&project, out, max_frames, json),
        None => match cli.render {
            RenderArgs {
                render: true,
                project: Some(project),
                transcript: Some(transcript),
                out: Some(out),
                render_json,
                export,
            } => export_cmds::render_cmd(project, transcript, out, &export, render_json),
            // No arguments: the editor.
            _ => retake::app::run(None).map_err(Into::into),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("retake: error: {}", one_line(&e.to_string()));
            ExitCode::from(1)
        }
    }
}

/// `--minutes`: a number of minutes above zero.
fn positive_minutes(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(m) if m.is_finite() && m > 0.0 => Ok(m),
        Ok(_) => Err(format!("expected a number of minutes above 0, got {s}")),
        Err(_) => Err(format!("expected a number of minutes, got `{s}`")),
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Mesa's Vulkan device-select layer asks libwayland for a display to find the GPU that
/// drives it, and libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set" when
/// there is no runtime folder (a headless machine, `xvfb-run`, a service) — twice per GPU
/// command, which reads as a failure of the command. There the layer has no display to
/// match, so it is switched off with its documented `NODEVICE_SELECT` switch; never when a
/// Wayland session exists or the user chose a device (`MESA_VK_DEVICE_SELECT`, `DRI_PRIME`,
/// `NODEVICE_SELECT` itself). Linux only; called first thing in `main`, before any thread
/// exists (environment writes are not thread-safe).
pub fn quiet_headless_vulkan() {
    if !cfg!(target_os = "linux") {
        return;
    }
    let set = |v: &str| std::env::var_os(v).is_some_and(|x| !x.is_empty());
    let runtime_dir_ok = std::env::var_os("XDG_RUNTIME_DIR")
        .is_some_and(|d| !d.is_empty() && std::path::Path::new(&d).is_dir());
    let chosen = [
        "WAYLAND_DISPLAY",
        "MESA_VK_DEVICE_SELECT",
        "DRI_PRIME",
        "NODEVICE_SELECT",
    ]
    .iter()
    .any(|v| set(v));
    if !runtime_dir_ok && !chosen {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// A panic is a bug; report it in one line instead of a backtrace.
pub fn install_panic_hook() {
    if std::env::var_os("RUST_BACKTRACE").is_some() {
        return;
    }
    std::panic::set_hook(Box::new(|info| {
        let location = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        eprintln!(
            "retake: internal error{location}: {} (please report this)",
            one_line(&msg)
        );
    }));
}
