//! The export dialog: what to write (an MP4, or a timeline for an NLE), where, which
//! renderer, the form of the watermark (never whether), and the consent statement without
//! which an edit is not exported. Runs `engine::export::export` — the same function as
//! `retake --render` — or `engine::nle::export_timeline` — the same as `retake timeline` — as
//! a cancellable job with progress, then checks what was written with `retake verify`'s
//! function and shows the result.

use std::path::PathBuf;

use crate::engine::compose::RendererKind;
use crate::engine::export::verify::verify;
use std::sync::Arc;

use crate::engine::blend::{Planner, VoiceChoice};
use crate::engine::export::{
    export, plan_for_export, ExportRequest, ExportSummary, LabelScope, Planned, WatermarkOptions,
};
use crate::engine::job::JobHandle;
use crate::engine::nle::{export_timeline, NleFormat, TimelineRequest};
use crate::engine::watermark::{Corner, LabelOptions};
use crate::timeline::plan::Plan;

use super::document::Document;

/// The dialog's state, kept between openings.
pub struct ExportDialog {
    pub open: bool,
    pub out: String,
    pub consent: String,
    pub renderer: RendererKind,
    /// The project has a trained neural renderer.
    pub neural_available: bool,
    /// Voice of new words: 0 own, 1 espeak-ng TTS, 2 the recording at `take_path`.
    pub voice: usize,
    pub take_path: String,
    /// The espeak-ng voice of TTS (`de` to translate); empty: the project language's.
    pub tts_voice: String,
    pub corner: Corner,
    pub scope: LabelScope,
    /// `None`: an MP4; `Some(format)`: a timeline for an NLE.
    pub timeline: Option<NleFormat>,
    /// A timeline's media referenced relative to its folder.
    pub relative: bool,
    /// Re-encode every frame of an MP4 instead of copying unedited GOPs.
    pub reencode_all: bool,
    /// A certificate chain and key to sign the C2PA manifest with (both empty: retake's
    /// local signing certificate).
    pub sign_cert: String,
    pub sign_key: String,
    job: Option<JobHandle<Result<String, String>>>,
    pub last_result: Option<String>,
}

impl Default for ExportDialog {
    fn default() -> Self {
        Self {
            open: false,
            out: String::new(),
            consent: String::new(),
            renderer: RendererKind::Transfer,
            neural_available: false,
            voice: 0,
            take_path: String::new(),
            tts_voice: String::new(),
            corner: Corner::BottomRight,
            scope: LabelScope::Synthesized,
            timeline: None,
            relative: false,
            reencode_all: false,
            sign_cert: String::new(),
            sign_key: String::new(),
            job: None,
            last_result: None,
        }
    }
}

const CORNERS: [(Corner, &str); 4] = [
    (Corner::TopLeft, "top left"),
    (Corner::TopRight, "top right"),
    (Corner::BottomLeft, "bottom left"),
    (Corner::BottomRight, "bottom right"),
];

/// The status line of a finished MP4 export.
fn summary_line(s: &ExportSummary, verified: &str) -> String {
    format!(
        "exported {} ({} frames, {} synthesized and watermarked; {:.1} s copied, {:.1} s re-encoded) in {:.1} s; {verified}",
        s.out.display(),
        s.frames,
        s.synthesized_frames,
        s.video.copied_s,
        s.video.reencoded_s,
        s.timings.total_s
    )
}

