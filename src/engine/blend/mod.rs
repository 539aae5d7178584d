//! Retiming and blending (paper sec. 3.4): from an edited transcript to a
//! [`Plan`](crate::timeline::plan::Plan) of every output frame and audio sample.
//!
//! How:
//! 1. `layout`: the transcript diff becomes output spans. Every source word owns the source
//!    time from a cut before it to the cut before the next word; cuts are placed at the
//!    quietest point of the pause between words (± 10 ms when there is none). Kept and moved
//!    words copy their spans; deleted words drop theirs; new words get phones (the speaker's
//!    own pronunciation where the recording has the word, `lexicon`; else the dictionary),
//!    the speaker's phone lengths (`DurationModel`, local rate) and a viseme search
//!    (sec. 3.3) for their phones.
//! 2. `regions`: every seam (a join of non-adjacent source, or new words) opens an edited
//!    region, widened to the sentences on both sides ([`Background`]) and merged with regions
//!    it touches. Outside them the output is the source, frame for frame.
//! 3. `frames`: in a region the background is the original stretch between the untouched
//!    neighbours, retimed to the region's new length by nearest-neighbour sampling; the
//!    expression δ follows the audio — kept phones at their source times, new phones as
//!    `F·|w_j|` linear samples of their matched corpus frames — cross-faded over 67 ms at
//!    every seam; over new words blended with the speaker's mouth model (`mouth_model`, a
//!    ridge regression from the surrounding phones to δ fitted on the recording).
//! 4. `audio`: the output audio as pieces: kept source audio and own-voice units (the
//!    matched corpus phones, stretched by `voice` with WSOLA), equal-power cross-fades at
//!    the joins, own voice matched in loudness to its surroundings.
//!
//! Face parameters come through the [`FrameParams`] trait; without them the plan's
//! expressions are empty and `expressions_available` is false. Pose T, identity α, β and
//! illumination γ are not in the plan: the renderer takes them from the project's face store
//! when it draws a frame (T and γ of the frame's `background`, the nearest frame with a γ;
//! see `compose::FaceRig`).
//!
//! Must not decode video, render or write files; reads the project only in
//! [`Planner::open`]: the source audio (mapped from the project's audio cache, so a plan of
//! an hour-long video reads only the pages around its edits) and the cached cuts.

mod audio;
mod face_params;
mod frames;
mod layout;
mod lead;
mod lexicon;
mod mouth_model;
mod mouth_prior;
mod regions;
#[cfg(test)]
pub(crate) mod tests;

use std::sync::Arc;

use crate::engine::job::{Cancelled, JobContext};
use crate::engine::media::MediaError;
use crate::engine::phonetics::{self, EspeakNg};
pub use crate::engine::project::audio_cache::SourceAudio;
use crate::engine::project::Project;
use crate::engine::search::{
    Corpus, CorpusPhone, DurationModel, SearchError, SearchParams, Searcher,
};
pub use crate::engine::voice::take::{default_tts_voice, VoiceChoice};
use crate::timeline::plan::Plan;
use crate::timeline::{Rational, Word};
use crate::transcript::heteronyms::verb_form;
use crate::transcript::weak_forms::weak_form;
use crate::transcript::G2p;

/// Per-frame face parameters of the source video (the face module implements this).
pub use face_params::ProjectFaceParams;
pub use lead::estimate_visual_lead;
pub use lexicon::SpeakerLexicon;
use mouth_model::MouthModel;
pub use mouth_prior::{installed_path as installed_mouth_prior, MouthPrior, MouthPriorError};

pub trait FrameParams: Sync {
    /// Length of every expression vector.
    fn dims(&self) -> usize;
    /// Expression δ of source frame `frame`; `None` where no face was tracked.
    fn expression(&self, frame: u32) -> Option<&[f32]>;
    /// The same as a shared vector, for the plan's untouched frames: implementations that
    /// hold their vectors shared hand out a reference (the default copies).
    fn shared_expression(&self, frame: u32) -> Option<crate::timeline::plan::Expression> {
        self.expression(frame).map(Into::into)
    }
    /// The orthonormal basis taking δ to the pose-normalized landmark deformation
    /// ([`crate::engine::face::FaceModel::basis`]); `None` where δ has no such basis (the
    /// mouth model then fits without a [`MouthPrior`]).
    fn basis(&self) -> Option<&[Vec<f32>]> {
        None
    }
}

