//! Search as you type (issue 21, acceptance 2): a 3-word insertion typed into clip-a's
//! transcript one character at a time, through the editor's own text model (the splices
//! the text editor makes) and document. Every keystroke that changes the new words plans
//! the edit with the kept planner, so its viseme search runs once per keystroke and reuses
//! its piece cache: the cells it computes for a keystroke are fewer than a search of the
//! same query from nothing. The last plan equals the plan of the same text from scratch.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use retake::app::Document;
use retake::engine::blend::{FrameParams, PlanOptions, Planner, ProjectFaceParams};
use retake::engine::job::JobContext;
use retake::engine::project::Project;
use retake::timeline::plan::{MatchedRange, Plan, RegionKind};
use retake::transcript::{Caret, TextView};

fn planner(project: &Project) -> Planner<'static> {
    let face = ProjectFaceParams::load(project.dir())
        .unwrap()
        .map(|f| Arc::new(f) as Arc<dyn FrameParams + Send>);
    Planner::open_owned(project, face, PlanOptions::default()).unwrap()
}

fn matches(plan: &Plan) -> Vec<MatchedRange> {
    plan.regions
        .iter()
        .filter(|r| r.kind == RegionKind::Synthesized)
        .flat_map(|r| r.matches.clone())
        .collect()
}

#[test]
fn each_keystroke_searches_with_the_cache_of_the_one_before() {
    let dir = tempfile::tempdir().unwrap();
    let Some(out) = common::annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let project = Project::open(&out).unwrap();
    let mut doc = Document::open(project.clone()).unwrap();
    let kept = planner(&project);
    let ctx = JobContext::silent();

    // The caret at the start of "Shanghai", as Ctrl+← leaves it.
    let words = |d: &Document| TextView::new(d.words().iter().map(|w| w.text.as_str()));
    let shanghai = doc
        .words()
        .iter()
        .position(|w| w.text == "Shanghai")
        .unwrap();
    let mut caret = Caret::At(words(&doc).span(shanghai).start);
    let (mut keystrokes, mut searches, mut last) = (0, 0, None);
    for ch in "very big happy".chars() {
        let view = words(&doc);
        let pos = view.caret_pos(caret);
        let Some(splice) = view.type_text(pos..pos, caret, &ch.to_string()) else {
            continue;
        };
        let changed = doc.splice(&splice, "Type").unwrap();
        caret = words(&doc).landing_pos(splice.landing);
        if !changed {
            // A space after a word moves the caret into the gap: the query is unchanged.
            assert_eq!(ch, ' ');
            continue;
        }
        keystrokes += 1;
        let (s0, c0) = (kept.searches_started(), kept.search_cells());
        let plan = kept
            .plan_transaction(doc.edit(), doc.words(), &ctx)
            .unwrap();
        let cells = kept.search_cells() - c0;
        searches += kept.searches_started() - s0;
        let fresh = planner(&project);
        let scratch = fresh
            .plan_transaction(doc.edit(), doc.words(), &ctx)
            .unwrap();
        let scratch_cells = fresh.search_cells();
        eprintln!(
            "keystroke {keystrokes} {ch:?}: {} — cells {cells} (from scratch {scratch_cells})",
            doc.text()
                .split("travel to ")
                .nth(1)
                .unwrap_or("")
                .split(" Shanghai")
                .next()
                .unwrap_or("")
        );
        assert_eq!(
            matches(&plan),
            matches(&scratch),
            "same matches as a fresh search"
        );
        if keystrokes > 1 {
            assert!(
                cells < scratch_cells,
                "keystroke {keystrokes}: the cache was not reused ({cells} ≥ {scratch_cells})"
            );
        }
        last = Some(plan);
    }
    assert_eq!(keystrokes, 12, "12 letters typed");
    assert_eq!(searches, keystrokes, "one search per keystroke");
    let new: Vec<&str> = doc.words()[shanghai..shanghai + 3]
        .iter()
        .map(|w| w.text.as_str())
        .collect();
    assert_eq!(new, ["very", "big", "happy"]);
    // The same text planned from nothing (the text path: diffed against the original).
    let scratch = planner(&project).plan(&doc.text(), &ctx).unwrap();
    let last = last.unwrap();
    assert_eq!(matches(&last), matches(&scratch));
    assert!(!matches(&last).is_empty());
    assert_eq!(last.regions.len(), scratch.regions.len());
}
