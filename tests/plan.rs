//! Acceptance (issue 7) on real aligned clips: deleting words shortens audio and video by
//! the deleted words' span ± 1 frame; every plan of a random edit has audio and video of
//! equal length; new words come out as own voice from matched corpus ranges.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::OnceLock;

use proptest::prelude::*;
use retake::engine::blend::{PlanOptions, Planner};
use retake::engine::eval::leave_one_out::{p99, seam_steps, within_steps};
use retake::engine::eval::{LeaveOneOutOptions, LeaveOneOutReport, Warp};
use retake::engine::job::JobContext;
use retake::engine::project::Project;
use retake::engine::voice;
use retake::timeline::plan::{audio_samples_for_frames, AudioSource, RegionKind};

const CLIP_D_TEXT: &str = "It's a bit like beer that's gone off. And it's not as salty as the \
stuff you buy in the supermarket. But it's not right. You wouldn't have that for breakfast \
and go out and have a good day.";

/// An annotated project of `clip` in a temp dir kept for the whole test run.
fn project(clip: &str, text: &str) -> Option<Project> {
    let dir = tempfile::tempdir().unwrap().keep();
    let out = common::annotated_text(clip, text, &dir)?;
    Some(Project::open(&out).unwrap())
}

fn clip_d() -> Option<&'static Project> {
    static P: OnceLock<Option<Project>> = OnceLock::new();
    P.get_or_init(|| project("clip-d.mp4", CLIP_D_TEXT))
        .as_ref()
}

fn clip_a() -> Option<&'static Project> {
    static P: OnceLock<Option<Project>> = OnceLock::new();
    P.get_or_init(|| {
        let text = common::media_text("clip-a.transcript.auto.txt")?;
        project("clip-a.mp4", &text)
    })
    .as_ref()
}

/// The face parameters annotate stored for `p`.
fn face_params(p: &Project) -> retake::engine::blend::ProjectFaceParams {
    retake::engine::blend::ProjectFaceParams::load(p.dir())
        .unwrap()
        .expect("annotate stores face parameters")
}

fn texts(p: &Project) -> Vec<String> {
    p.transcript.words.iter().map(|w| w.text.clone()).collect()
}

/// Deletes words `range` and checks the lengths; returns (shortening, words' duration).
fn delete_check(p: &Project, range: std::ops::Range<usize>) -> (f64, f64) {
    let planner = Planner::open(p, None, PlanOptions::default()).unwrap();
    let ctx = JobContext::silent();
    let all = texts(p);
    let src = planner.plan(&all.join(" "), &ctx).unwrap();
    let mut kept = all.clone();
    kept.drain(range.clone());
    let plan = planner.plan(&kept.join(" "), &ctx).unwrap();
    plan.check().unwrap();
    let w = &p.transcript.words;
    let word_start = w[range.start].start.unwrap().0;
    let word_end = w[range.end - 1].end.unwrap().0;
    // The cut before and after sits in the pause around the words (at its quietest point).
    let pause_before = word_start - w[range.start - 1].end.unwrap().0;
    let pause_after = w[range.end].start.unwrap().0 - word_end;
    let frame = 1.0 / plan.fps;
    let short = src.duration_s - plan.duration_s;
    let dur = word_end - word_start;
    let audio_short = (src.audio_samples - plan.audio_samples) as f64 / plan.sample_rate as f64;
    eprintln!(
        "deleted {:?}: words {dur:.3} s (pauses {pause_before:.3} / {pause_after:.3} s), video −{short:.3} s, audio −{audio_short:.3} s",
        &all[range.clone()]
    );
    assert!(short >= dur - frame && short <= dur + pause_before + pause_after + frame);
    assert!((audio_short - short).abs() <= frame);
    let audio = voice::render_project(&plan, p).unwrap();
    assert_eq!(
        audio.len() as u64,
        plan.audio_samples * plan.channels as u64
    );
    assert!(audio.iter().all(|s| s.is_finite()));
    (short, dur)
}

