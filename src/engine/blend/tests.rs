//! Plans of synthetic clips: words of three 0.1 s phones, 0.1 s pauses, a tone per phone,
//! and smooth synthetic expressions, so every expected length is known in closed form.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;

use super::*;
use crate::timeline::plan::{AudioSource, PlanFrame, RegionKind};
use crate::timeline::{Phone, Seconds};

pub(crate) const RATE: u32 = 16_000;
const LEAD: f64 = 0.2;
const WORD: f64 = 0.3;
const GAP: f64 = 0.1;
const TRAIL: f64 = 0.2;

const DICT: &[(&str, [&str; 3])] = &[
    ("one", ["W", "AH", "N"]),
    ("two", ["T", "UW", "D"]),
    ("three", ["TH", "R", "IY"]),
    ("four", ["F", "AO", "R"]),
    ("five", ["F", "AY", "V"]),
    ("six", ["S", "IH", "K"]),
    ("seven", ["S", "EH", "V"]),
    ("eight", ["EY", "T", "S"]),
    // Only in edits: made of corpus phones.
    ("fun", ["F", "AH", "N"]),
    ("tree", ["T", "R", "IY"]),
];

pub(crate) const TEXT: &str = "one two three. four five six. seven eight";

pub(crate) struct Dict;

impl Pronounce for Dict {
    fn phones(
        &self,
        token: &str,
        _prev: Option<&str>,
        _next: Option<&str>,
    ) -> Result<Vec<String>, String> {
        let key = crate::transcript::match_key(token);
        DICT.iter()
            .find(|(w, _)| *w == key)
            .map(|(_, p)| p.iter().map(|s| s.to_string()).collect())
            .ok_or_else(|| format!("{token:?} is not in the test dictionary"))
    }
}

fn start_of(i: usize) -> f64 {
    LEAD + i as f64 * (WORD + GAP)
}

/// The clip for `TEXT`; `tone` decides the audio of source sample `i` (None: a tone per
/// phone inside words, silence in pauses).
pub(crate) fn clip_with(audio: Option<&dyn Fn(usize) -> f32>) -> SourceClip {
    let texts: Vec<&str> = TEXT.split(' ').collect();
    let mut words = Vec::new();
    let mut phones = vec![CorpusPhone {
        label: "sp".into(),
        start: 0.0,
        end: LEAD,
    }];
    for (i, t) in texts.iter().enumerate() {
        let s = start_of(i);
        let labels = Dict.phones(t, None, None).unwrap();
        let ph: Vec<Phone> = labels
            .iter()
            .enumerate()
            .map(|(k, l)| Phone {
                symbol: l.clone(),
                start: Seconds(s + 0.1 * k as f64),
                end: Seconds(s + 0.1 * (k + 1) as f64),
            })
            .collect();
        for p in &ph {
            phones.push(CorpusPhone {
                label: p.symbol.clone(),
                start: p.start.0,
                end: p.end.0,
            });
        }
        let gap_end = if i + 1 == texts.len() {
            s + WORD + TRAIL
        } else {
            start_of(i + 1)
        };
        phones.push(CorpusPhone {
            label: "sp".into(),
            start: s + WORD,
            end: gap_end,
        });
        words.push(Word {
            text: t.to_string(),
            start: Some(Seconds(s)),
            end: Some(Seconds(s + WORD)),
            phones: ph,
        });
    }
    let duration = start_of(texts.len() - 1) + WORD + TRAIL;
    let fps = Rational::new(25, 1).unwrap();
    let frames = (duration * 25.0).round() as u32;
    let n = (duration * RATE as f64).round() as usize;
    let audio: Vec<f32> = (0..n)
        .map(|i| match audio {
            Some(f) => f(i),
            None => {
                let t = i as f64 / RATE as f64;
                let in_word =
                    (0..texts.len()).find(|&w| t >= start_of(w) && t < start_of(w) + WORD);
                in_word.map_or(0.0, |w| {
                    let phone = w * 3 + ((t - start_of(w)) / 0.1) as usize;
                    let f = 150.0 + 17.0 * phone as f64;
                    (0.3 * (std::f64::consts::TAU * f * t).sin()) as f32
                })
            }
        })
        .collect();
    SourceClip {
        words,
        phones,
        fps,
        frames,
        sample_rate: RATE,
        channels: 1,
        audio: audio.into(),
        name: "synthetic".into(),
    }
}

