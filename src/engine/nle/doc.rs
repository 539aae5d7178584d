//! What every timeline format writes: the output's rate and size, the media it points at
//! (the source and one file per synthesized region) and the clips in output order.

use crate::timeline::nle_clips::NleClip;
use crate::timeline::Rational;

/// A media file a timeline references.
#[derive(Debug, Clone, PartialEq)]
pub struct Media {
    /// Clip name shown in the NLE (the file's stem).
    pub name: String,
    /// `file://` URL, or a relative reference for `--relative`.
    pub url: String,
    /// Length in frames.
    pub frames: u64,
    /// Sample rate and channels of its audio.
    pub audio: Option<(u32, u16)>,
}

/// One timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Doc<'a> {
    pub name: String,
    pub fps: Rational,
    pub width: u32,
    pub height: u32,
    pub source: Media,
    /// The media of synthesized segment `s` is `regions[s]`.
    pub regions: Vec<Media>,
    pub clips: &'a [NleClip],
}

/// A clip's media, where in it the clip starts, and its length (frames).
pub struct Placed<'a> {
    pub media: &'a Media,
    /// Index of the media among `[source, regions…]`.
    pub media_index: usize,
    pub out: usize,
    pub start: u64,
    pub len: u64,
    pub synthesized: bool,
}

impl Doc<'_> {
    pub fn frames(&self) -> u64 {
        self.clips.last().map_or(0, |c| c.out_range().end as u64)
    }

    /// The clips with their media resolved (a missing region is an internal error).
    pub fn placed(&self) -> Result<Vec<Placed<'_>>, String> {
        self.clips
            .iter()
            .map(|c| match *c {
                NleClip::Source { out, source, len } => Ok(Placed {
                    media: &self.source,
                    media_index: 0,
                    out,
                    start: u64::from(source),
                    len: len as u64,
                    synthesized: false,
                }),
                NleClip::Synthesized { out, segment, len } => {
                    let media = self
                        .regions
                        .get(segment)
                        .ok_or_else(|| format!("no media for synthesized segment {segment}"))?;
                    Ok(Placed {
                        media,
                        media_index: segment + 1,
                        out,
                        start: 0,
                        len: len as u64,
                        synthesized: true,
                    })
                }
            })
            .collect()
    }
}

/// `s` escaped for XML text and attributes.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// A `file://` URL of an absolute path (bytes outside the unreserved set percent-encoded).
pub fn file_url(path: &std::path::Path) -> String {
    format!("file://{}", percent_encode(&path.to_string_lossy()))
}

/// A relative reference (`../media/clip%20a.mp4`) to `path` from folder `from`, both
/// absolute.
pub fn relative_url(from: &std::path::Path, path: &std::path::Path) -> String {
    let a: Vec<_> = from.components().collect();
    let b: Vec<_> = path.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".into(); a.len() - common];
    parts.extend(
        b[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    percent_encode(&parts.join("/"))
}

fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn urls_are_encoded_and_relative_ones_climb() {
        assert_eq!(
            file_url(Path::new("/home/a b/clip#1.mp4")),
            "file:///home/a%20b/clip%231.mp4"
        );
        assert_eq!(
            relative_url(Path::new("/w/out"), Path::new("/w/media/c.mp4")),
            "../media/c.mp4"
        );
        assert_eq!(
            relative_url(Path::new("/w/out"), Path::new("/w/out/r 1.mp4")),
            "r%201.mp4"
        );
        assert_eq!(xml_escape("a<\"&'>"), "a&lt;&quot;&amp;&apos;&gt;");
    }
}