/// Expression vectors held in memory (tests, caches): `frames[i]` is source frame `i`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExpressionTrack {
    pub dims: usize,
    pub frames: Vec<Option<Vec<f32>>>,
}

impl FrameParams for ExpressionTrack {
    fn dims(&self) -> usize {
        self.dims
    }

    fn expression(&self, frame: u32) -> Option<&[f32]> {
        self.frames.get(frame as usize)?.as_deref()
    }
}

/// How far an edited region reaches around each seam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    /// The whole sentence on each side (the paper's choice).
    Sentence,
    /// This many words on each side.
    Words(usize),
}

/// Knobs of the plan; `Default` is the paper's setting plus what this crate measured to
/// help (the estimated visual lead, the speaker's own pronunciations, the mouth model).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// Output frame rate; `None` keeps the source's.
    pub fps: Option<Rational>,
    pub background: Background,
    /// Length of the expression cross-fade at each seam, seconds (paper: 67 ms).
    pub seam_s: f64,
    /// Length of the audio cross-fade at each join, seconds.
    pub audio_fade_s: f64,
    /// How far a cut may move into speech when words have no pause between them, seconds.
    pub cut_slack_s: f64,
    pub search: SearchParams,
    /// Source time ranges `[start_s, end_s]` whose phones new words may not use (a bad take,
    /// or a held-out sentence when measuring).
    pub exclude_from_corpus: Vec<[f64; 2]>,
    /// Who speaks new words: the speaker's own phones, espeak-ng, or a recorded take (the
    /// video then follows that audio phone by phone).
    pub voice: VoiceChoice,
    /// How far the mouth leads the sound, seconds: the expression shown at output time t is
    /// the one the corpus showed `lead` before the source instant that plays at t + `lead`,
    /// so a seam's new mouth shape starts as early as a real one would. `None`: estimated
    /// from the recording when the planner opens ([`estimate_visual_lead`]; 0 without face
    /// parameters).
    pub visual_lead_s: Option<f64>,
    /// New words that the recording also has take the pronunciation the aligner heard there
    /// ([`SpeakerLexicon`]) instead of the dictionary's first variant.
    pub speaker_pronunciations: bool,
    /// Weight of the speaker's mouth model in the δ of new words (0..=1): each frame of new
    /// words shows `(1 − w)·δ(matched frames) + w·δ(model)`, the model being a ridge
    /// regression from the surrounding phones to δ fitted on the recording
    /// (`blend/mouth_model.rs`, its ridge penalty chosen by cross-validation on the
    /// recording); it fades out over `seam_s` into kept footage. 0 is the paper's blending
    /// alone. The default 0.7 (0.5 before the penalty was cross-validated) is one value for
    /// all footage, read off `retake eval --leave-one-out` on clip-a, -b and -f (0.5 / 0.7 /
    /// 0.85 gave r 0.622 / 0.644 / 0.645 on clip-a, 0.508 / 0.529 / 0.534 on clip-b, 0.568 /
    /// 0.586 / 0.583 on clip-f; seam ratios fall as it rises).
    pub mouth_model: f64,
    /// Other speakers' mouths ([`MouthPrior`]), which the mouth model's weights are pulled
    /// towards instead of towards zero (`None`: the speaker's footage alone).
    pub mouth_prior: Option<Arc<MouthPrior>>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            fps: None,
            background: Background::Sentence,
            seam_s: 0.067,
            audio_fade_s: 0.010,
            cut_slack_s: 0.010,
            search: SearchParams::default(),
            exclude_from_corpus: Vec::new(),
            voice: VoiceChoice::Own,
            visual_lead_s: None,
            speaker_pronunciations: true,
            mouth_model: 0.7,
            mouth_prior: None,
        }
    }
}