pub(crate) fn expressions(frames: u32, faceless: std::ops::Range<u32>) -> ExpressionTrack {
    ExpressionTrack {
        dims: 2,
        frames: (0..frames)
            .map(|f| {
                (!faceless.contains(&f)).then(|| {
                    vec![
                        (f as f32 * 0.3).sin(),
                        (f as f32 * 0.11).cos() + f as f32 * 0.01,
                    ]
                })
            })
            .collect(),
    }
}

pub(crate) fn planner<'a>(
    params: Option<&'a dyn FrameParams>,
    options: PlanOptions,
) -> Planner<'a> {
    Planner::new(clip_with(None), params, Box::new(Dict), options).unwrap()
}

fn words(text: &str) -> Vec<Word> {
    crate::transcript::words_from_text(text)
}

/// The source seconds word `i` owns: from the middle of the pause before it to the middle
/// of the pause after it (the cuts sit in digital silence, so at its centre).
fn owned(i: usize, n: usize) -> f64 {
    let before = if i == 0 { LEAD / 2.0 } else { GAP / 2.0 };
    let after = if i + 1 == n { TRAIL / 2.0 } else { GAP / 2.0 };
    before + WORD + after
}

fn plan_of(p: &Planner<'_>, text: &str) -> Plan {
    p.plan_words(&words(text), &JobContext::silent()).unwrap()
}

const FRAME: f64 = 1.0 / 25.0;

#[test]
fn identity_edit_copies_every_source_frame_and_sample() {
    let params = expressions(130, 0..0);
    let p = planner(Some(&params), PlanOptions::default());
    let plan = plan_of(&p, TEXT);
    assert_eq!(plan.frames.len() as u32, p.clip().frames);
    assert_eq!(plan.regions.len(), 1);
    assert_eq!(plan.regions[0].kind, RegionKind::Copy);
    for (k, f) in plan.frames.iter().enumerate() {
        assert_eq!(f.background.0 as usize, k);
        assert_eq!(f.region, None);
        assert_eq!(*f.expression, *params.frames[k].clone().unwrap());
    }
    assert_eq!(plan.audio.len(), 1);
    assert_eq!(plan.audio[0].source, AudioSource::Source { start: 0 });
}

#[test]
fn delete_shortens_by_the_words_span_and_retimes_its_sentence_only() {
    let params = expressions(130, 0..0);
    let p = planner(Some(&params), PlanOptions::default());
    let src = plan_of(&p, TEXT);
    let plan = plan_of(&p, "one three. four five six. seven eight");
    let removed = owned(1, 8);
    let short = src.duration_s - plan.duration_s;
    assert!(
        (short - removed).abs() <= FRAME,
        "shortened by {short} s, expected {removed}"
    );
    let short_audio = (src.audio_samples - plan.audio_samples) as f64 / RATE as f64;
    assert!((short_audio - removed).abs() <= FRAME);
    let edited: Vec<_> = plan.edited_regions().collect();
    assert_eq!(edited.len(), 1);
    let r = edited[0];
    assert_eq!(r.kind, RegionKind::Retimed);
    assert_eq!(r.words, [0, 2], "the first sentence, nothing more");
    assert!(r.background_continuous);
    // Background: the original sentence (with the deleted word), retimed, in order.
    let bg: Vec<u32> = plan
        .frames
        .iter()
        .filter(|f| f.region == Some(r.id))
        .map(|f| f.background.0)
        .collect();
    assert!(bg.windows(2).all(|w| w[1] >= w[0]), "{bg:?}");
    assert!(*bg.last().unwrap() as f64 >= (r.source_end_s - 2.0 * FRAME) * 25.0);
    // After the region: consecutive source frames, expressions exactly the source's.
    let after: Vec<_> = plan.frames.iter().filter(|f| f.region.is_none()).collect();
    assert!(after
        .windows(2)
        .all(|w| w[1].background.0 == w[0].background.0 + 1));
    for f in &after {
        assert_eq!(
            *f.expression,
            *params.frames[f.background.0 as usize].clone().unwrap()
        );
        assert_eq!(f.seam_weight, 0.0);
    }
}

/// Largest frame-to-frame change of the expression over frames `which`.
fn max_step(plan: &Plan, which: impl Fn(&PlanFrame) -> bool) -> f32 {
    plan.frames
        .windows(2)
        .filter(|w| which(&w[0]) || which(&w[1]))
        .map(|w| {
            w[0].expression
                .iter()
                .zip(w[1].expression.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max)
        })
        .fold(0.0, f32::max)
}