/// Annotate keeps the source's cuts in the project (`cache/cuts.json`); a planner takes them
/// from there, and they are what a fresh scan of the pauses finds. A stale cache (another
/// setting) is not used.
#[test]
fn cuts_are_cached_by_annotate_and_match_a_fresh_scan() {
    let Some(p) = clip_d() else {
        return;
    };
    let cache = p.dir().join("cache").join("cuts.json");
    assert!(cache.is_file(), "annotate wrote {}", cache.display());
    let planner = Planner::open(p, None, PlanOptions::default()).unwrap();
    let key = planner.cuts_key();
    let cached = retake::engine::project::cuts_cache::read(p, &key).expect("made for this key");
    assert_eq!(*planner.source_cuts(), cached);
    // A planner of a copy of the project without the cache scans the pauses itself.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.retake");
    std::fs::create_dir_all(copy.join("cache")).unwrap();
    for f in ["project.json", "transcript.json"] {
        std::fs::copy(p.dir().join(f), copy.join(f)).unwrap();
    }
    let copied = Project::open(&copy).unwrap();
    let fresh = Planner::open(&copied, None, PlanOptions::default()).unwrap();
    assert!(retake::engine::project::cuts_cache::read(&copied, &key).is_none());
    assert_eq!(
        *fresh.source_cuts(),
        cached,
        "the cache holds what a scan finds"
    );
    // Another cut setting is another key: the cache is not taken for it.
    let other = Planner::open(
        p,
        None,
        PlanOptions {
            cut_slack_s: 0.02,
            ..PlanOptions::default()
        },
    )
    .unwrap();
    assert_ne!(other.cuts_key(), key);
}

#[test]
fn deleting_words_shortens_audio_and_video_by_their_span() {
    if let Some(p) = clip_d() {
        // "beer" and "that's gone" (inside a sentence; tight joins).
        let (short, dur) = delete_check(p, 4..5);
        assert!((short - dur).abs() <= 1.0 / 25.0 + 0.03, "{short} vs {dur}");
        delete_check(p, 5..7);
    }
    if let Some(p) = clip_a() {
        delete_check(p, 10..13);
        delete_check(p, 30..31);
    }
}

#[test]
fn new_words_are_own_voice_from_matched_corpus_ranges() {
    let Some(p) = clip_d() else { return };
    let planner = Planner::open(p, None, PlanOptions::default()).unwrap();
    let text = CLIP_D_TEXT.replace("like beer", "like salty beer");
    let plan = planner.plan(&text, &JobContext::silent()).unwrap();
    plan.check().unwrap();
    assert!(!plan.expressions_available);
    let r = plan
        .regions
        .iter()
        .find(|r| r.kind == RegionKind::Synthesized)
        .expect("a synthesized region");
    assert!(!r.matches.is_empty());
    let units: Vec<_> = plan
        .audio
        .iter()
        .filter_map(|a| match &a.source {
            AudioSource::OwnVoice { units, .. } => Some(units.clone()),
            _ => None,
        })
        .flatten()
        .collect();
    assert!(!units.is_empty());
    let rate = plan.sample_rate as f64;
    for u in &units {
        let (a, b) = (
            u.source_start as f64 / rate,
            (u.source_start + u.source_len()) as f64 / rate,
        );
        assert!(
            r.matches
                .iter()
                .any(|m| a >= m.source_start_s - 1e-3 && b <= m.source_end_s + 1e-3),
            "unit {a:.3}..{b:.3} s is not inside a matched corpus range"
        );
    }
    let audio = voice::render_project(&plan, p).unwrap();
    assert_eq!(
        audio.len() as u64,
        plan.audio_samples * plan.channels as u64
    );
    let v = serde_json::to_value(&plan).unwrap();
    for k in [
        "fps",
        "duration_s",
        "sample_rate",
        "audio_samples",
        "regions",
        "frames",
    ] {
        assert!(v.get(k).is_some(), "JSON lacks {k}");
    }
    assert_eq!(v["frames"].as_array().unwrap().len(), plan.frames.len());
}

