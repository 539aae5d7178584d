//! Rendering a plan's audio: own voice is made only of corpus audio, joins do not click,
//! loudness is matched, cuts sit at quiet points.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use crate::engine::blend::tests::{clip_with, Dict, RATE, TEXT};
use crate::engine::blend::{PlanOptions, Planner};
use crate::engine::job::JobContext;

fn sine(i: usize) -> f32 {
    (0.5 * (std::f64::consts::TAU * 233.0 * i as f64 / RATE as f64).sin()) as f32
}

/// A chirp from 150 Hz rising 60 Hz per second: no two cuts share phase and frequency.
fn chirp(i: usize) -> f32 {
    let t = i as f64 / RATE as f64;
    (0.5 * (std::f64::consts::TAU * (150.0 * t + 30.0 * t * t)).sin()) as f32
}

/// Largest sample-to-sample jump.
fn max_jump(x: &[f32]) -> f32 {
    x.windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f32::max)
}

fn plan_sine(text: &str, fade_s: f64) -> (Plan, Vec<f32>) {
    let clip = clip_with(Some(&chirp));
    let audio = clip.audio.to_vec();
    let opts = PlanOptions {
        audio_fade_s: fade_s,
        ..PlanOptions::default()
    };
    let p = Planner::new(clip, None, Box::new(Dict), opts).unwrap();
    let words = crate::transcript::words_from_text(text);
    (p.plan_words(&words, &JobContext::silent()).unwrap(), audio)
}

#[test]
fn joins_do_not_click() {
    // A continuous chirp: every cut joins two phases; unfaded, that is a click.
    let natural = max_jump(&(0..60_000).map(chirp).collect::<Vec<_>>());
    // Two sines cross-faded at equal power may reach √2 of one's slope; a click is far more.
    let threshold = 2.0 * natural;
    let edit = "one three. four six. seven eight";
    let (plan, src) = plan_sine(edit, 0.010);
    let out = render(&plan, &src);
    let j = max_jump(&out);
    eprintln!("click test: max jump {j:.4} with 10 ms fades, natural {natural:.4}, threshold {threshold:.4}");
    assert!(j <= threshold, "max jump {j} above {threshold}");
    let (plan, src) = plan_sine(edit, 0.0);
    let hard = max_jump(&render(&plan, &src));
    eprintln!("click test: max jump {hard:.4} without fades");
    assert!(
        hard > threshold,
        "the test must be able to see a click ({hard})"
    );
}

#[test]
fn own_voice_is_made_only_of_corpus_audio() {
    let clip = clip_with(None);
    let p = Planner::new(clip, None, Box::new(Dict), PlanOptions::default()).unwrap();
    let words = crate::transcript::words_from_text("one two three. fun tree. seven eight");
    let plan = p.plan_words(&words, &JobContext::silent()).unwrap();
    // Poison every source sample that neither a kept piece (with its fades) nor an own-voice
    // unit may read: any leak turns the output into NaN.
    let mut allowed = vec![false; p.clip().audio.len()];
    let mut voice_out = Vec::new();
    for a in &plan.audio {
        match &a.source {
            AudioSource::Source { start } => {
                let lo = (*start as usize).saturating_sub(a.lead as usize);
                let hi = (*start + a.len + a.tail as u64) as usize;
                let n = allowed.len();
                allowed[lo.min(n)..hi.min(n)].fill(true);
            }
            AudioSource::OwnVoice { units, .. } => {
                for u in units {
                    let (lo, hi) = (
                        u.source_start as usize,
                        (u.source_start + u.source_len()) as usize,
                    );
                    allowed[lo..hi].fill(true);
                }
                voice_out.push(a.out_start as usize..(a.out_start + a.len) as usize);
            }
            AudioSource::Take { .. } => panic!("own voice plays no take"),
            AudioSource::Silence => {}
        }
    }
    assert_eq!(voice_out.len(), 1);
    let poisoned: Vec<f32> = p
        .clip()
        .audio
        .iter()
        .zip(&allowed)
        .map(|(s, ok)| if *ok { *s } else { f32::NAN })
        .collect();
    assert!(
        poisoned.iter().any(|s| s.is_nan()),
        "the test poisons something"
    );
    let out = render(&plan, &poisoned);
    assert!(
        out.iter().all(|s| s.is_finite()),
        "a sample came from outside the corpus ranges"
    );
    let v = &out[voice_out[0].clone()];
    let rms = (v.iter().map(|s| s * s).sum::<f32>() / v.len() as f32).sqrt();
    assert!(rms > 0.1, "own voice is audible (rms {rms})");
}

