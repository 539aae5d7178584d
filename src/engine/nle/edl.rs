//! CMX3600 EDL (Premiere, Avid, Resolve): one event per clip on the video track and both
//! audio tracks (`AA/V`), timecodes non-drop-frame at the nominal rate (30 for 30000/1001),
//! each event naming its media (`* FROM CLIP NAME:`, `* FROM CLIP:`). An EDL has no rate of
//! its own: the reader gives it (the adapter's `rate=`).

use super::doc::Doc;
use crate::timeline::Rational;

/// `frames` as HH:MM:SS:FF at `nominal` frames per second.
pub fn timecode(frames: u64, nominal: u64) -> String {
    let n = nominal.max(1);
    let (ff, s) = (frames % n, frames / n);
    format!(
        "{:02}:{:02}:{:02}:{:02}",
        s / 3600,
        (s / 60) % 60,
        s % 60,
        ff
    )
}

/// The nominal timecode rate of `fps` (30 for 29.97).
pub fn nominal(fps: Rational) -> u64 {
    ((fps.num as f64 / fps.den.max(1) as f64).round() as u64).max(1)
}

/// The timeline as a CMX3600 EDL.
pub fn write(doc: &Doc<'_>) -> Result<String, String> {
    let n = nominal(doc.fps);
    let placed = doc.placed()?;
    let mut x = format!(
        "TITLE: {}\nFCM: NON-DROP FRAME\n\n",
        doc.name.replace('\n', " ")
    );
    let channels = if doc.source.audio.is_some() {
        "AA/V"
    } else {
        "V"
    };
    for (i, p) in placed.iter().enumerate() {
        let rec = p.out as u64;
        x.push_str(&format!(
            "{:03}  AX       {:<5} C        {} {} {} {}\n* FROM CLIP NAME: {}\n* FROM CLIP: {}\n\n",
            i + 1,
            channels,
            timecode(p.start, n),
            timecode(p.start + p.len, n),
            timecode(rec, n),
            timecode(rec + p.len, n),
            p.media.name,
            p.media.url,
        ));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timecodes_count_frames_at_the_nominal_rate() {
        assert_eq!(timecode(0, 25), "00:00:00:00");
        assert_eq!(timecode(25 * 3661 + 7, 25), "01:01:01:07");
        let ntsc = Rational {
            num: 30000,
            den: 1001,
        };
        assert_eq!(nominal(ntsc), 30);
        assert_eq!(timecode(1799, nominal(ntsc)), "00:00:59:29");
    }
}