/// What can go wrong while planning.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("the source has no frames (expected a video with at least one frame)")]
    NoFrames,
    #[error("source frames {first}..={last} ({start_s:.3}–{end_s:.3} s) have no tracked face; the edit needs them, so it is refused")]
    NoFace {
        first: u32,
        last: u32,
        start_s: f64,
        end_s: f64,
    },
    #[error("cannot pronounce {word:?}: {reason}")]
    Pronounce { word: String, reason: String },
    #[error("new words need the speaker's audio, but {0} has no audio track")]
    NoAudio(String),
    #[error("new words {words:?} need a corpus, but the project has no aligned phones")]
    NoCorpus { words: String },
    #[error(transparent)]
    Search(#[from] SearchError),
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error(transparent)]
    Voice(#[from] crate::engine::voice::take::TakeError),
    #[error("planning cancelled")]
    Cancelled,
    #[error("internal planning error: {0}")]
    Internal(String),
}

impl From<Cancelled> for PlanError {
    fn from(_: Cancelled) -> Self {
        PlanError::Cancelled
    }
}

/// Turns a display token into ARPABET phones (the project's G2P in production).
pub trait Pronounce: Send + Sync {
    /// `prev` and `next`: the tokens around `token` in the edited text (context for
    /// heteronyms and weak forms).
    fn phones(
        &self,
        token: &str,
        prev: Option<&str>,
        next: Option<&str>,
    ) -> Result<Vec<String>, String>;
}

/// Pronounced by [`Planner::warm_pronouncer`]: not in CMUdict, so espeak-ng answers too.
const WARM_UP_TOKEN: &str = "retakeq";

/// CMUdict with the espeak-ng fallback.
struct DictPronouncer {
    espeak: EspeakNg,
}

impl Pronounce for DictPronouncer {
    fn phones(
        &self,
        token: &str,
        prev: Option<&str>,
        next: Option<&str>,
    ) -> Result<Vec<String>, String> {
        let dict = phonetics::dictionary().map_err(|e| e.to_string())?;
        let g2p = G2p::new(dict, &self.espeak, "en");
        let p = g2p
            .pronounce_token(token, next)
            .map_err(|e| e.to_string())?;
        // Typed words are spoken in connected speech: heteronyms used as verbs take their
        // verb pronunciation, function words their weak form.
        let chosen =
            verb_form(token, prev, &p.variants).or_else(|| weak_form(token, next, &p.variants));
        Ok(chosen.cloned().unwrap_or(p.phones))
    }
}

/// The source side of a plan: words, corpus, audio, frame facts.
pub struct SourceClip {
    /// The aligned words of the original transcript.
    pub words: Vec<Word>,
    /// Corpus phones (silences as `sp`), e.g. the project's alignment.
    pub phones: Vec<CorpusPhone>,
    pub fps: Rational,
    pub frames: u32,
    pub sample_rate: u32,
    pub channels: u16,
    /// Interleaved source audio at `sample_rate` (empty when the video has none): mapped
    /// from the project's audio cache, so only what a plan reads is read.
    pub audio: SourceAudio,
    /// Name used in messages (the source path).
    pub name: String,
}

/// The phones of a phonemic corpus with their samples at `rate`, for the own voice's unit
/// selection.
fn unit_sounds(corpus: &Corpus, rate: u32) -> crate::engine::voice::sound_table::SoundTable {
    use crate::transcript::viseme::phoneme_identity;
    crate::engine::voice::sound_table::SoundTable::new((0..corpus.len()).map(|c| {
        crate::engine::voice::units::Sound {
            phoneme: corpus.label(c).map_or("sp", phoneme_identity),
            range: layout::source_samples(corpus, c, rate as f64),
        }
    }))
}