#[test]
fn seams_are_cross_faded() {
    let params = expressions(130, 0..0);
    let edit = "one two six. seven eight";
    let blended = plan_of(&planner(Some(&params), PlanOptions::default()), edit);
    let raw = plan_of(
        &planner(
            Some(&params),
            PlanOptions {
                seam_s: 0.0,
                ..PlanOptions::default()
            },
        ),
        edit,
    );
    let at_seam = |f: &PlanFrame| f.seam_weight > 0.0;
    assert!(
        blended.frames.iter().any(at_seam),
        "the seam shows in seam_weight"
    );
    assert!(raw.frames.iter().all(|f| f.seam_weight == 0.0));
    let (b, r) = (
        max_step(&blended, |f| f.region.is_some()),
        max_step(&raw, |f| f.region.is_some()),
    );
    eprintln!("max expression step in the region: {b:.3} blended vs {r:.3} raw");
    assert!(b < 0.75 * r, "blending must soften the jump: {b} vs {r}");
}

#[test]
fn insert_is_synthesized_from_matched_corpus_phones() {
    let params = expressions(130, 0..0);
    let p = planner(Some(&params), PlanOptions::default());
    let src = plan_of(&p, TEXT);
    let plan = plan_of(&p, "one two three. four fun five six. seven eight");
    let grown = plan.duration_s - src.duration_s;
    assert!(
        (grown - 0.3).abs() <= FRAME,
        "grew by {grown} s, expected 3 × 0.1 s"
    );
    let r = plan.edited_regions().next().unwrap();
    assert_eq!(r.kind, RegionKind::Synthesized);
    assert_eq!(r.words, [3, 7]);
    assert!(!r.matches.is_empty());
    let matched: Vec<(f64, f64)> = r
        .matches
        .iter()
        .map(|m| (m.source_start_s, m.source_end_s))
        .collect();
    // "fun" = F AH N: F from four/five, AH N from one.
    assert!(
        r.matches
            .iter()
            .any(|m| m.corpus == vec!["AH", "N"] || m.corpus.len() == 3),
        "{:?}",
        r.matches
    );
    let voice: Vec<_> = plan
        .audio
        .iter()
        .filter_map(|a| match &a.source {
            AudioSource::OwnVoice { units, .. } => Some(units),
            _ => None,
        })
        .collect();
    assert_eq!(voice.len(), 1);
    for u in voice[0] {
        let (a, b) = (
            u.source_start as f64 / RATE as f64,
            (u.source_start + u.source_len()) as f64 / RATE as f64,
        );
        assert!(
            matched.iter().any(|&(s, e)| a >= s - 1e-3 && b <= e + 1e-3),
            "unit {a}..{b} outside the matched ranges {matched:?}"
        );
    }
    let region_frames = plan
        .frames
        .iter()
        .filter(|f| f.region == Some(r.id))
        .count();
    assert!(region_frames as f64 * FRAME > 0.3);
}

#[test]
fn a_long_insertion_is_searched_in_parts_and_every_phone_is_placed() {
    let params = expressions(130, 0..0);
    let p = planner(Some(&params), PlanOptions::default());
    let src = plan_of(&p, TEXT);
    // 60 new words, 180 phones: more than one search part (the second all "tree", so a
    // part placed at the wrong offset shows).
    let new = format!("{}{}", "fun ".repeat(40), "tree ".repeat(20));
    let plan = plan_of(
        &p,
        &format!("one two three. {new}four five six. seven eight"),
    );
    assert_eq!(plan.check(), Ok(()));
    // Each new word lasts its three 0.1 s phones (the duration model of this clip).
    let grown = plan.duration_s - src.duration_s;
    assert!((grown - 60.0 * 0.3).abs() <= FRAME, "grew by {grown} s");
    let phones = new_phones(&plan);
    assert_eq!(phones.len(), 180);
    let want = format!("{}{}", "F AH N ".repeat(40), "T R IY ".repeat(20));
    assert_eq!(phones, want.split_whitespace().collect::<Vec<_>>());
    // Every new phone has its matched corpus phone (the second part's too): the own-voice
    // units hold all 180.
    let unit_phones: usize = plan
        .audio
        .iter()
        .filter_map(|a| match &a.source {
            AudioSource::OwnVoice { units, .. } => Some(units),
            _ => None,
        })
        .flatten()
        .map(|u| u.phones.len())
        .sum();
    assert_eq!(unit_phones, 180);
    // The matches tile the new words' phones in output order, across the part boundary.
    let r = plan
        .edited_regions()
        .find(|r| r.kind == RegionKind::Synthesized)
        .unwrap();
    for m in r.matches.windows(2) {
        assert!(m[0].query_out_s.last().unwrap()[1] <= m[1].query_out_s[0][0] + 1e-9);
    }
}