#[derive(Debug, Clone)]
enum Op {
    Delete(usize, usize),
    Move(usize, usize, usize),
    Insert(usize, usize),
}

fn ops() -> impl Strategy<Value = Vec<Op>> {
    let op = prop_oneof![
        (0..40usize, 1..4usize).prop_map(|(a, n)| Op::Delete(a, n)),
        (0..40usize, 1..4usize, 0..40usize).prop_map(|(a, n, t)| Op::Move(a, n, t)),
        (0..40usize, 0..4usize).prop_map(|(a, w)| Op::Insert(a, w)),
    ];
    proptest::collection::vec(op, 1..4)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn audio_and_video_lengths_are_equal_in_every_plan(ops in ops()) {
        let Some(p) = clip_d() else { return Ok(()) };
        let mut w = texts(p);
        for op in ops {
            if w.is_empty() { break; }
            match op {
                Op::Delete(a, n) => { let a = a % w.len(); let e = (a + n).min(w.len()); w.drain(a..e); }
                Op::Move(a, n, t) => {
                    let a = a % w.len(); let e = (a + n).min(w.len());
                    let run: Vec<String> = w.drain(a..e).collect();
                    let t = t % (w.len() + 1);
                    w.splice(t..t, run);
                }
                Op::Insert(a, k) => { let a = a % (w.len() + 1); w.insert(a, ["salty", "beer", "day", "good"][k].into()); }
            }
        }
        let planner = Planner::open(p, None, PlanOptions::default()).unwrap();
        let plan = planner.plan(&w.join(" "), &JobContext::silent()).unwrap();
        prop_assert_eq!(plan.check(), Ok(()));
        prop_assert_eq!(
            plan.audio_samples,
            audio_samples_for_frames(plan.frames.len() as u64, plan.sample_rate, plan.fps_rational)
        );
        let audio = voice::render_project(&plan, p).unwrap();
        prop_assert_eq!(audio.len() as u64, plan.audio_samples * plan.channels as u64);
    }
}

/// Issue #7 acceptance 2: the 99th percentile of frame-to-frame expression change at seams
/// is at most the 99th percentile within untouched footage, on clip-a with its fitted face,
/// over single- and double-word deletions (both reported:
/// `cargo test --test plan -- --nocapture seam`).
#[test]
fn seams_are_no_rougher_than_the_clips_own_motion() {
    let Some(p) = clip_a() else { return };
    let face = face_params(p);
    let params: &dyn retake::engine::blend::FrameParams = &face;
    let planner = Planner::open(p, Some(params), PlanOptions::default()).unwrap();
    let ctx = JobContext::silent();
    let all = texts(p);
    // Untouched footage: consecutive source frames; the same measure as
    // `retake eval --leave-one-out`'s seam ratio.
    let within = within_steps(params, p.meta.media.frames);
    let mut seams = Vec::new();
    let mut edits = 0;
    for start in (2..all.len() - 3).step_by(3) {
        for len in [1usize, 2] {
            let mut kept = all.clone();
            kept.drain(start..start + len);
            let plan = planner.plan(&kept.join(" "), &ctx).unwrap();
            edits += 1;
            seams.extend(seam_steps(&plan));
        }
    }
    assert!(!seams.is_empty());
    let (a, b) = (p99(seams.clone()).unwrap(), p99(within.clone()).unwrap());
    eprintln!(
        "clip-a seam smoothness over {edits} deletions: p99 frame-to-frame |Δδ| at seams {a:.4} ({} steps) vs within untouched footage {b:.4} ({} steps)",
        seams.len(),
        within.len()
    );
    assert!(a <= b, "seams p99 {a:.4} > untouched p99 {b:.4}");
}