/// A loaded source, ready to plan edits of it (keeps the search cache between edits).
pub struct Planner<'a> {
    clip: SourceClip,
    params: Option<&'a dyn FrameParams>,
    /// Parameters the planner owns (a planner kept across edits, e.g. by the editor).
    shared: Option<Arc<dyn FrameParams + Send>>,
    pronounce: Box<dyn Pronounce + 'a>,
    searcher: Option<Searcher>,
    model: DurationModel,
    /// The speaker's mouth model (`None` without face parameters or with
    /// `options.mouth_model` 0).
    mouth: Option<MouthModel>,
    /// The source's cuts for the `cut_slack_s` they were made with (made at the first plan;
    /// they depend on the source only, so the editor's re-plan after every keystroke does
    /// not scan the pauses of the whole video again).
    cuts: std::sync::Mutex<Option<(f64, Arc<Vec<u64>>)>>,
    /// Edge sounds of `unit_sounds`' phones measured by the own voice's unit selection so
    /// far (each keystroke's plan measures only new candidates).
    unit_edges: crate::engine::voice::units::EdgeStore,
    /// The same corpus matched by phoneme, not viseme (where the own voice's sounds are
    /// cut), indexed for the unit selection once (an hour holds 100 k phones).
    unit_sounds: Option<crate::engine::voice::sound_table::SoundTable>,
    pub options: PlanOptions,
}

impl<'a> Planner<'a> {
    /// Plans for `clip`; phones of new words from `pronounce`.
    pub fn new(
        clip: SourceClip,
        params: Option<&'a dyn FrameParams>,
        pronounce: Box<dyn Pronounce + 'a>,
        options: PlanOptions,
    ) -> Result<Self, PlanError> {
        Self::build(clip, params, params, pronounce, options)
    }

