//! `retake reenact` and `retake verify`: thin wrappers over `engine::export`.

use retake::engine::output_guard::{check_output, OutputKind};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use retake::engine::compose::{FaceRig, RendererKind};
use retake::engine::eval::reenact::{reenact, ReenactError, ReenactOptions};
use retake::engine::export::verify::verify_trusting;
use retake::engine::export::{LabelScope, MarkedWriter, OutputSpec, WatermarkOptions};
use retake::engine::render::{self, RenderOutcome, RenderRequest};
use retake::engine::watermark::{
    Corner, LabelOptions, MAX_LABEL_HEIGHT_FRAC, MIN_LABEL_HEIGHT_FRAC, MIN_LABEL_OPACITY,
};
use retake::gpu::GpuContext;

use super::progress::stderr_context;

/// `a..b` (source frame numbers, end exclusive).
pub fn parse_range(s: &str) -> Result<std::ops::Range<u32>> {
    let (a, b) = s
        .split_once("..")
        .with_context(|| format!("frame range `{s}`: expected START..END, e.g. 100..250"))?;
    let a: u32 = a
        .trim()
        .parse()
        .with_context(|| format!("frame range `{s}`: bad start"))?;
    let b: u32 = b
        .trim()
        .parse()
        .with_context(|| format!("frame range `{s}`: bad end"))?;
    anyhow::ensure!(a < b, "frame range `{s}`: START must be below END");
    Ok(a..b)
}

pub struct ReenactArgs {
    pub project: PathBuf,
    pub renderer: RendererKind,
    pub frames: Option<String>,
    pub train_frames: Option<String>,
    pub png_dir: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub export: super::ExportArgs,
    pub json: bool,
}

fn corner(s: &str) -> Result<Corner> {
    Ok(match s {
        "top-left" => Corner::TopLeft,
        "top-right" => Corner::TopRight,
        "bottom-left" => Corner::BottomLeft,
        "bottom-right" => Corner::BottomRight,
        _ => anyhow::bail!(
            "--label-corner `{s}`: expected top-left, top-right, bottom-left or bottom-right"
        ),
    })
}

/// The watermark's form from the CLI (there is no option to leave it out).
pub fn watermark_options(a: &super::ExportArgs) -> Result<WatermarkOptions> {
    let scope = match a.label_scope.as_str() {
        "synthesized" => LabelScope::Synthesized,
        "whole" => LabelScope::WholeVideo,
        s => anyhow::bail!("--label-scope `{s}`: expected synthesized or whole"),
    };
    anyhow::ensure!(
        a.label_size.is_finite() && a.label_opacity.is_finite(),
        "--label-size and --label-opacity must be numbers"
    );
    if a.label_size < MIN_LABEL_HEIGHT_FRAC || a.label_opacity < MIN_LABEL_OPACITY {
        eprintln!(
            "retake: note: the label is at least {MIN_LABEL_HEIGHT_FRAC} of the frame height and {MIN_LABEL_OPACITY} opaque; smaller values are raised"
        );
    }
    if a.label_size > MAX_LABEL_HEIGHT_FRAC {
        eprintln!(
            "retake: note: --label-size is at most {MAX_LABEL_HEIGHT_FRAC} of the frame height; {} is lowered to it",
            a.label_size
        );
    }
    if a.label_opacity > 1.0 {
        eprintln!(
            "retake: note: --label-opacity is at most 1 (opaque); {} is lowered to 1",
            a.label_opacity
        );
    }
    Ok(WatermarkOptions {
        label: LabelOptions {
            corner: corner(&a.label_corner)?,
            height_frac: a.label_size,
            opacity: a.label_opacity,
            ..LabelOptions::default()
        },
        scope,
    })
}