fn clip_b() -> Option<&'static Project> {
    static P: OnceLock<Option<Project>> = OnceLock::new();
    P.get_or_init(|| {
        let text = common::media_text("clip-b.transcript.auto.txt")?;
        project("clip-b.mp4", &text)
    })
    .as_ref()
}

/// Leave-one-out (`retake eval --leave-one-out`, `engine::eval::leave_one_out`): every
/// sentence planned from its own text as new words, with its own phones removed from the
/// corpus (`held_out`; else left in, for the ceiling) and from what the mouth model learns;
/// r between planned and real mouth opening over it. `mouth_model` is
/// [`PlanOptions::mouth_model`] (0: the paper's blending of matched frames alone). Prints
/// what the report holds beyond r.
fn leave_one_out(p: &Project, warp: Warp, held_out: bool, mouth_model: f64) -> LeaveOneOutReport {
    let options = LeaveOneOutOptions {
        fraction: 1.0,
        warp,
        held_out,
        mouth_model,
        mouth_prior: None,
    };
    let report = retake::engine::eval::leave_one_out(p, &options, &JobContext::silent())
        .unwrap_or_else(|e| panic!("{}: {e}", p.dir().display()));
    if warp == Warp::Phone {
        // Estimated without the held-out sentence, like everything else.
        eprintln!(
            "visual lead estimated from the rest: {:.3} s",
            report.sentences[0].visual_lead_s
        );
    }
    for s in &report.skipped {
        eprintln!("  sentence \"{}\": not scored: {}", s.text, s.reason);
    }
    if warp == Warp::Phone && held_out {
        for s in &report.sentences {
            // How much the planned mouth moves, against the real one (1: as much).
            eprintln!(
                "  mouth model {mouth_model}: std of planned / real opening {:.3} over \"{}\"",
                s.spread, s.text
            );
        }
    }
    report
}

/// Issue #7 acceptance 3, reported for every sentence of clip-a and clip-b:
/// `cargo test --release --test plan -- --nocapture leave_one_out`. The acceptance asks
/// r ≥ 0.6 on clip-a; this test holds clip-a's frame-weighted r over its sentences to it.
/// Measured with the estimated visual lead, the speaker's pronunciations (typed words in
/// connected speech: weak forms of function words, verb readings of heteronyms), the
/// speaker's mouth model (ridge penalty by cross-validation, weight 0.7) blended in and the
/// articulation restored (the default): clip-a 0.644 frame-weighted, clip-b 0.529 (with the
/// penalty fixed at 10 and weight 0.5: 0.619 and 0.513); the paper's blending of matched
/// frames alone 0.562 and 0.436. Floors: clip-a 0.62, clip-b 0.5 (measured less a margin
/// for the run-to-run noise of the parallel fit; issue 25 asks 0.65 on clip-a). Earlier
/// measurements: without the lead 0.43 and 0.17; with the sentence left in the corpus 0.90
/// and 0.82 (`leave_one_out_ceiling`). The test prints every r, with a word-level and a
/// phone-level time warp, and fails if clip-a falls below the acceptance, the mouth model
/// stops helping, or clip-b loses the lead (its floor is above the no-lead number).
#[test]
fn leave_one_out_mouth_opening_follows_the_real_one() {
    let default = PlanOptions::default().mouth_model;
    for (name, p) in [("clip-a", clip_a()), ("clip-b", clip_b())] {
        let Some(p) = p else { return };
        let word = leave_one_out(p, Warp::Word, true, default);
        eprintln!("{name}: word-level warp: frame-weighted r {:.3}", word.r);
        let rs = leave_one_out(p, Warp::Phone, true, default);
        assert!(
            !rs.sentences.is_empty(),
            "{name}: no sentence could be planned"
        );
        for s in &rs.sentences {
            eprintln!(
                "{name}: r = {:.3} over {} frames: \"{}\"",
                s.r, s.frames, s.text
            );
        }
        let weighted = rs.r;
        eprintln!(
            "{name}: leave-one-out mouth opening r: median {:.3}, frame-weighted mean {weighted:.3} over {} sentences; {} of them ≥ 0.6",
            rs.median_r,
            rs.sentences.len(),
            rs.sentences.iter().filter(|s| s.r >= 0.6).count()
        );
        let paper = leave_one_out(p, Warp::Phone, true, 0.0).r;
        eprintln!("{name}: matched frames alone (mouth model off): frame-weighted r {paper:.3}");
        assert!(
            weighted > paper + 0.02,
            "{name}: the mouth model should improve the planned mouth (r {weighted:.3} with it, {paper:.3} without)"
        );
        let floor = if name == "clip-a" { 0.62 } else { 0.5 };
        assert!(
            weighted >= floor,
            "{name}: planned mouth follows the real one too little (r {weighted:.3} < {floor})"
        );
    }
}