impl ExportDialog {
    /// Open the dialog, proposing `NAME-edited.mp4` beside the project.
    pub fn show_for(&mut self, doc: &Document) {
        if self.out.is_empty() {
            let dir = doc.project.dir();
            let stem = dir
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "export".into());
            let parent = dir.parent().map(PathBuf::from).unwrap_or_default();
            self.out = parent
                .join(format!("{stem}-edited.mp4"))
                .display()
                .to_string();
        }
        let had = self.neural_available;
        self.neural_available = crate::engine::neural::has_trained_model(doc.project.dir());
        if self.neural_available && !had {
            self.renderer = RendererKind::Neural;
        } else if !self.neural_available && self.renderer == RendererKind::Neural {
            self.renderer = RendererKind::Transfer;
        }
        self.open = true;
    }

    pub fn is_running(&self) -> bool {
        self.job.is_some()
    }

    /// Collect a finished job; returns a status line when one finished.
    pub fn poll(&mut self) -> Option<String> {
        if !self.job.as_ref().is_some_and(JobHandle::is_finished) {
            return None;
        }
        let line = match self.job.take()?.join() {
            Some(Ok(line)) => line,
            Some(Err(e)) => format!("export failed: {e}"),
            None => "export stopped unexpectedly".into(),
        };
        self.last_result = Some(line.clone());
        Some(line)
    }

    /// Collect a finished job into `last_result`; true when one finished (tests, the app).
    pub fn poll_done(&mut self) -> bool {
        self.poll().is_some()
    }

    /// Whether the Export button may start: a path, and consent when there are edits.
    pub fn ready(&self, edited: bool) -> Result<(), &'static str> {
        if self.out.trim().is_empty() {
            return Err("choose where to write the video");
        }
        let ext = std::path::Path::new(self.out.trim())
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match self.timeline {
            Some(f) if ext.as_deref() != Some(f.extension()) => {
                return Err("a timeline's name ends in .otio, .fcpxml or .edl, as its format")
            }
            None if !matches!(ext.as_deref(), Some("mp4" | "m4v" | "mov")) => {
                return Err("a video's name ends in .mp4, .m4v or .mov")
            }
            _ => {}
        }
        if edited && self.consent.trim().is_empty() {
            return Err("an edit is exported only with a consent statement");
        }
        let tts = self.tts_voice.trim();
        if self.voice == 1 && !tts.is_empty() && !crate::engine::phonetics::is_voice_name(tts) {
            return Err("a TTS voice is an espeak-ng voice name, e.g. en-us, de or fr");
        }
        match (
            self.sign_cert.trim().is_empty(),
            self.sign_key.trim().is_empty(),
        ) {
            (true, true) => {}
            (false, false) => {
                for f in [&self.sign_cert, &self.sign_key] {
                    if !std::path::Path::new(f.trim()).is_file() {
                        return Err("the signing certificate or key file does not exist");
                    }
                }
            }
            _ => return Err("signing with your own certificate needs both its chain and its key"),
        }
        Ok(())
    }

    /// Who signs the C2PA manifest.
    fn signing(&self) -> crate::engine::signing::IdentityChoice {
        let (cert, key) = (self.sign_cert.trim(), self.sign_key.trim());
        if cert.is_empty() || key.is_empty() {
            crate::engine::signing::IdentityChoice::Local
        } else {
            crate::engine::signing::IdentityChoice::Files {
                cert: PathBuf::from(cert),
                key: PathBuf::from(key),
            }
        }
    }

    /// Start the export of `doc` (the caller checked [`ready`](Self::ready)). `planned`:
    /// the editor's planner and its plan of the document's current revision, exported as
    /// they are when new words are in the speaker's own voice (no second plan).
    pub fn start(
        &mut self,
        doc: &Document,
        planned: Option<(Arc<Planner<'static>>, Plan)>,
        repaint: egui::Context,
    ) {
        let req = ExportRequest {
            reencode_all: self.reencode_all,
            out: PathBuf::from(self.out.trim()),
            renderer: self.renderer,
            consent: Some(self.consent.trim().to_owned()).filter(|c| !c.is_empty()),
            watermark: WatermarkOptions {
                label: LabelOptions {
                    corner: self.corner,
                    ..LabelOptions::default()
                },
                scope: self.scope,
            },
            signing: self.signing(),
        };
        let voice = match self.voice {
            1 => VoiceChoice::Tts {
                voice: match self.tts_voice.trim() {
                    "" => crate::engine::blend::default_tts_voice(&doc.project.meta.language),
                    v => v.to_owned(),
                },
            },
            2 => VoiceChoice::Recorded {
                path: PathBuf::from(self.take_path.trim()),
            },
            _ => VoiceChoice::Own,
        };
        let planned = planned.filter(|_| voice == VoiceChoice::Own);
        let (project, edited) = (doc.project.clone(), doc.edited());
        let timeline = self.timeline.map(|format| TimelineRequest {
            out: req.out.clone(),
            format,
            relative: self.relative,
            renderer: req.renderer,
            consent: req.consent.clone(),
            watermark: req.watermark.clone(),
            signing: req.signing.clone(),
        });
        self.job = Some(crate::engine::job::spawn(
            move |jc| {
                let (planner, plan) = match planned {
                    Some((planner, plan)) => (planner, plan),
                    None => {
                        let (planner, plan) =
                            plan_for_export(&project, &edited, voice, &jc.sub(0.0, 0.1))
                                .map_err(|e| e.to_string())?;
                        (Arc::new(planner), plan)
                    }
                };
                let planned = Planned {
                    edited: &edited,
                    planner: &planner,
                    plan: &plan,
                };
                if let Some(treq) = timeline {
                    let s = export_timeline(&project, planned, &treq, &jc.sub(0.1, 0.9))
                        .map_err(|e| e.to_string())?;
                    let mut unmarked = 0;
                    for r in &s.regions {
                        if !verify(r, &jc.sub(0.9, 1.0)).is_ok_and(|v| v.watermarked) {
                            unmarked += 1;
                        }
                    }
                    return Ok(format!(
                        "wrote timeline {} ({} clips, {:.2} s) and {} synthesized region file(s) beside it; verify: {}",
                        s.out.display(),
                        s.clips,
                        s.duration_s,
                        s.regions.len(),
                        match unmarked {
                            0 => "every region watermarked".to_owned(),
                            n => format!("{n} region(s) WITHOUT A WATERMARK FOUND — please report this"),
                        }
                    ));
                }
                let summary = export(&project, planned, &req, &jc.sub(0.1, 0.85))
                    .map_err(|e| e.to_string())?;
                // Check the file as a viewer would: `retake verify` on what was written.
                let verified = match verify(&summary.out, &jc.sub(0.85, 1.0)) {
                    Ok(v) if v.watermarked => {
                        let ranges: Vec<String> = v
                            .synthetic_ranges
                            .iter()
                            .map(|r| format!("{:.2}–{:.2} s", r[0], r[1]))
                            .collect();
                        format!("verify: watermark found, synthesized {}", ranges.join(", "))
                    }
                    Ok(_) if summary.synthesized_frames == 0 => {
                        "verify: no synthesized frames, no watermark".into()
                    }
                    Ok(v) => format!(
                        "verify: WATERMARK NOT FOUND (score {:.1} < {:.1}) — please report this",
                        v.max_score, v.threshold
                    ),
                    Err(e) => format!("verify failed: {e}"),
                };
                Ok(summary_line(&summary, &verified))
            },
            move || repaint.request_repaint(),
        ));
    }

    /// The dialog; `planned` gives the editor's plan of the current revision, if any.
    pub fn ui(
        &mut self,
        ctx: &egui::Context,
        doc: &Document,
        planned: impl FnOnce() -> Option<(Arc<Planner<'static>>, Plan)>,
    ) {
        if !self.open {
            return;
        }
        let edited = doc.is_edited();
        let mut open = self.open;
        let mut clicked = false;
        egui::Window::new("Export video")
            .open(&mut open)
            .collapsible(false)
            .resizable(false)
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    ui.label("Write");
                    let before = self.timeline;
                    if ui.radio(self.timeline.is_none(), "MP4").clicked() {
                        self.timeline = None;
                    }
                    if ui.radio(self.timeline.is_some(), "Timeline for an NLE").clicked()
                        && self.timeline.is_none()
                    {
                        self.timeline = Some(NleFormat::Fcpxml);
                    }
                    if self.timeline.is_some() {
                        for (f, name) in [
                            (NleFormat::Fcpxml, "FCPXML"),
                            (NleFormat::Otio, "OTIO"),
                            (NleFormat::Edl, "EDL"),
                        ] {
                            ui.radio_value(&mut self.timeline, Some(f), name);
                        }
                    }
                    match self.timeline {
                        Some(_) => ui.checkbox(&mut self.relative, "relative paths"),
                        None => ui.checkbox(&mut self.reencode_all, "re-encode every frame"),
                    };
                    if self.timeline != before {
                        let ext = self.timeline.map_or("mp4", NleFormat::extension);
                        self.out = PathBuf::from(self.out.trim())
                            .with_extension(ext)
                            .display()
                            .to_string();
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("Write to");
                    ui.add(egui::TextEdit::singleline(&mut self.out).desired_width(360.0));
                });
                ui.horizontal(|ui| {
                    ui.label("Renderer");
                    if self.neural_available {
                        ui.radio_value(&mut self.renderer, RendererKind::Neural, "neural (trained)");
                    }
                    for (k, name) in [
                        (RendererKind::Transfer, "transfer (photoreal)"),
                        (RendererKind::Composite, "composite (model)"),
                    ] {
                        ui.radio_value(&mut self.renderer, k, name);
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("New words spoken by");
                    ui.radio_value(&mut self.voice, 0, "own voice");
                    ui.radio_value(&mut self.voice, 1, "espeak-ng TTS");
                    ui.add_enabled(
                        self.voice == 1,
                        egui::TextEdit::singleline(&mut self.tts_voice)
                            .hint_text("voice: en-us, de, fr…")
                            .desired_width(110.0),
                    );
                    ui.radio_value(&mut self.voice, 2, "recorded take:");
                    ui.add_enabled(
                        self.voice == 2,
                        egui::TextEdit::singleline(&mut self.take_path)
                            .hint_text("take.wav")
                            .desired_width(200.0),
                    );
                });
                ui.separator();
                ui.label("Watermark: every edited frame carries a visible \"AI-edited\" label and an invisible mark; the file is tagged as synthetic, gets a provenance record and a signed C2PA manifest.");
                ui.horizontal(|ui| {
                    ui.label("Sign with");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.sign_cert)
                            .hint_text("certificate chain .pem (empty: retake's local one)")
                            .desired_width(260.0),
                    );
                    ui.add(
                        egui::TextEdit::singleline(&mut self.sign_key)
                            .hint_text("its key .pem")
                            .desired_width(160.0),
                    );
                });
                ui.horizontal(|ui| {
                    ui.label("Label corner");
                    for (c, name) in CORNERS {
                        ui.radio_value(&mut self.corner, c, name);
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("Label on");
                    ui.radio_value(&mut self.scope, LabelScope::Synthesized, "edited frames");
                    ui.radio_value(&mut self.scope, LabelScope::WholeVideo, "the whole video");
                });
                ui.separator();
                ui.label("Consent: who is shown, and that they agreed to this synthetic edit.");
                ui.add(
                    egui::TextEdit::multiline(&mut self.consent)
                        .desired_rows(2)
                        .desired_width(420.0)
                        .hint_text("e.g. I am the person shown and I made this edit."),
                );
                ui.separator();
                if let Some(job) = &self.job {
                    let p = job.progress();
                    ui.add(egui::ProgressBar::new(p.fraction).text(p.stage));
                    if ui.button("Cancel export").clicked() {
                        job.cancel();
                    }
                } else {
                    let ready = self.ready(edited);
                    ui.horizontal(|ui| {
                        let button = ui.add_enabled(ready.is_ok(), egui::Button::new("Export"));
                        if let Err(why) = ready {
                            ui.label(why);
                        }
                        if button.clicked() {
                            clicked = true;
                        }
                    });
                }
                if let Some(r) = &self.last_result {
                    ui.label(r);
                }
            });
        self.open = open;
        if clicked {
            self.start(doc, planned(), ctx.clone());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ExportDialog;

    #[test]
    fn a_tts_voice_must_be_an_espeak_ng_voice_name() {
        let mut d = ExportDialog {
            out: "/tmp/out.mp4".into(),
            consent: "the speaker agreed".into(),
            voice: 1,
            ..ExportDialog::default()
        };
        assert_eq!(d.ready(true), Ok(()), "empty: the project language's voice");
        d.tts_voice = "de".into();
        assert_eq!(d.ready(true), Ok(()));
        d.tts_voice = "de; rm".into();
        assert!(d.ready(true).unwrap_err().contains("espeak-ng voice"));
        d.voice = 0;
        assert_eq!(d.ready(true), Ok(()), "only checked for TTS");
    }

    #[test]
    fn signing_with_your_own_certificate_needs_both_files() {
        let dir = tempfile::tempdir().unwrap();
        let cert = dir.path().join("chain.pem");
        std::fs::write(&cert, "x").unwrap();
        let mut d = ExportDialog {
            out: "/tmp/out.mp4".into(),
            consent: "the speaker agreed".into(),
            sign_cert: cert.display().to_string(),
            ..ExportDialog::default()
        };
        assert!(d.ready(true).unwrap_err().contains("both"));
        d.sign_key = dir.path().join("missing.pem").display().to_string();
        assert!(d.ready(true).unwrap_err().contains("does not exist"));
        d.sign_key = cert.display().to_string();
        assert_eq!(d.ready(true), Ok(()));
        assert!(matches!(
            d.signing(),
            crate::engine::signing::IdentityChoice::Files { .. }
        ));
    }
}