    /// `new`, with the parameters that decide the searchable corpus given apart from the
    /// ones kept (so an owning planner can pass its own).
    fn build(
        clip: SourceClip,
        params: Option<&'a dyn FrameParams>,
        corpus_params: Option<&dyn FrameParams>,
        pronounce: Box<dyn Pronounce + 'a>,
        options: PlanOptions,
    ) -> Result<Self, PlanError> {
        if clip.frames == 0 {
            return Err(PlanError::NoFrames);
        }
        trace("source audio read");
        let phones = searchable_phones(&clip, corpus_params, &options.exclude_from_corpus);
        trace("searchable phones");
        let mut options = options;
        if options.visual_lead_s.is_none() {
            let lead = corpus_params
                .and_then(|p| estimate_visual_lead(&phones, p, clip.fps.as_f64(), clip.frames));
            options.visual_lead_s = Some(lead.unwrap_or(0.0));
            trace("visual lead");
        }
        let (searcher, unit_sounds, model) = if phones.is_empty() {
            (None, None, DurationModel::typical())
        } else {
            let corpus = Arc::new(Corpus::new(&phones)?);
            let model = DurationModel::from_corpus(&corpus);
            let sounds = Corpus::new_phonemic(&phones)?;
            (
                Some(Searcher::new(corpus, options.search)?),
                Some(unit_sounds(&sounds, clip.sample_rate)),
                model,
            )
        };
        trace("corpus and duration model");
        let pronounce: Box<dyn Pronounce + 'a> = if options.speaker_pronunciations {
            Box::new(lexicon::SpeakerPronouncer {
                lexicon: SpeakerLexicon::from_words(&clip.words, &options.exclude_from_corpus),
                inner: pronounce,
            })
        } else {
            pronounce
        };
        trace("speaker lexicon");
        let mouth = corpus_params
            .filter(|_| options.mouth_model > 0.0)
            .and_then(|p| {
                let prior = options
                    .mouth_prior
                    .as_deref()
                    .zip(p.basis())
                    .map(|(prior, basis)| mouth_model::Prior {
                        model: &prior.model,
                        basis,
                    });
                MouthModel::fit_with_prior(
                    &clip.phones,
                    p,
                    clip.fps.as_f64(),
                    clip.frames,
                    &options.exclude_from_corpus,
                    &mouth_model::LAMBDAS,
                    prior.as_ref(),
                )
            });
        trace("mouth model");
        Ok(Self {
            clip,
            params,
            shared: None,
            pronounce,
            searcher,
            model,
            mouth,
            cuts: std::sync::Mutex::new(None),
            unit_edges: Default::default(),
            unit_sounds,
            options,
        })
    }

    /// A project's source: its aligned words and phones, its audio at the source rate, and
    /// the dictionary G2P for new words.
    pub fn open(
        project: &Project,
        params: Option<&'a dyn FrameParams>,
        options: PlanOptions,
    ) -> Result<Self, PlanError> {
        trace("open");
        let clip = source_clip(project)?;
        let pronounce = Box::new(DictPronouncer {
            espeak: EspeakNg::default(),
        });
        let planner = Self::new(clip, params, pronounce, options)?;
        planner.use_cached_cuts(project);
        Ok(planner)
    }

    /// A planner that owns its face parameters, to keep across edits (the editor re-plans
    /// after every change without re-reading the source's audio).
    pub fn open_owned(
        project: &Project,
        params: Option<Arc<dyn FrameParams + Send>>,
        options: PlanOptions,
    ) -> Result<Planner<'static>, PlanError> {
        let clip = source_clip(project)?;
        let pronounce = Box::new(DictPronouncer {
            espeak: EspeakNg::default(),
        });
        let corpus_params = params.as_deref().map(|p| p as &dyn FrameParams);
        let mut planner = Planner::build(clip, None, corpus_params, pronounce, options)?;
        planner.shared = params;
        planner.use_cached_cuts(project);
        Ok(planner)
    }

    pub fn clip(&self) -> &SourceClip {
        &self.clip
    }

    /// Loads what pronouncing new words needs (CMUdict, espeak-ng's library: about 200 ms)
    /// now. The editor calls it in its planner's loader: it re-plans at every keystroke, and
    /// a word being typed is rarely in the dictionary, so the first keystroke's plan paid it.
    pub fn warm_pronouncer(&self) {
        // A pronouncer that cannot answer fails again, and says why, at the first plan.
        let _ = self.pronounce.phones(WARM_UP_TOKEN, None, None);
        trace("pronouncer warmed");
    }

    /// DP cells the viseme search has computed over every plan of this planner (its piece
    /// cache carries over between plans, so typing one more letter costs only new pieces).
    pub fn search_cells(&self) -> u64 {
        self.searcher.as_ref().map_or(0, Searcher::cells_computed)
    }

    /// Viseme searches started by this planner's plans so far.
    pub fn searches_started(&self) -> u64 {
        self.searcher.as_ref().map_or(0, Searcher::searches_started)
    }

    /// The plan for the edited transcript `edited_text`.
    pub fn plan(&self, edited_text: &str, ctx: &JobContext) -> Result<Plan, PlanError> {
        let edited = crate::transcript::words_from_text(edited_text);
        self.plan_words(&edited, ctx)
    }

    /// The plan for edited display words (copied words are matched to the original by text).
    pub fn plan_words(&self, edited: &[Word], ctx: &JobContext) -> Result<Plan, PlanError> {
        ctx.report(0.0, "diff");
        let tx = crate::transcript::diff(&self.clip.words, edited);
        self.plan_transaction(&tx, edited, ctx)
    }

    /// The plan of an edited transcript (its transaction and words).
    pub fn plan_edit(
        &self,
        edited: &crate::transcript::word_edit::EditedTranscript,
        ctx: &JobContext,
    ) -> Result<Plan, PlanError> {
        self.plan_transaction(&edited.edit, &edited.words, ctx)
    }

    /// The plan of an explicit transaction `tx` whose target is `edited` (e.g. source words
    /// re-spoken as new words, for leave-one-out measurements).
    pub fn plan_transaction(
        &self,
        tx: &crate::transcript::Transaction,
        edited: &[Word],
        ctx: &JobContext,
    ) -> Result<Plan, PlanError> {
        trace("plan: start");
        let voice = self.voice_slices(tx, ctx)?;
        trace("plan: voice");
        let cuts = self.cuts();
        trace("plan: cuts");
        let env = self.env(&voice, cuts);
        ctx.report(0.1, "layout and search");
        let lay = layout::layout(&env, tx, edited, ctx)?;
        trace("plan: layout and search");
        ctx.check_cancelled()?;
        ctx.report(0.6, "regions");
        let regs = regions::regions(&env, &lay, edited);
        trace("plan: regions");
        ctx.report(0.7, "frames");
        let fps = self.options.fps.unwrap_or(self.clip.fps);
        let params = self
            .params
            .or(self.shared.as_deref().map(|p| p as &dyn FrameParams));
        let frames = frames::frames(&env, &lay, &regs, fps, params)?;
        trace("plan: frames");
        ctx.report(0.9, "audio");
        let plan = audio::assemble(&env, lay, regs, frames, fps, params);
        plan.check()
            .map_err(|e| PlanError::Internal(e.to_string()))?;
        trace("plan: audio");
        ctx.report(1.0, "done");
        Ok(plan)
    }

    /// What layout, regions, frames and audio read of this planner, for one plan's
    /// `voice` slices and the source's `cuts`.
    fn env<'v>(&'v self, voice: &'v [layout::VoiceSlice], cuts: Arc<Vec<u64>>) -> layout::Env<'v> {
        layout::Env {
            clip: &self.clip,
            mono: crate::engine::voice::MonoView::new(&self.clip.audio, self.clip.channels),
            pronounce: self.pronounce.as_ref(),
            searcher: self.searcher.as_ref(),
            model: &self.model,
            options: &self.options,
            voice,
            mouth: self.mouth.as_ref(),
            cuts,
            unit_sounds: self.unit_sounds.as_ref(),
            unit_edges: &self.unit_edges,
        }
    }
}