pub fn render_cmd(
    project: PathBuf,
    transcript: PathBuf,
    out: PathBuf,
    export: &super::ExportArgs,
    json: bool,
) -> Result<()> {
    let ctx = stderr_context("render");
    let renderer = export
        .renderer
        .unwrap_or_else(|| retake::engine::export::default_renderer(&project));
    let language = retake::engine::project::Project::open(&project)
        .map(|p| p.meta.language)
        .unwrap_or_else(|_| "en".into());
    let req = RenderRequest {
        voice: retake::engine::blend::VoiceChoice::from_arg(&export.voice, &language)?,
        project,
        transcript,
        out,
        renderer,
        consent: export.consent.clone(),
        watermark: watermark_options(export)?,
        reencode_all: export.reencode_all,
        signing: export.signing(),
    };
    super::analysis::note_mouth_prior("render");
    match render::render(&req, &ctx)? {
        RenderOutcome::Unedited(s) => {
            eprintln!(
                "render: wrote {} ({} frames, transcript unedited, no synthesized frames)",
                s.out.display(),
                s.frames
            );
            print_video_report(&s.video);
            if json {
                outln!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({
                        "out": s.out,
                        "frames": s.frames,
                        "synthesized_frames": 0,
                        "video": s.video,
                        "copied_s": s.video.copied_s,
                        "reencoded_s": s.video.reencoded_s,
                    }))?
                );
            }
        }
        RenderOutcome::Exported(s) => {
            let ranges: Vec<String> = s
                .synthetic_ranges
                .iter()
                .map(|r| format!("{:.2}–{:.2} s", r[0], r[1]))
                .collect();
            eprintln!(
                "render: wrote {} ({} frames, {:.2} s; {} synthesized frames [{}], watermarked; renderer {}; provenance {}); plan {:.1} s, sources {:.1} s, donors {:.1} s, GPU {:.1} s, watermark {:.1} s, decode+encode {:.1} s, total {:.1} s",
                s.out.display(),
                s.frames,
                s.duration_s,
                s.synthesized_frames,
                ranges.join(", "),
                s.renderer.name(),
                s.provenance.as_ref().map_or("none".into(), |p| p.display().to_string()),
                s.timings.plan_s,
                s.timings.sources_s,
                s.timings.donors_s,
                s.timings.render_s,
                s.timings.watermark_s,
                s.timings.encode_s,
                s.timings.total_s,
            );
            print_video_report(&s.video);
            if json {
                let mut value = serde_json::to_value(&s)?;
                if let Some(map) = value.as_object_mut() {
                    map.insert("copied_s".into(), s.video.copied_s.into());
                    map.insert("reencoded_s".into(), s.video.reencoded_s.into());
                }
                outln!("{}", serde_json::to_string_pretty(&value)?);
            }
        }
    }
    Ok(())
}

pub struct TimelineArgs {
    pub project: PathBuf,
    pub transcript: PathBuf,
    pub format: Option<String>,
    pub out: PathBuf,
    pub relative: bool,
    pub export: super::ExportArgs,
    pub json: bool,
}

pub fn timeline_cmd(args: TimelineArgs) -> Result<()> {
    use retake::engine::nle::{export_timeline, NleFormat, TimelineRequest};
    let format_name = args.format.clone().or_else(|| {
        args.out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_owned)
    });
    let format = format_name
        .as_deref()
        .and_then(NleFormat::parse)
        .with_context(|| {
            format!(
                "{}: say which timeline format with --format otio|fcpxml|edl (or name the file .otio, .fcpxml or .edl)",
                args.out.display()
            )
        })?;
    let ctx = stderr_context("timeline");
    let project = retake::engine::project::Project::open(&args.project)?;
    let text = render::read_transcript_text(&args.transcript)?;
    render::require_words(&args.transcript, &text)?;
    let edited =
        retake::transcript::word_edit::EditedTranscript::of_text(&project.transcript.words, &text);
    let voice =
        retake::engine::blend::VoiceChoice::from_arg(&args.export.voice, &project.meta.language)?;
    let (planner, plan) =
        retake::engine::export::plan_for_export(&project, &edited, voice, &ctx.sub(0.0, 0.1))?;
    let renderer = args
        .export
        .renderer
        .unwrap_or_else(|| retake::engine::export::default_renderer(&args.project));
    let summary = export_timeline(
        &project,
        retake::engine::export::Planned {
            edited: &edited,
            planner: &planner,
            plan: &plan,
        },
        &TimelineRequest {
            out: args.out.clone(),
            format,
            relative: args.relative,
            renderer,
            consent: args.export.consent.clone(),
            watermark: watermark_options(&args.export)?,
            signing: args.export.signing(),
        },
        &ctx.sub(0.1, 1.0),
    )?;
    eprintln!(
        "timeline: wrote {} ({}, {} clips, {} frames, {:.2} s; {} synthesized region file(s), watermarked)",
        summary.out.display(),
        format.extension(),
        summary.clips,
        summary.frames,
        summary.duration_s,
        summary.regions.len()
    );
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
    }
    Ok(())
}