/// The query phones of the new words in `plan`, in order.
fn new_phones(plan: &Plan) -> Vec<String> {
    plan.edited_regions()
        .flat_map(|r| &r.matches)
        .flat_map(|m| m.query.clone())
        .collect()
}

#[test]
fn a_typed_word_the_speaker_said_takes_the_speakers_pronunciation() {
    // The aligner heard "six" as S IH S here (the test dictionary says S IH K).
    let clip = || {
        let mut clip = clip_with(None);
        let six = clip.words.iter_mut().find(|w| w.text == "six.").unwrap();
        six.phones[2].symbol = "S".into();
        clip
    };
    let edit = words("one two three. four six five six. seven eight");
    let plan = |speaker_pronunciations| {
        let options = PlanOptions {
            speaker_pronunciations,
            ..PlanOptions::default()
        };
        let p = Planner::new(clip(), None, Box::new(Dict), options).unwrap();
        p.plan_words(&edit, &JobContext::silent()).unwrap()
    };
    assert_eq!(new_phones(&plan(true)), ["S", "IH", "S"]);
    assert_eq!(new_phones(&plan(false)), ["S", "IH", "K"]);
    // A word the recording lacks still comes from the dictionary.
    let p = Planner::new(clip(), None, Box::new(Dict), PlanOptions::default()).unwrap();
    let fun = p
        .plan_words(
            &words("one two three. four fun five six. seven eight"),
            &JobContext::silent(),
        )
        .unwrap();
    assert_eq!(new_phones(&fun), ["F", "AH", "N"]);
}

#[test]
fn edits_over_faceless_frames_are_refused_with_the_time_range() {
    // No face in frames 5..10 (0.2–0.4 s: the word "one").
    let params = expressions(130, 5..10);
    let p = planner(Some(&params), PlanOptions::default());
    let err = p
        .plan_words(
            &words("one three. four five six. seven eight"),
            &JobContext::silent(),
        )
        .unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            PlanError::NoFace {
                first: 5,
                last: 9,
                ..
            }
        ),
        "{msg}"
    );
    assert!(msg.contains("0.200–0.400 s"), "{msg}");
    // An edit in another sentence is fine, and the faceless frames are copied untouched.
    let plan = plan_of(&p, "one two three. four six. seven eight");
    assert!(plan.frames[5].expression.is_empty() && plan.frames[5].region.is_none());
}

#[test]
fn without_face_parameters_expressions_are_empty_and_flagged() {
    let p = planner(None, PlanOptions::default());
    let plan = plan_of(&p, "one fun three. four five six. seven eight");
    assert!(!plan.expressions_available);
    assert_eq!(plan.expression_dims, 0);
    assert!(plan.frames.iter().all(|f| f.expression.is_empty()));
}

#[test]
fn a_move_keeps_the_length_and_output_fps_can_differ() {
    let p = planner(
        None,
        PlanOptions {
            fps: Rational::new(50, 1),
            ..PlanOptions::default()
        },
    );
    let src = plan_of(&p, TEXT);
    assert_eq!(src.frames.len(), 2 * p.clip().frames as usize);
    let plan = plan_of(&p, "one two three. seven eight four five six.");
    assert!((plan.duration_s - src.duration_s).abs() <= 1.0 / 50.0);
    assert!(plan.edited_regions().all(|r| r.kind == RegionKind::Retimed));
}