impl Planner<'_> {
    /// What the source's cuts depend on, as a digest: the words' times, the audio's rate and
    /// length, and `cut_slack_s` (the key of [`crate::engine::project::cuts_cache`]).
    pub fn cuts_key(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        let c = &self.clip;
        h.update(format!(
            "cuts v1 rate {} frames {} fps {}/{} slack {:?}\n",
            c.sample_rate, c.frames, c.fps.num, c.fps.den, self.options.cut_slack_s
        ));
        for w in &c.words {
            h.update(format!(
                "{:?} {:?}\n",
                w.start.map(|s| s.0),
                w.end.map(|e| e.0)
            ));
        }
        format!("{:x}", h.finalize())
    }

    /// The source's cuts (made now unless known), e.g. for `annotate` to cache them.
    pub fn source_cuts(&self) -> Arc<Vec<u64>> {
        self.cuts()
    }

    /// Takes the cuts from the project's cache when they were made for this source, these
    /// words and this setting (reading a file, not writing one).
    fn use_cached_cuts(&self, project: &Project) {
        let key = self.cuts_key();
        let Some(cuts) = crate::engine::project::cuts_cache::read(project, &key) else {
            return;
        };
        if cuts.len() == self.clip.words.len() + 1 {
            let mut held = self.cuts.lock().unwrap_or_else(|e| e.into_inner());
            *held = Some((self.options.cut_slack_s, Arc::new(cuts)));
        }
    }

    /// The source's cuts for the current `options.cut_slack_s` (made once, then shared).
    fn cuts(&self) -> Arc<Vec<u64>> {
        let slack = self.options.cut_slack_s;
        let mut held = self.cuts.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, cuts)) = held.as_ref().filter(|(s, _)| *s == slack) {
            return Arc::clone(cuts);
        }
        let mono = crate::engine::voice::MonoView::new(&self.clip.audio, self.clip.channels);
        let cuts = Arc::new(layout::cuts(&self.clip, mono, slack));
        *held = Some((slack, Arc::clone(&cuts)));
        cuts
    }

    /// The takes that speak each insertion of `tx` (none for the own voice).
    fn voice_slices(
        &self,
        tx: &crate::transcript::Transaction,
        ctx: &JobContext,
    ) -> Result<Vec<layout::VoiceSlice>, PlanError> {
        if self.options.voice == VoiceChoice::Own {
            return Ok(Vec::new());
        }
        let groups: Vec<Vec<String>> = tx
            .pieces()
            .iter()
            .filter_map(|p| match p {
                crate::transcript::Piece::New { words } => {
                    Some(words.iter().map(|w| w.text.clone()).collect())
                }
                _ => None,
            })
            .collect();
        let prepared = crate::engine::voice::take::prepare(
            &self.options.voice,
            &groups,
            self.clip.sample_rate,
            self.clip.channels,
            ctx,
        )?;
        let mut distinct: Vec<Arc<crate::engine::voice::take::Take>> = Vec::new();
        Ok(prepared
            .into_iter()
            .map(|(data, words)| {
                let take = match distinct.iter().position(|d| Arc::ptr_eq(d, &data)) {
                    Some(i) => i,
                    None => {
                        distinct.push(Arc::clone(&data));
                        distinct.len() - 1
                    }
                };
                layout::VoiceSlice {
                    take: take as u32,
                    data,
                    words,
                }
            })
            .collect())
    }
}

