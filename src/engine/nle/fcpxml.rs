//! FCPXML 1.8 (Final Cut Pro; what DaVinci Resolve and OpenTimelineIO's `fcpx_xml` adapter
//! read): one format with the exact frame duration (`1001/30000s`), one asset per media file,
//! and the clips as `asset-clip`s on the sequence's spine (each carries its audio, linked).
//! Every time is an exact multiple of the frame duration, written as a reduced fraction.

use super::doc::{xml_escape, Doc, Media};
use crate::timeline::Rational;

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a.max(1)
    } else {
        gcd(b, a % b)
    }
}

/// `frames` at `fps` as FCPXML time: "0s", "4s" or "1001/30000s".
pub fn time(frames: u64, fps: Rational) -> String {
    let (num, den) = (frames * fps.den as u64, fps.num.max(1) as u64);
    let g = gcd(num, den);
    match (num / g, den / g) {
        (0, _) => "0s".into(),
        (n, 1) => format!("{n}s"),
        (n, d) => format!("{n}/{d}s"),
    }
}

fn asset(id: usize, m: &Media, fps: Rational) -> String {
    let audio = match m.audio {
        Some((rate, channels)) => format!(
            r#" hasAudio="1" audioSources="1" audioChannels="{channels}" audioRate="{rate}""#
        ),
        None => String::new(),
    };
    format!(
        r#"    <asset id="r{id}" name="{}" uid="{}" src="{}" start="0s" duration="{}" hasVideo="1" format="r1"{audio}/>"#,
        xml_escape(&m.name),
        xml_escape(&m.url),
        xml_escape(&m.url),
        time(m.frames, fps),
    )
}

/// The timeline as FCPXML 1.8.
pub fn write(doc: &Doc<'_>) -> Result<String, String> {
    let fps = doc.fps;
    let placed = doc.placed()?;
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!DOCTYPE fcpxml>\n");
    x.push_str("<fcpxml version=\"1.8\">\n  <resources>\n");
    x.push_str(&format!(
        "    <format id=\"r1\" frameDuration=\"{}\" width=\"{}\" height=\"{}\"/>\n",
        time(1, fps),
        doc.width,
        doc.height
    ));
    let media = std::iter::once(&doc.source).chain(&doc.regions);
    for (i, m) in media.enumerate() {
        x.push_str(&asset(i + 2, m, fps));
        x.push('\n');
    }
    x.push_str("  </resources>\n  <library>\n");
    x.push_str(&format!(
        "    <event name=\"retake\">\n      <project name=\"{}\">\n",
        xml_escape(&doc.name)
    ));
    let layout = match doc.source.audio {
        Some((_, 1)) => r#" audioLayout="mono" audioRate="48k""#,
        Some(_) => r#" audioLayout="stereo" audioRate="48k""#,
        None => "",
    };
    x.push_str(&format!(
        "        <sequence format=\"r1\" duration=\"{}\" tcStart=\"0s\" tcFormat=\"NDF\"{layout}>\n          <spine>\n",
        time(doc.frames(), fps)
    ));
    for p in &placed {
        x.push_str(&format!(
            "            <asset-clip name=\"{}\" ref=\"r{}\" offset=\"{}\" start=\"{}\" duration=\"{}\" format=\"r1\" tcFormat=\"NDF\"/>\n",
            xml_escape(&p.media.name),
            p.media_index + 2,
            time(p.out as u64, fps),
            time(p.start, fps),
            time(p.len, fps),
        ));
    }
    x.push_str("          </spine>\n        </sequence>\n      </project>\n    </event>\n  </library>\n</fcpxml>\n");
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_exact_reduced_fractions() {
        let ntsc = Rational {
            num: 30000,
            den: 1001,
        };
        assert_eq!(time(0, ntsc), "0s");
        assert_eq!(time(1, ntsc), "1001/30000s");
        assert_eq!(time(30, ntsc), "1001/1000s");
        let pal = Rational { num: 25, den: 1 };
        assert_eq!(time(50, pal), "2s");
        assert_eq!(time(1, pal), "1/25s");
    }
}