/// The piece that plays a take: the take's index, its first sample, the piece.
fn take_piece(
    plan: &retake::timeline::plan::Plan,
) -> (usize, u64, &retake::timeline::plan::AudioPiece) {
    plan.audio
        .iter()
        .find_map(|p| match p.source {
            AudioSource::Take { take, start } => Some((take as usize, start, p)),
            _ => None,
        })
        .expect("a piece that plays the take")
}

/// Output samples inside a take piece (away from its fades) are the take's samples × gain,
/// and the new words' output span is the take's span of them (± 1 frame).
fn check_take_plan(
    p: &Project,
    plan: &retake::timeline::plan::Plan,
    new_words: std::ops::Range<usize>,
    take_span_s: f64,
) {
    plan.check().unwrap();
    let planner_audio = {
        let planner = Planner::open(p, None, PlanOptions::default()).unwrap();
        planner.clip().audio.to_vec()
    };
    let out = voice::render(plan, &planner_audio);
    let (take, start, piece) = take_piece(plan);
    let ch = plan.channels as usize;
    let samples = &plan.takes[take].samples;
    assert!(plan.takes[take].frames > 0);
    let from = piece.fade_in as u64 + 1;
    let to = piece.len.saturating_sub(piece.fade_out as u64 + 1);
    assert!(to > from + 1000, "a long enough piece");
    let mut worst = 0f32;
    for k in from..to {
        for c in 0..ch {
            let o = out[((piece.out_start + k) as usize) * ch + c];
            let t = samples[((start + k) as usize) * ch + c] * piece.gain;
            worst = worst.max((o - t).abs());
        }
    }
    assert!(worst < 1e-5, "output differs from the take by {worst}");
    let w = &plan.word_times;
    let span = w[new_words.end - 1][1] - w[new_words.start][0];
    assert!(
        (span - take_span_s).abs() <= 1.0 / plan.fps + 1e-6,
        "new words last {span:.3} s in the output, {take_span_s:.3} s in the take"
    );
    assert!(plan
        .regions
        .iter()
        .any(|r| r.kind == RegionKind::Synthesized && !r.matches.is_empty()));
}

#[test]
fn tts_voice_speaks_new_words_and_the_video_follows_it() {
    let Some(p) = clip_a() else { return };
    let mut words = texts(p);
    let at = words.iter().position(|w| w == "Shanghai").unwrap();
    words.insert(at, "beautiful".into());
    let options = PlanOptions {
        voice: retake::engine::blend::VoiceChoice::Tts { voice: "en".into() },
        ..PlanOptions::default()
    };
    let planner = Planner::open(p, None, options).unwrap();
    let plan = planner
        .plan(&words.join(" "), &JobContext::silent())
        .unwrap();
    assert!(plan.voice.contains("espeak-ng"), "{}", plan.voice);
    assert_eq!(plan.takes.len(), 1);
    // The same utterance aligned on its own gives the span the video must follow.
    let t = voice::take::tts_take("beautiful", "en", plan.sample_rate, plan.channels).unwrap();
    let span = t.words[0][1] - t.words[0][0];
    check_take_plan(p, &plan, at..at + 1, span);
}