/// Which output seconds were copied and which re-encoded, and why more was re-encoded.
fn print_video_report(v: &retake::engine::export::VideoReport) {
    let ranges = |r: &[[f64; 2]]| {
        r.iter()
            .map(|x| format!("{:.2}–{:.2} s", x[0], x[1]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    eprintln!(
        "render: video {:.2} s copied [{}], {:.2} s re-encoded [{}]",
        v.copied_s,
        ranges(&v.copied_ranges),
        v.reencoded_s,
        ranges(&v.reencoded_ranges)
    );
    if let Some(note) = &v.note {
        eprintln!("retake: note: {note}");
    }
    let a = &v.audio;
    if a.copied_s > 0.0 {
        eprintln!(
            "render: audio {:.2} s copied, {:.2} s encoded (moved ≤ {:.1} ms onto the packet grid)",
            a.copied_s, a.encoded_s, a.max_shift_ms
        );
    }
    if let Some(note) = &a.note {
        eprintln!("retake: note: {note}");
    }
}

pub fn verify_cmd(file: &Path, trust: &[PathBuf], json: bool) -> Result<()> {
    let anchors = trust
        .iter()
        .map(|p| {
            std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("{}: cannot read the trust anchor: {e}", p.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let report = verify_trusting(file, &anchors, &stderr_context("verify"))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    if report.c2pa.present {
        let ranges: Vec<String> = report
            .c2pa
            .synthetic_ranges
            .iter()
            .map(|r| format!("{:.2}–{:.2} s", r[0], r[1]))
            .collect();
        outln!(
            "{}: C2PA manifest {}{}",
            file.display(),
            report.c2pa.finding,
            if ranges.is_empty() {
                String::new()
            } else {
                format!("; declares synthesized ranges {}", ranges.join(", "))
            }
        );
    } else {
        outln!(
            "{}: no C2PA manifest ({})",
            file.display(),
            report.c2pa.finding
        );
    }
    if let Some(problem) = &report.metadata.provenance_problem {
        eprintln!("retake: note: provenance {problem}");
    }
    if report.watermarked {
        let ranges: Vec<String> = report
            .synthetic_ranges
            .iter()
            .map(|r| format!("{:.2}–{:.2} s", r[0], r[1]))
            .collect();
        outln!(
            "{}: made with retake — synthesized ranges {} (mark score {:.1}, threshold {:.1}){}",
            file.display(),
            ranges.join(", "),
            report.max_score,
            report.threshold,
            report
                .payload
                .map(|p| format!("; project {:08x}", p.project_id))
                .unwrap_or_default()
        );
    } else {
        outln!(
            "{}: no retake watermark found in {} frames (strongest score {:.1}, threshold {:.1}){}",
            file.display(),
            report.frames_checked,
            report.max_score,
            report.threshold,
            if report.metadata.synthetic_tag {
                "; but its MP4 tags say it is synthetically edited"
            } else {
                ""
            }
        );
    }
    Ok(())
}

pub fn reenact_cmd(args: ReenactArgs) -> Result<()> {
    if args.export.voice != "own" {
        eprintln!(
            "retake: note: --voice has no effect on reenact (a self-reenactment speaks no new words; the clip's own audio is kept)"
        );
    }
    let project = retake::engine::project::Project::open(&args.project)?;
    let rig = FaceRig::load(&args.project)?;
    let gpu = GpuContext::headless()?;
    let opts = ReenactOptions {
        renderer: args.renderer,
        frames: args.frames.as_deref().map(parse_range).transpose()?,
        train_frames: args.train_frames.as_deref().map(parse_range).transpose()?,
        neural: Some((args.project.clone(), project.meta.source.sha256.clone())),
    };
    let (w, h) = (project.meta.media.width, project.meta.media.height);
    let png_dir = args.png_dir.clone();
    for (path, kind) in [
        (args.out.as_deref(), OutputKind::Video),
        (png_dir.as_deref(), OutputKind::Folder),
    ] {
        if let Some(path) = path {
            check_output(
                path,
                kind,
                &[("source video", project.source_path())],
                Some(&args.project),
            )?;
        }
    }
    if let Some(d) = &png_dir {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    let ctx = stderr_context("reenact");
    let n = opts
        .frames
        .clone()
        .map_or(project.meta.media.frames, |r| r.end - r.start) as usize;
    let segments = [(0usize, n)];
    let watermark = watermark_options(&args.export)?;
    let mut writer = match &args.out {
        Some(out) => {
            anyhow::ensure!(
                args.export
                    .consent
                    .as_deref()
                    .is_some_and(|c| !c.trim().is_empty()),
                "{}: writing reenacted (synthesized) frames needs a consent statement (--consent \"…\")",
                out.display()
            );
            let spec = OutputSpec {
                fps: project.meta.media.fps_rational,
                width: w,
                height: h,
                audio: None,
                segments: &segments,
            };
            let consent = args.export.consent.clone().unwrap_or_default();
            let sealer = retake::engine::signing::Sealer::new(
                std::sync::Arc::new(args.export.signing().load()?),
                retake::engine::export::manifest_facts(
                    &project,
                    out,
                    &[[0.0, n as f64 / project.meta.media.fps.max(1e-9)]],
                    &consent,
                    opts.renderer,
                    "none (video only)",
                    "reenacted",
                ),
                out,
            );
            Some(MarkedWriter::with_spec(
                out, &project, &spec, &watermark, sealer,
            )?)
        }
        None => None,
    };
    let report = reenact(
        project.source_path(),
        &rig,
        &gpu,
        &opts,
        &ctx,
        |i, rgba, _, _| {
            if let Some(d) = &png_dir {
                if i.is_multiple_of(30) {
                    // Synthesized frames leave the program with the visible label.
                    let mut labelled = rgba.to_vec();
                    retake::engine::watermark::Label::new(w, h, &LabelOptions::default())
                        .and_then(|l| l.draw(&mut labelled))
                        .map_err(|e| ReenactError::Invalid(e.to_string()))?;
                    save_png(
                        &d.join(format!("{}-{i:05}.png", opts.renderer.name())),
                        &labelled,
                        w,
                        h,
                    )
                    .map_err(|e| ReenactError::Invalid(e.to_string()))?;
                }
            }
            if let Some(wr) = writer.as_mut() {
                let mut pixels = rgba.to_vec();
                wr.mark(&mut pixels, 0)
                    .map_err(|e| ReenactError::Invalid(e.to_string()))?;
                wr.send_rgba(&pixels, w, h)?;
            }
            Ok(())
        },
    )?;
    if let Some(wr) = writer {
        let out = wr.finish(&[])?;
        let record =
            retake::engine::export::Provenance::reenactment(retake::engine::export::Reenactment {
                project: &project,
                out: &out,
                frames: opts.frames.clone().unwrap_or(0..project.meta.media.frames),
                renderer: opts.renderer,
                consent: args.export.consent.as_deref().unwrap_or_default(),
                watermark: &watermark,
                project_id: retake::engine::export::project_id(&project),
            })
            .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
        let provenance = record.write_beside(&out)?;
        eprintln!(
            "reenact: wrote {} (watermarked) and {}",
            out.display(),
            provenance.display()
        );
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else if report.frames_rendered == 0 {
        eprintln!(
            "reenact ({}, {}): no frame could be rendered ({} kept as they are: no usable face, or no donor a second away); no error to report",
            report.renderer.name(),
            report.adapter,
            report.frames_skipped
        );
    } else {
        eprintln!(
            "reenact ({}, {}): {} frames rendered, {} kept; RMSE mask {:.4}, full {:.4}, mouth {:.4}; {:.1} ms/frame",
            report.renderer.name(),
            report.adapter,
            report.frames_rendered,
            report.frames_skipped,
            report.rmse_mask,
            report.rmse_full,
            report.rmse_mouth,
            report.render_ms
        );
    }
    Ok(())
}

/// Write an RGBA8 picture as PNG (atomically).
pub fn save_png(path: &Path, rgba: &[u8], w: u32, h: u32) -> Result<()> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        writer.write_image_data(rgba)?;
    }
    retake::engine::atomic::write_atomic(path, &bytes)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}