#[test]
fn loudness_is_matched_within_limits() {
    let loud: Vec<f32> = (0..32_000).map(|i| 0.4 * sine(i) / 0.5).collect();
    let mut mono = loud.clone();
    mono.extend((0..16_000).map(|i| 0.2 * sine(i) / 0.5));
    let one = |r: Range<u64>| vec![r];
    let g = loudness_gain(
        MonoView::new(&mono, 1),
        &one(0..32_000),
        &one(32_000..48_000),
    );
    assert!((g - 2.0).abs() < 0.02, "{g}");
    let g = loudness_gain(
        MonoView::new(&mono, 1),
        &one(32_000..48_000),
        &one(0..32_000),
    );
    assert!((g - 0.5).abs() < 0.02, "{g}");
    assert_eq!(
        loudness_gain(MonoView::new(&[0.0; 100], 1), &one(0..100), &one(0..100)),
        1.0
    );
}

#[test]
fn quietest_point_is_found() {
    let mut x: Vec<f32> = (0..8000).map(sine).collect();
    x[5000..5400].fill(0.0);
    let e = Energy::new(&x, 160);
    let q = e.quietest(3000, 7000).unwrap();
    assert!((5080..=5320).contains(&q), "{q}");
    assert_eq!(Energy::new(&[], 160).quietest(0, 10), None);
}

#[test]
fn the_mono_view_and_local_energy_are_the_whole_mix_s() {
    // Stereo with different channels, so the mix is not either one.
    let stereo: Vec<f32> = (0..20_000)
        .map(|i| sine(i / 2) * if i % 2 == 0 { 1.0 } else { 0.3 })
        .collect();
    let whole = mono(&stereo, 2);
    let view = MonoView::new(&stereo, 2);
    assert_eq!(view.len(), whole.len());
    assert_eq!(view.samples(0..view.len()).collect::<Vec<_>>(), whole);
    assert_eq!(
        view.samples(9_990..20_000).count(),
        10,
        "clamped to the audio"
    );
    let global = Energy::new(&whole, 441);
    for (lo, hi) in [(0, 300), (150, 150), (4_000, 5_000), (9_700, 9_999)] {
        let local = Energy::near(view, lo..hi + 1, 441);
        for p in lo..=hi {
            let (g, l) = (global.at(p), local.at(p));
            assert!((g - l).abs() <= 1e-9 * g.max(1e-12), "at {p}: {g} vs {l}");
        }
        assert_eq!(local.quietest(lo, hi), global.quietest(lo, hi));
    }
}

#[test]
fn rendered_length_is_the_plans() {
    let (plan, src) = plan_sine(TEXT, 0.010);
    assert_eq!(render(&plan, &src).len() as u64, plan.audio_samples);
}

#[test]
fn a_span_is_the_whole_render_there() {
    let (plan, src) = plan_sine("one three. four six. seven eight", 0.010);
    let whole = render(&plan, &src);
    let ch = plan.channels as usize;
    let total = plan.audio_samples;
    for (a, b) in [
        (0, total),
        (1, 2),
        (total / 3, total / 2),
        (total - 5, total + 9),
    ] {
        let span = render_span(&plan, &src, a, b);
        let b = b.min(total);
        assert_eq!(span.len(), (b - a) as usize * ch);
        assert!(
            span == whole[a as usize * ch..b as usize * ch],
            "span {a}..{b} differs from the whole render"
        );
    }
}