#[test]
fn recorded_take_is_aligned_and_played_as_recorded() {
    let Some(p) = clip_a() else { return };
    // The take: the speaker's own "for both of us" cut out of the source into a WAV.
    let w = &p.transcript.words;
    let i = w.iter().position(|x| x.text == "both").unwrap();
    let (t0, t1) = (
        w[i - 1].start.unwrap().0 - 0.15,
        w[i + 2].end.unwrap().0 + 0.15,
    );
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("take.wav");
    let o = std::process::Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-y",
            "-ss",
            &format!("{t0:.3}"),
            "-to",
            &format!("{t1:.3}"),
            "-i",
        ])
        .arg(p.source_path())
        .args(["-vn", "-c:a", "pcm_s16le"])
        .arg(&wav)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut words = texts(p);
    let at = words.iter().position(|x| x == "Shanghai").unwrap() + 1;
    for (k, x) in ["for", "both", "of", "us"].iter().enumerate() {
        words.insert(at + k, x.to_string());
    }
    let options = PlanOptions {
        voice: retake::engine::blend::VoiceChoice::Recorded { path: wav.clone() },
        ..PlanOptions::default()
    };
    let planner = Planner::open(p, None, options).unwrap();
    let plan = planner
        .plan(&words.join(" "), &JobContext::silent())
        .unwrap();
    assert!(plan.voice.contains("take.wav"), "{}", plan.voice);
    let t = voice::take::recorded_take(
        &wav,
        "for both of us",
        plan.sample_rate,
        plan.channels,
        &JobContext::silent(),
    )
    .unwrap();
    let span = t.words[3][1] - t.words[0][0];
    // The take's words are the source's: the aligner finds them about where they were cut.
    let src_span = w[i + 2].end.unwrap().0 - w[i - 1].start.unwrap().0;
    assert!(
        (span - src_span).abs() < 0.12,
        "take {span:.3} s vs source {src_span:.3} s"
    );
    check_take_plan(p, &plan, at..at + 4, span);

    // A recording that is not speech is refused with a message naming the file.
    let silent = dir.path().join("silent.wav");
    let o = std::process::Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-y",
            "-f",
            "lavfi",
            "-i",
            "anullsrc=r=16000:cl=mono",
            "-t",
            "1",
        ])
        .arg(&silent)
        .output()
        .unwrap();
    assert!(o.status.success());
    let options = PlanOptions {
        voice: retake::engine::blend::VoiceChoice::Recorded {
            path: silent.clone(),
        },
        ..PlanOptions::default()
    };
    let e = Planner::open(p, None, options)
        .unwrap()
        .plan(&words.join(" "), &JobContext::silent())
        .unwrap_err()
        .to_string();
    assert!(e.contains("silent.wav"), "{e}");
}

/// Benchmark (issue 9, keystroke → preview): planning a one-word insertion in clip-a with a
/// planner opened once, as the editor keeps it. `cargo test --release --test plan --
/// --ignored --nocapture plan_latency`.
#[test]
#[ignore]
fn plan_latency_of_a_one_word_insertion() {
    let Some(p) = clip_a() else { return };
    let face = face_params(p);
    let t = std::time::Instant::now();
    let planner = Planner::open(p, Some(&face), PlanOptions::default()).unwrap();
    let open_ms = t.elapsed().as_secs_f64() * 1000.0;
    let text = texts(p).join(" ");
    let edited = text.replacen("the first time", "the very first time", 1);
    assert_ne!(edited, text);
    let ctx = JobContext::silent();
    let mut ms = Vec::new();
    for _ in 0..15 {
        let t = std::time::Instant::now();
        let plan = planner.plan(&edited, &ctx).unwrap();
        ms.push(t.elapsed().as_secs_f64() * 1000.0);
        assert!(plan
            .regions
            .iter()
            .any(|r| r.kind == RegionKind::Synthesized));
    }
    let first = ms[0];
    ms.sort_by(f64::total_cmp);
    eprintln!(
        "plan of a one-word insertion in clip-a: open {open_ms:.1} ms, first {first:.1} ms, median {:.1} ms, min {:.1} ms",
        ms[ms.len() / 2],
        ms[0]
    );
}

