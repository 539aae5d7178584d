#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Translation (issue 25, the paper's sec. 4.2): an English recording made to speak another
//! language with an espeak-ng voice. The new words' phones and their lengths come from the
//! synthesizer's own phoneme events (no aligner of that language), stay IPA, and are matched
//! to the English corpus by viseme. On clip-c: one sentence partly replaced by German, the
//! whole clip in German, and French and Spanish plans; `verify` finds the synthesized ranges.

mod common;

use std::path::Path;

use serde_json::Value;

fn annotated_clip_c(dir: &Path) -> Option<std::path::PathBuf> {
    common::xdg_runtime();
    common::annotated("clip-c.mp4", dir)
}

fn plan_json(project: &Path, text: &str, voice: &str, dir: &Path) -> Value {
    let t = dir.join(format!("plan-{voice}.txt").replace(':', "-"));
    std::fs::write(&t, text).unwrap();
    let o = common::run(
        common::retake()
            .arg("plan")
            .arg(project)
            .arg("--transcript")
            .arg(&t)
            .args(["--voice", voice, "--json"]),
    );
    assert!(o.status.success(), "{voice}: {}", common::stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The query phones of the plan's matches (the new words' phones as searched) and the
/// corpus phones each matched piece was taken from.
fn matched(plan: &Value) -> (Vec<String>, Vec<String>) {
    let mut query = Vec::new();
    let mut corpus = Vec::new();
    for region in plan["regions"].as_array().unwrap() {
        for m in region["matches"].as_array().into_iter().flatten() {
            let labels = |k: &str| -> Vec<String> {
                m[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|l| l.as_str().unwrap().to_string())
                    .collect()
            };
            let (q, c) = (labels("query"), labels("corpus"));
            assert_eq!(
                q.len(),
                c.len(),
                "a piece matches as many phones as it has: {m}"
            );
            let (a, b) = (
                m["source_start_s"].as_f64().unwrap(),
                m["source_end_s"].as_f64().unwrap(),
            );
            assert!(a < b && b <= 10.01, "a range of the 10 s source: {m}");
            query.extend(q);
            corpus.extend(c);
        }
    }
    (query, corpus)
}

fn is_ipa_only(label: &str) -> bool {
    !label
        .bytes()
        .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit())
}

#[test]
fn a_german_sentence_is_planned_from_the_synthesizers_phonemes_and_rendered() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated_clip_c(dir.path()) else {
        eprintln!("SKIPPED: clip-c.mp4 is not in the media folder");
        return;
    };
    let text = "My fellow Americans, heute Abend möchte ich mit Ihnen über unsere Antwort \
                auf den Ausbruch sprechen.";
    let plan = plan_json(&project, text, "tts:de", dir.path());
    assert!(
        plan["voice"].as_str().unwrap().contains("(de)"),
        "{}",
        plan["voice"]
    );
    let (query, corpus) = matched(&plan);
    // The German phones, in IPA, as espeak-ng said them: "möchte" has ç and œ, "über" yː.
    for sound in ["ç", "œ", "yː", "h"] {
        assert!(query.iter().any(|q| q == sound), "{sound} in {query:?}");
    }
    assert!(query.len() >= 50, "{query:?}");
    assert!(query.iter().all(|q| is_ipa_only(q)), "{query:?}");
    for (q, c) in query.iter().zip(&corpus) {
        let vq = retake::transcript::viseme::viseme_of(q);
        assert!(vq.is_some(), "{q} has a viseme");
        assert!(
            retake::transcript::viseme::viseme_of(c).is_some(),
            "corpus phone {c}"
        );
    }
    // Matched by viseme: most German phones land on an English phone of their viseme.
    let same = query
        .iter()
        .zip(&corpus)
        .filter(|(q, c)| {
            retake::transcript::viseme::viseme_of(q) == retake::transcript::viseme::viseme_of(c)
        })
        .count();
    assert!(
        same * 10 >= query.len() * 6,
        "{same} of {} phones matched within their viseme",
        query.len()
    );

    let t = dir.path().join("de.txt");
    std::fs::write(&t, text).unwrap();
    let out = dir.path().join("de.mp4");
    let o = common::run(common::render_cmd(&project, &t, &out).args(["--voice", "tts:de"]));
    assert!(o.status.success(), "{}", common::stderr(&o));
    let duration = plan["duration_s"].as_f64().unwrap();
    let found = verified(&out);
    let word_times = plan["word_times"].as_array().unwrap();
    let first_new = word_times[3][0].as_f64().unwrap();
    assert!(
        found
            .iter()
            .any(|r| r[0] <= first_new + 0.2 && r[1] >= duration - 0.2),
        "synthesized ranges {found:?} cover the German words from {first_new:.2} s to {duration:.2} s"
    );
}

/// The synthesized ranges `retake verify --json` finds in the pixels.
fn verified(video: &Path) -> Vec<[f64; 2]> {
    let o = common::run(common::retake().arg("verify").arg(video).arg("--json"));
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["watermarked"], true, "{v}");
    v["ranges"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| [r["start_s"].as_f64().unwrap(), r["end_s"].as_f64().unwrap()])
        .collect()
}

#[test]
fn the_whole_clip_in_german_french_and_spanish() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated_clip_c(dir.path()) else {
        eprintln!("SKIPPED: clip-c.mp4 is not in the media folder");
        return;
    };
    let de = "Meine lieben Mitbürger, heute Abend möchte ich mit Ihnen über die beispiellose \
              Antwort unseres Landes auf den Ausbruch des Coronavirus sprechen.";
    let t = dir.path().join("de-all.txt");
    std::fs::write(&t, de).unwrap();
    let out = dir.path().join("de-all.mp4");
    let o = common::run(common::render_cmd(&project, &t, &out).args(["--voice", "tts:de"]));
    assert!(o.status.success(), "{}", common::stderr(&o));
    let found = verified(&out);
    let total: f64 = found.iter().map(|r| r[1] - r[0]).sum();
    let plan = plan_json(&project, de, "tts:de", dir.path());
    let duration = plan["duration_s"].as_f64().unwrap();
    assert!(
        total >= duration - 0.5,
        "every second is synthesized and found: {found:?} of {duration:.2} s"
    );
    for (voice, text, sound) in [
        (
            "tts:fr",
            "Mes chers compatriotes, ce soir je veux vous parler de notre réponse.",
            "ʁ",
        ),
        (
            "tts:es",
            "Mis queridos compatriotas, esta noche quiero hablarles de nuestra respuesta.",
            "β",
        ),
    ] {
        let plan = plan_json(&project, text, voice, dir.path());
        let (query, _) = matched(&plan);
        assert!(
            query.iter().any(|q| q == sound),
            "{voice}: {sound} in {query:?}"
        );
        let words = plan["word_times"].as_array().unwrap();
        assert_eq!(
            words.len(),
            text.split_whitespace().count(),
            "{voice}: a time for every word"
        );
    }
}
