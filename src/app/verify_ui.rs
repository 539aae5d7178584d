//! File ▸ Verify: `retake verify` on a video the user names, as a cancellable job with
//! progress, and its finding rendered: what the invisible mark says (synthesized ranges,
//! the project it came from), what the signed C2PA manifest says (valid, trusted, issuer,
//! or tampered) and what the tags and the provenance record say.
//!
//! Must not decide anything itself: the lines are the CLI's findings, in words.

use std::path::PathBuf;

use crate::engine::export::verify::{verify, VerifyReport};
use crate::engine::job::JobHandle;

/// How a line reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tone {
    /// Evidence of synthesis or a valid signature.
    Found,
    /// Nothing found.
    Plain,
    /// Tampering or a broken manifest.
    Warning,
}

/// The dialog's state, kept between openings.
#[derive(Default)]
pub struct VerifyDialog {
    pub open: bool,
    pub path: String,
    job: Option<JobHandle<Result<VerifyReport, String>>>,
    /// The last finding: the file and its lines.
    pub finding: Option<(PathBuf, Vec<(Tone, String)>)>,
}

fn ranges_text(ranges: &[[f64; 2]]) -> String {
    ranges
        .iter()
        .map(|r| format!("{:.2}–{:.2} s", r[0], r[1]))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The report in words, one line per source of evidence.
pub fn finding_lines(r: &VerifyReport) -> Vec<(Tone, String)> {
    let mut lines = Vec::new();
    lines.push(if r.watermarked {
        (
            Tone::Found,
            format!(
                "Invisible mark: synthesized {}{} (score {:.1}, threshold {:.1})",
                ranges_text(&r.synthetic_ranges),
                r.payload
                    .map(|p| format!(", project {:08x}", p.project_id))
                    .unwrap_or_default(),
                r.max_score,
                r.threshold
            ),
        )
    } else {
        (
            Tone::Plain,
            format!(
                "Invisible mark: none in {} frames (strongest score {:.1}, threshold {:.1})",
                r.frames_checked, r.max_score, r.threshold
            ),
        )
    });
    let c = &r.c2pa;
    lines.push(if !c.present {
        (Tone::Plain, format!("C2PA manifest: {}", c.finding))
    } else if !c.valid {
        (Tone::Warning, format!("C2PA manifest: {}", c.finding))
    } else {
        let declared = if c.synthetic_ranges.is_empty() {
            String::new()
        } else {
            format!(
                "; declares synthesized {}",
                ranges_text(&c.synthetic_ranges)
            )
        };
        (
            Tone::Found,
            format!("C2PA manifest: {}{declared}", c.finding),
        )
    });
    lines.push(match (r.metadata.synthetic_tag, &r.metadata.provenance) {
        (true, Some(_)) => (
            Tone::Found,
            "MP4 tags: synthetically edited; provenance record beside the file".into(),
        ),
        (true, None) => (Tone::Found, "MP4 tags: synthetically edited".into()),
        (false, Some(_)) => (Tone::Found, "Provenance record beside the file".into()),
        (false, None) => (Tone::Plain, "MP4 tags: none of retake's".into()),
    });
    if let Some(problem) = &r.metadata.provenance_problem {
        lines.push((Tone::Warning, format!("Provenance record: {problem}")));
    }
    lines
}

impl VerifyDialog {
    /// Start verifying the named file (a job; `repaint` wakes the window on progress).
    pub fn start(&mut self, repaint: egui::Context) {
        let path = PathBuf::from(self.path.trim());
        self.finding = None;
        self.job = Some(crate::engine::job::spawn(
            move |jc| verify(&path, jc).map_err(|e| e.to_string()),
            move || repaint.request_repaint(),
        ));
    }

    pub fn is_running(&self) -> bool {
        self.job.is_some()
    }

    /// Collect a finished job into `finding`; true when one finished.
    pub fn poll(&mut self) -> bool {
        if !self.job.as_ref().is_some_and(JobHandle::is_finished) {
            return false;
        }
        let path = PathBuf::from(self.path.trim());
        let lines = match self.job.take().and_then(JobHandle::join) {
            Some(Ok(report)) => finding_lines(&report),
            Some(Err(e)) => vec![(Tone::Warning, format!("verify failed: {e}"))],
            None => vec![(Tone::Warning, "verify stopped unexpectedly".into())],
        };
        self.finding = Some((path, lines));
        true
    }

    pub fn ui(&mut self, ctx: &egui::Context) {
        self.poll();
        if !self.open {
            return;
        }
        let mut open = self.open;
        let mut start = false;
        egui::Window::new("Verify a video")
            .open(&mut open)
            .collapsible(false)
            .show(ctx, |ui| {
                ui.label("Was it made with retake, and which parts are synthesized? The pixels (invisible mark), the signed C2PA manifest and the tags are each checked.");
                ui.horizontal(|ui| {
                    ui.label("Video");
                    let field = ui.add(
                        egui::TextEdit::singleline(&mut self.path)
                            .hint_text("/path/to/video.mp4")
                            .desired_width(320.0),
                    );
                    let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                    let can = !self.path.trim().is_empty() && self.job.is_none();
                    if (ui.add_enabled(can, egui::Button::new("Verify")).clicked() || enter) && can {
                        start = true;
                    }
                });
                if let Some(job) = &self.job {
                    let p = job.progress();
                    ui.horizontal(|ui| {
                        ui.add(egui::ProgressBar::new(p.fraction).text(p.stage));
                        if ui.button("Cancel").clicked() {
                            job.cancel();
                        }
                    });
                }
                if let Some((file, lines)) = &self.finding {
                    ui.separator();
                    ui.strong(file.display().to_string());
                    for (tone, line) in lines {
                        let text = egui::RichText::new(line);
                        ui.label(match tone {
                            Tone::Found => text.strong(),
                            Tone::Plain => text,
                            Tone::Warning => text.color(ui.visuals().warn_fg_color),
                        });
                    }
                }
            });
        self.open = open;
        if start {
            self.start(ctx.clone());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::export::verify::Metadata;
    use crate::engine::signing::C2paReport;

    fn report() -> VerifyReport {
        VerifyReport {
            file: "x.mp4".into(),
            watermarked: true,
            synthetic_ranges: vec![[1.0, 2.5]],
            payload: None,
            ranges: Vec::new(),
            max_score: 20.0,
            threshold: 7.5,
            frames_checked: 100,
            c2pa: C2paReport {
                present: true,
                valid: true,
                trusted: true,
                issuer: Some("retake".into()),
                finding: "signed by retake 1234, issued by retake".into(),
                synthetic_ranges: vec![[1.0, 2.5]],
                ..C2paReport::default()
            },
            metadata: Metadata {
                synthetic_tag: true,
                tags: Vec::new(),
                provenance: None,
                provenance_problem: None,
            },
        }
    }

    #[test]
    fn the_finding_names_each_kind_of_evidence() {
        let lines = finding_lines(&report());
        assert_eq!(lines.len(), 3);
        assert!(lines[0].1.contains("1.00–2.50 s") && lines[0].0 == Tone::Found);
        assert!(lines[1].1.contains("signed by retake") && lines[1].1.contains("declares"));
        let mut r = report();
        r.c2pa.valid = false;
        r.c2pa.finding = "tampered: assertion.bmffHash.mismatch".into();
        r.watermarked = false;
        let lines = finding_lines(&r);
        assert_eq!(lines[1].0, Tone::Warning);
        assert!(lines[1].1.contains("tampered"));
        assert!(lines[0].1.starts_with("Invisible mark: none"));
    }
}