/// What the measurement itself loses: the same plans and comparison with the sentence left
/// in the corpus (so the search can reuse its own frames). Its r is the ceiling the
/// leave-one-out r is read against (clip-a ≈ 0.90, 0.86 with dictionary pronunciations
/// only: the duration model's retiming, pauses the query does not have and seam fades cost
/// the rest). `cargo test --release --test plan -- --ignored --nocapture ceiling`
#[test]
#[ignore = "benchmark: reports the ceiling of the leave-one-out measurement"]
fn leave_one_out_ceiling() {
    for (name, p) in [("clip-a", clip_a()), ("clip-b", clip_b())] {
        let Some(p) = p else { return };
        for mouth_model in [0.0, PlanOptions::default().mouth_model] {
            let rs = leave_one_out(p, Warp::Phone, false, mouth_model);
            let each: Vec<String> = rs.sentences.iter().map(|x| format!("{:.3}", x.r)).collect();
            eprintln!(
                "{name}: sentence kept in the corpus, mouth model weight {mouth_model}: frame-weighted r {:.3} ({})",
                rs.r,
                each.join(" ")
            );
            assert!(
                rs.r > 0.7,
                "{name}: with its own frames available the plan should follow the real mouth"
            );
        }
    }
}

/// The tracks panel's output timeline on a real edit of clip-a: every kept word's source
/// span maps (through the plan's source audio, at its own length) onto the output time the
/// plan gives that word, deleted words map nowhere, and the deletion is one cut.
#[test]
fn kept_words_map_to_where_the_plan_says_them() {
    use retake::timeline::output_map::{cuts, items_in_output, source_spans};
    let Some(p) = clip_a() else { return };
    let planner = Planner::open(p, None, PlanOptions::default()).unwrap();
    let all = texts(p);
    let mut kept = all.clone();
    kept.drain(30..32);
    let plan = planner
        .plan(&kept.join(" "), &JobContext::silent())
        .unwrap();
    let spans = source_spans(&plan);
    let words = &p.transcript.words;
    let timed: Vec<[f64; 2]> = words
        .iter()
        .map(|w| [w.start.unwrap().0, w.end.unwrap().0])
        .collect();
    let mapped = items_in_output(&spans, &timed, |w| *w, [0.0, plan.duration_s]);
    for i in 0..words.len() {
        let here: Vec<[f64; 2]> = mapped.iter().filter(|m| m.0 == i).map(|m| m.1).collect();
        if (30..32).contains(&i) {
            assert!(
                here.is_empty(),
                "deleted \"{}\" still plays at {here:?}",
                all[i]
            );
            continue;
        }
        let target = if i < 30 { i } else { i - 2 };
        let [o0, o1] = plan.word_times[target];
        assert_eq!(here.len(), 1, "\"{}\" plays {here:?}", all[i]);
        let [a, b] = here[0];
        // The plan's word times run from cut to cut; a cut may sit up to the slack inside
        // the aligned word (which then plays that much shorter).
        let slack = PlanOptions::default().cut_slack_s + 1e-3;
        assert!(
            a >= o0 - slack
                && b <= o1 + slack
                && (b - a - (timed[i][1] - timed[i][0])).abs() < slack,
            "\"{}\" maps to {a:.3}–{b:.3} s, the plan says it at {o0:.3}–{o1:.3} s",
            all[i]
        );
    }
    assert_eq!(cuts(&spans, plan.duration_s).len(), 1, "{spans:?}");
}