fn edit_strategy() -> impl Strategy<Value = Vec<String>> {
    let base: Vec<String> = TEXT.split(' ').map(str::to_string).collect();
    let n = base.len();
    proptest::collection::vec((0u8..3, 0..n, 1..3usize, 0..n, 0..2usize), 1..4).prop_map(
        move |ops| {
            let mut w = base.clone();
            for (op, at, len, to, new) in ops {
                if w.is_empty() {
                    break;
                }
                let at = at % w.len();
                let end = (at + len).min(w.len());
                match op {
                    0 => {
                        w.drain(at..end);
                    }
                    1 => {
                        let run: Vec<String> = w.drain(at..end).collect();
                        let to = to % (w.len() + 1);
                        w.splice(to..to, run);
                    }
                    _ => w.insert(at, ["fun", "tree"][new].to_string()),
                }
            }
            w
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn every_plan_has_equal_audio_and_video_and_the_expected_length(edit in edit_strategy()) {
        let params = expressions(130, 0..0);
        let p = planner(Some(&params), PlanOptions::default());
        let edited = words(&edit.join(" "));
        let plan = p.plan_words(&edited, &JobContext::silent()).unwrap();
        prop_assert_eq!(plan.check(), Ok(()));
        let tx = crate::transcript::diff(&p.clip().words, &edited);
        let n = p.clip().words.len();
        let mut expected = LEAD / 2.0 + TRAIL / 2.0;
        for piece in tx.pieces() {
            match piece {
                crate::transcript::Piece::Source { start, end } => {
                    expected += (*start..*end).map(|i| owned(i, n)).sum::<f64>();
                }
                crate::transcript::Piece::New { words } => expected += 0.3 * words.len() as f64,
            }
        }
        prop_assert!((plan.duration_s - expected).abs() <= FRAME + 1e-9,
            "{} s, expected {} s for {:?}", plan.duration_s, expected, edit);
        let audio = crate::engine::voice::render(&plan, &p.clip().audio);
        prop_assert_eq!(audio.len() as u64, plan.audio_samples);
        prop_assert!(audio.iter().all(|s| s.is_finite() && s.abs() <= 1.0));
    }
}

#[test]
fn a_planner_can_move_to_a_job_thread() {
    fn is_send<T: Send>(_: &T) {}
    is_send(&planner(None, PlanOptions::default()));
}

#[test]
fn typed_function_words_take_their_weak_form_except_at_a_phrase_end() {
    let p = DictPronouncer {
        espeak: EspeakNg::with_program("/nonexistent/espeak-ng"),
    };
    let phones = |t: &str, next: Option<&str>| p.phones(t, Some("and"), next).unwrap();
    assert_eq!(phones("was", Some("the")), ["W", "AH0", "Z"]);
    assert_eq!(phones("to", Some("travel")), ["T", "AH0"]);
    assert_eq!(
        phones("was.", Some("Then")),
        ["W", "AA1", "Z"],
        "sentence end"
    );
    assert_eq!(phones("was", None), ["W", "AA1", "Z"], "end of the text");
    assert_eq!(phones("train", Some("that")), ["T", "R", "EY1", "N"]);
}

/// The mouth model reads only the output phones near new words: listing those alone
/// (what a plan does, so an hour's phones are not copied per keystroke) predicts exactly
/// what the whole output's phones predict wherever the model weighs in.
#[test]
fn output_phones_near_new_words_predict_what_all_of_them_do() {
    let params = expressions(130, 0..0);
    let p = planner(Some(&params), PlanOptions::default());
    let mouth = p
        .mouth
        .as_ref()
        .expect("the synthetic clip fits a mouth model");
    let edited = words("one two three. four fun five six. seven eight");
    let tx = crate::transcript::diff(&p.clip.words, &edited);
    let ctx = JobContext::silent();
    let voice = p.voice_slices(&tx, &ctx).unwrap();
    let env = p.env(&voice, p.cuts());
    let lay = layout::layout(&env, &tx, &edited, &ctx).unwrap();
    let seam = env.options.seam_s;
    let (all, new_words) = frames::output_phones(&env, &lay, f64::INFINITY);
    let (near, same) = frames::output_phones(&env, &lay, seam + frames::PHONES_MARGIN_S);
    assert_eq!(new_words, same);
    assert!(
        near.len() < all.len(),
        "{} of {} phones listed",
        near.len(),
        all.len()
    );
    let (mut a, mut b) = (vec![0f32; 2], vec![0f32; 2]);
    for v in &new_words {
        let mut t = v[0] - seam;
        while t <= v[1] + seam {
            mouth.predict(&all, t, &mut a);
            mouth.predict(&near, t, &mut b);
            assert_eq!(a, b, "at {t:.3} s");
            t += 0.005;
        }
    }
}