/// `RETAKE_TRACE_PLAN=1`: the time of each planning stage since the previous one on the same
/// thread, on stderr (for benchmarks of long videos). A stage named `… start` only resets the
/// clock, so each plan's lines are its own even when plans overlap (the editor's jobs).
pub(crate) fn trace(stage: &str) {
    use std::cell::Cell;
    use std::sync::OnceLock;
    use std::time::Instant;
    static ON: OnceLock<bool> = OnceLock::new();
    thread_local! {
        static LAST: Cell<Option<Instant>> = const { Cell::new(None) };
    }
    if !*ON.get_or_init(|| std::env::var_os("RETAKE_TRACE_PLAN").is_some()) {
        return;
    }
    let now = Instant::now();
    let last = LAST.with(|l| l.replace(Some(now)));
    if stage.ends_with(" start") {
        return;
    }
    let ms = last.map_or(0.0, |t| (now - t).as_secs_f64() * 1e3);
    eprintln!("plan trace {ms:9.1} ms  {stage}");
}

/// A project's source for planning: aligned words and phones, audio at the source rate.
/// The aligner's phones of `project` as corpus phones; `None` when its transcript is not
/// aligned.
fn aligned_phones(project: &Project) -> Option<Vec<CorpusPhone>> {
    let a = project.transcript.alignment.as_ref()?;
    Some(
        a.phones
            .iter()
            .map(|p| CorpusPhone {
                label: p.label.clone(),
                start: p.start,
                end: p.end,
            })
            .collect(),
    )
}

fn source_clip(project: &Project) -> Result<SourceClip, PlanError> {
    let media = &project.meta.media;
    let path = project.source_path();
    let (rate, channels) = media
        .audio
        .as_ref()
        .map_or((48_000, 1), |a| (a.sample_rate, a.channels.max(1)));
    let audio = crate::engine::project::audio_cache::source_audio(project, rate, channels)?;
    let words = project.transcript.words.clone();
    let phones = aligned_phones(project)
        .unwrap_or_else(|| crate::engine::search::corpus::phones_of_words(&words));
    let clip = SourceClip {
        words,
        phones,
        fps: media.fps_rational,
        frames: media.frames,
        sample_rate: rate,
        channels,
        audio,
        name: path.display().to_string(),
    };
    Ok(clip)
}

/// The plan of `edited_text` against `project` (reads the source audio).
pub fn plan(
    project: &Project,
    edited_text: &str,
    params: Option<&dyn FrameParams>,
    ctx: &JobContext,
) -> Result<Plan, PlanError> {
    Planner::open(project, params, PlanOptions::default())?.plan(edited_text, ctx)
}

/// The clip's phones for searching: phones over frames without a face become `sp`, which
/// the search never matches to speech, so new words are never made of faceless frames.
fn searchable_phones(
    clip: &SourceClip,
    params: Option<&dyn FrameParams>,
    exclude: &[[f64; 2]],
) -> Vec<CorpusPhone> {
    let mut phones = clip.phones.clone();
    for p in &mut phones {
        if exclude.iter().any(|r| p.start < r[1] && p.end > r[0]) {
            p.label = "sp".into();
        }
    }
    let Some(params) = params else {
        return phones;
    };
    let fps = clip.fps.as_f64();
    for p in &mut phones {
        let first = (p.start * fps).floor().max(0.0) as u32;
        let last = ((p.end * fps).ceil() as u32).min(clip.frames.saturating_sub(1));
        if (first..=last).any(|f| params.expression(f).is_none()) {
            p.label = "sp".into();
        }
    }
    phones
}
