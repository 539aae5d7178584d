//! `retake reenact` and `retake verify`: thin wrappers over `engine::export`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use retake::engine::compose::{FaceRig, RendererKind};
use retake::engine::export::reenact::{reenact, ReenactOptions};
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
    pub json: bool,
}

pub fn reenact_cmd(args: ReenactArgs) -> Result<()> {
    let project = retake::engine::project::Project::open(&args.project)?;
    let rig = FaceRig::load(&args.project)?;
    let gpu = GpuContext::headless()?;
    let opts = ReenactOptions {
        renderer: args.renderer,
        frames: args.frames.as_deref().map(parse_range).transpose()?,
        train_frames: args.train_frames.as_deref().map(parse_range).transpose()?,
    };
    let (w, h) = (project.meta.media.width, project.meta.media.height);
    let png_dir = args.png_dir.clone();
    if let Some(d) = &png_dir {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    let ctx = stderr_context("reenact");
    let report = reenact(
        project.source_path(),
        &rig,
        &gpu,
        &opts,
        &ctx,
        |i, rgba, _| {
            if let Some(d) = &png_dir {
                if i % 30 == 0 {
                    save_png(
                        &d.join(format!("{}-{i:05}.png", opts.renderer.name())),
                        rgba,
                        w,
                        h,
                    )
                    .map_err(|e| {
                        retake::engine::export::reenact::ReenactError::Invalid(e.to_string())
                    })?;
                }
            }
            Ok(())
        },
    )?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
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
