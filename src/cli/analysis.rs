//! Subcommands over the analysis stages: viseme search, corpus statistics, the search
//! benchmark and face tracking. Thin adapters; the work is in `retake::engine`.

use anyhow::{anyhow, Result};
use std::path::Path;
use std::sync::Arc;

use retake::engine::face::{fit_video, FitVideoOptions, TrackVideoOptions};
use retake::engine::job::JobContext;
use retake::engine::phonetics;
use retake::engine::project::Project;
use retake::engine::search::{
    self, corpus_stats, parse_durations, write_corpus_stats, BenchOptions, Corpus, DurationModel,
    Query, SearchParams, StatsOptions,
};
use retake::transcript::G2p;

use super::progress::stderr_context;

fn project_corpus(project: &Path) -> Result<Corpus> {
    let p = Project::open(project)?;
    let corpus = match &p.transcript.alignment {
        Some(a) => Corpus::from_alignment(a),
        None => Corpus::from_words(&p.transcript.words),
    };
    corpus.map_err(|e| anyhow!("{}: {e}", project.display()))
}

pub struct SearchArgs<'a> {
    pub project: Option<&'a Path>,
    pub corpus: Option<&'a Path>,
    pub query: Option<&'a str>,
    pub text: Option<&'a str>,
    pub durations: Option<&'a str>,
    pub json: bool,
}

pub fn search(a: SearchArgs) -> Result<()> {
    let corpus = match (a.project, a.corpus) {
        (Some(p), _) => project_corpus(p)?,
        (None, Some(file)) => {
            let text =
                std::fs::read_to_string(file).map_err(|e| anyhow!("{}: {e}", file.display()))?;
            Corpus::from_phones_json(&text).map_err(|e| anyhow!("{}: {e}", file.display()))?
        }
        (None, None) => return Err(anyhow!("give --project PROJECT or --corpus PHONES.json")),
    };
    let model = DurationModel::from_corpus(&corpus);
    let query = match (a.query, a.text) {
        (Some(q), _) => {
            let d = a.durations.map(parse_durations).transpose()?;
            Query::parse(q, d.as_deref(), &model, None)?
        }
        (None, Some(t)) => {
            let espeak = phonetics::EspeakNg::default();
            let g2p = G2p::new(phonetics::dictionary()?, &espeak, "en");
            Query::from_text(t, &g2p, &model, None)?
        }
        (None, None) => return Err(anyhow!("give --query \"F AA1 K S\" or --text WORDS")),
    };
    let result = search::search(
        Arc::new(corpus),
        &query,
        SearchParams::default(),
        &JobContext::silent(),
    )?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        out!("{result}");
    }
    Ok(())
}

pub fn corpus_stats_cmd(project: &Path, out: &Path, json: bool) -> Result<()> {
    use retake::engine::output_guard::{check_output, OutputKind};
    check_output(out, OutputKind::Folder, &[], None)?;
    let corpus = project_corpus(project)?;
    let stats = corpus_stats(&corpus, &StatsOptions::default());
    let written = write_corpus_stats(&stats, out)?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&stats)?);
    } else {
        out!("{stats}");
    }
    for f in written {
        eprintln!("corpus-stats: wrote {}", f.display());
    }
    Ok(())
}

pub fn bench_search(text_file: &Path, json: bool) -> Result<()> {
    let text =
        std::fs::read_to_string(text_file).map_err(|e| anyhow!("{}: {e}", text_file.display()))?;
    let report = search::benchmark(
        &text,
        &BenchOptions::default(),
        SearchParams::default(),
        &stderr_context("bench-search"),
    )?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        out!("{report}");
    }
    Ok(())
}

pub fn track(video: &Path, json_out: Option<&Path>, max_frames: Option<u32>) -> Result<()> {
    if let Some(out) = json_out {
        use retake::engine::output_guard::{check_output, OutputKind};
        check_output(out, OutputKind::Other, &[("video", video)], None)?;
    }
    let options = FitVideoOptions {
        track: TrackVideoOptions {
            max_frames,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = fit_video(video, &options, &stderr_context("track"))?;
    if let Some(out) = json_out {
        let frames: Vec<serde_json::Value> = r
            .report
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let fit = r.params.smoothed.get(i);
                let gamma = r
                    .lighting
                    .as_ref()
                    .and_then(|l| l.gamma.get(i).copied().flatten());
                serde_json::json!({
                    "index": f.index,
                    "face": f.face,
                    "score": f.score,
                    "landmarks": f.landmarks,
                    "usable": fit.map(|x| x.usable),
                    "fit_residual_iod": fit.map(|x| x.residual).filter(|x| x.is_finite()),
                    "pose": fit.map(|x| &x.pose),
                    "expression": fit.map(|x| &x.expression),
                    "illumination": gamma.map(|g| g.to_vec()),
                })
            })
            .collect();
        let doc = serde_json::json!({
            "source": video,
            "fps_processed": r.report.fps_processed,
            "expression_components": r.params.model.components(),
            "frames": frames,
        });
        let bytes = serde_json::to_vec(&doc)?;
        retake::engine::atomic::write_atomic(out, &bytes)
            .map_err(|e| anyhow!("{}: {e}", out.display()))?;
    }
    eprintln!(
        "track: {} of {} frames with a face, {:.1} frames/s tracking",
        r.report.frames_with_face(),
        r.report.frames.len(),
        r.report.fps_processed
    );
    Ok(())
}

/// Says on stderr when the user's installed mouth prior shapes new words' mouths
/// (`retake mouth-prior --install`), so a plan or render that differs is explained.
pub fn note_mouth_prior(stage: &str) {
    if let (Some(prior), Some(path)) = (
        retake::engine::blend::MouthPrior::installed(),
        retake::engine::blend::installed_mouth_prior(),
    ) {
        eprintln!(
            "{stage}: mouth model pulled towards the installed mouth prior {} ({} recordings, {} frames)",
            path.display(),
            prior.sources.len(),
            prior.frames
        );
    }
}

pub fn plan(project: &Path, transcript: &Path, voice: &str, json: bool) -> Result<()> {
    let p = Project::open(project)?;
    let text = retake::engine::render::read_transcript_text(transcript)?;
    retake::engine::render::require_words(transcript, &text)?;
    let face = retake::engine::blend::ProjectFaceParams::load(project)?;
    let params = face
        .as_ref()
        .map(|f| f as &dyn retake::engine::blend::FrameParams);
    note_mouth_prior("plan");
    let options = retake::engine::blend::PlanOptions {
        voice: retake::engine::blend::VoiceChoice::from_arg(voice, &p.meta.language)?,
        mouth_prior: retake::engine::blend::MouthPrior::installed(),
        ..Default::default()
    };
    let plan = retake::engine::blend::Planner::open(&p, params, options)?
        .plan(&text, &stderr_context("plan"))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&plan)?);
    } else {
        let edited = plan
            .regions
            .iter()
            .filter(|r| r.kind != retake::timeline::plan::RegionKind::Copy)
            .count();
        outln!(
            "{} frames at {:.3} fps ({:.3} s), {} audio samples at {} Hz, {} regions ({edited} edited), new words: {}, expressions {}",
            plan.frames.len(),
            plan.fps,
            plan.duration_s,
            plan.audio_samples,
            plan.sample_rate,
            plan.regions.len(),
            plan.voice,
            if plan.expressions_available { "from the face track" } else { "not available (no face parameters yet)" }
        );
    }
    Ok(())
}
