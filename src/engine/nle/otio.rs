//! OpenTimelineIO JSON (`.otio`, the schemas of OpenTimelineIO 0.15–0.18): one video and one
//! audio track of the same clips (linked by position), each clip an `ExternalReference` to its
//! media with its available range. OTIO rates are floating point; the exact rational rate is in
//! each clip's `metadata.retake.rate` (e.g. "30000/1001").

use serde_json::{json, Value};

use super::doc::{Doc, Placed};

fn time(value: u64, rate: f64) -> Value {
    json!({"OTIO_SCHEMA": "RationalTime.1", "rate": rate, "value": value as f64})
}

fn range(start: u64, len: u64, rate: f64) -> Value {
    json!({
        "OTIO_SCHEMA": "TimeRange.1",
        "start_time": time(start, rate),
        "duration": time(len, rate),
    })
}

fn clip(doc: &Doc<'_>, p: &Placed<'_>, rate: f64) -> Value {
    json!({
        "OTIO_SCHEMA": "Clip.2",
        "name": p.media.name,
        "metadata": {"retake": {
            "synthesized": p.synthesized,
            "rate": format!("{}/{}", doc.fps.num, doc.fps.den),
            "output_frame": p.out,
        }},
        "source_range": range(p.start, p.len, rate),
        "effects": [],
        "markers": [],
        "enabled": true,
        "media_references": {"DEFAULT_MEDIA": {
            "OTIO_SCHEMA": "ExternalReference.1",
            "name": p.media.name,
            "metadata": {},
            "target_url": p.media.url,
            "available_range": range(0, p.media.frames, rate),
        }},
        "active_media_reference_key": "DEFAULT_MEDIA",
    })
}

fn track(doc: &Doc<'_>, placed: &[Placed<'_>], kind: &str, name: &str, rate: f64) -> Value {
    json!({
        "OTIO_SCHEMA": "Track.1",
        "name": name,
        "kind": kind,
        "metadata": {},
        "source_range": null,
        "effects": [],
        "markers": [],
        "enabled": true,
        "children": placed.iter().map(|p| clip(doc, p, rate)).collect::<Vec<_>>(),
    })
}

/// The timeline as OTIO JSON.
pub fn write(doc: &Doc<'_>) -> Result<String, String> {
    let rate = doc.fps.num as f64 / doc.fps.den.max(1) as f64;
    let placed = doc.placed()?;
    let mut tracks = vec![track(doc, &placed, "Video", "V1", rate)];
    if doc.source.audio.is_some() {
        tracks.push(track(doc, &placed, "Audio", "A1", rate));
    }
    let timeline = json!({
        "OTIO_SCHEMA": "Timeline.1",
        "name": doc.name,
        "metadata": {"retake": {
            "rate": format!("{}/{}", doc.fps.num, doc.fps.den),
            "width": doc.width,
            "height": doc.height,
        }},
        "global_start_time": null,
        "tracks": {
            "OTIO_SCHEMA": "Stack.1",
            "name": "tracks",
            "metadata": {},
            "source_range": null,
            "effects": [],
            "markers": [],
            "enabled": true,
            "children": tracks,
        },
    });
    serde_json::to_string_pretty(&timeline).map_err(|e| e.to_string())
}
