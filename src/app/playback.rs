//! Playback: the transport (playhead and shuttle rate), seeking by time and by word, and
//! the sound — the source's audio, or the edit's once its plan is rendered to samples —
//! kept in step with the transport (while playing at normal speed the audio is the clock).
//!
//! Owns the audio clips and the playhead; reads the plan.

use std::sync::Arc;

use super::audio_out::AudioOut;
use super::error::AppError;
use super::media_worker::SourceAudio;
use super::RetakeApp;
use crate::engine::job::{spawn, take_finished, JobHandle};
use crate::engine::voice::edit_audio::{AudioLayout, EditAudio};
use crate::timeline::plan::RegionKind;

/// Playback state of the viewer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transport {
    /// Playhead in seconds: of the source, or of the edited output when there is an edit.
    pub time_s: f64,
    /// 0 = paused; 1 = normal speed forward; negative = backward (J/K/L shuttle).
    pub rate: f64,
}

/// The sound and what it plays.
pub struct Sound {
    pub out: AudioOut,
    source: Option<SourceAudio>,
    pub(super) source_job: Option<JobHandle<Result<SourceAudio, String>>>,
    /// The edited output's audio for the plan of revision `.0`, being rendered.
    edit_job: Option<(u64, JobHandle<EditAudio>)>,
    /// Which clip the player holds: `None` the source, `Some(rev)` the edit of `rev`.
    clip: Option<Option<u64>>,
}

impl Sound {
    pub fn open() -> Self {
        Self {
            out: AudioOut::open(),
            source: None,
            source_job: None,
            edit_job: None,
            clip: None,
        }
    }

    /// Forget the clips of the previous document.
    pub fn reset(&mut self) {
        self.source = None;
        self.edit_job = None;
        self.clip = None;
        self.out.pause();
    }
}

impl RetakeApp {
    pub fn fps(&self) -> f64 {
        self.doc.as_ref().map_or(30.0, |d| d.project.meta.media.fps)
    }

    pub fn duration_s(&self) -> f64 {
        if let Some(plan) = self.shown_plan() {
            return plan.duration_s;
        }
        self.doc
            .as_ref()
            .map_or(0.0, |d| d.project.meta.media.video_duration_s)
    }

    pub fn seek(&mut self, t: f64) {
        self.transport.time_s = t.clamp(0.0, (self.duration_s() - 1e-6).max(0.0));
    }

    /// Seek to word `i` of the edited transcript: its place in the edited output when there
    /// is a plan, else its source time.
    pub fn seek_word(&mut self, i: usize) {
        let Some(doc) = &self.doc else { return };
        let start = doc.words().get(i).and_then(|w| w.start).map(|s| s.0);
        if let Some(plan) = self.edit_plan() {
            // The plan knows when every word of the edit is said.
            if let Some(&[t, _]) = plan.word_times.get(i) {
                self.seek(t);
                return;
            }
            if let Some(r) = plan
                .regions
                .iter()
                .find(|r| r.words[0] <= i && i < r.words[1])
            {
                let t = match start {
                    Some(s) if r.kind != RegionKind::Synthesized => {
                        let span = (r.source_end_s - r.source_start_s).max(1e-6);
                        r.start_s + (s - r.source_start_s) / span * (r.end_s - r.start_s)
                    }
                    _ => {
                        let n = (r.words[1] - r.words[0]).max(1) as f64;
                        r.start_s + (i - r.words[0]) as f64 / n * (r.end_s - r.start_s)
                    }
                };
                self.seek(t.clamp(r.start_s, r.end_s));
                return;
            }
        }
        if let Some(s) = start {
            self.seek(s);
        }
    }

    /// The word under the playhead (in the edited output when there is a plan of the edit).
    pub fn playing_word(&self) -> Option<usize> {
        let t = self.transport.time_s;
        if let Some(plan) = self.edit_plan() {
            return plan.word_times.iter().position(|o| o[0] <= t && t < o[1]);
        }
        let doc = self.doc.as_ref()?;
        doc.words()
            .iter()
            .position(|w| matches!((w.start, w.end), (Some(s), Some(e)) if s.0 <= t && t < e.0))
    }

    pub(super) fn current_frame(&self) -> u32 {
        let f = (self.transport.time_s * self.fps()).floor() as i64;
        let last = self
            .doc
            .as_ref()
            .map_or(0, |d| d.project.meta.media.frames.saturating_sub(1));
        f.clamp(0, i64::from(last)) as u32
    }

    /// Advance the playhead by the time since the last frame at the shuttle rate.
    pub(super) fn tick_transport(&mut self, dt: f64) {
        if self.transport.rate != 0.0 {
            let t = self.transport.time_s + dt * self.transport.rate;
            if t <= 0.0 || t >= self.duration_s() {
                self.transport.rate = 0.0;
            }
            self.seek(t);
            self.ctx.request_repaint();
        }
    }

    /// Keep the player on the right clip (source, or the edit's audio once rendered) and in
    /// step with the transport.
    pub(super) fn tick_audio(&mut self) {
        match take_finished(&mut self.sound.source_job) {
            Some(Some(Ok(a))) => self.sound.source = Some(a),
            Some(Some(Err(problem))) => self.report(AppError::Media {
                what: "audio",
                problem,
            }),
            Some(None) => self.report(AppError::JobStopped("audio")),
            None => {}
        }
        let want: Option<u64> = self.edit_plan().and(self.planning.done_for);
        let pending = self.sound.edit_job.as_ref().map(|(r, _)| *r);
        let layout = want
            .filter(|&rev| pending != Some(rev) && self.sound.clip != Some(Some(rev)))
            .and(self.edit_plan())
            .map(AudioLayout::of);
        let s = &mut self.sound;
        let Some(src) = &s.source else { return };
        // Render the edit's audio off the UI thread when a new plan arrives: its edited
        // parts only (the rest is read from the source as it plays).
        if let (Some(rev), Some(layout)) = (want, layout) {
            let samples = Arc::clone(&src.samples);
            let repaint = self.ctx.clone();
            // A newer plan replaces the render of an older one.
            let job = spawn(
                move |_| {
                    let audio = EditAudio::new(&layout, &samples);
                    repaint.request_repaint();
                    audio
                },
                || {},
            );
            s.edit_job = Some((rev, job));
        }
        if s.edit_job.as_ref().is_some_and(|(_, j)| j.is_finished()) {
            if let Some((rev, job)) = s.edit_job.take() {
                if let (Some(edit), true) = (job.join(), want == Some(rev)) {
                    let source = Arc::clone(&src.samples);
                    s.out
                        .set_edit(Arc::new(edit), source, src.rate, src.channels);
                    s.clip = Some(Some(rev));
                }
            }
        }
        if want.is_none() && s.clip != Some(None) {
            s.out
                .set_clip(Arc::clone(&src.samples), src.rate, src.channels);
            s.clip = Some(None);
        }
        let normal = self.transport.rate == 1.0;
        if normal && !s.out.is_playing() {
            s.out.play_from(self.transport.time_s);
        } else if !normal && s.out.is_playing() {
            s.out.pause();
        } else if let Some(t) = s.out.position_s() {
            // Follow the audio clock; a seek moves the audio instead.
            if (t - self.transport.time_s).abs() > 0.15 {
                s.out.play_from(self.transport.time_s);
            } else {
                self.transport.time_s = t;
            }
        }
    }
}
