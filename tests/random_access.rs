//! Frame-accurate random access: `frame_at(i)` returns exactly the i-th frame of a full
//! sequential decode, in any order, on every codec of the real clips.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use retake::engine::media::VideoReader;

fn check(name: &str) {
    let Some(path) = common::clip(name) else {
        return;
    };
    check_path(name, &path);
}

fn check_path(name: &str, path: &std::path::Path) {
    let path = path.to_path_buf();
    let mut seq = VideoReader::open(&path).unwrap();
    let mut digests = Vec::new();
    while let Some((i, f)) = seq.next_frame().unwrap() {
        assert_eq!(i as usize, digests.len(), "{name}: sequential indices");
        digests.push(common::frame_digest(&f));
    }
    let n = digests.len() as u32;
    assert_eq!(
        n,
        seq.frame_count(),
        "{name}: decoded frames vs frame table"
    );
    // Forward, backward, repeated, first and last, and neighbours across GOPs.
    let order = [
        n / 2,
        0,
        n - 1,
        n / 3,
        n / 3 + 1,
        n / 3 + 2,
        7,
        n / 2,
        n - 2,
        1,
        2 * n / 3,
    ];
    let mut reader = VideoReader::open(&path).unwrap();
    for &i in &order {
        let f = reader.frame_at(i).unwrap();
        assert_eq!(
            common::frame_digest(&f),
            digests[i as usize],
            "{name}: frame {i}"
        );
    }
    let Err(err) = reader.frame_at(n) else {
        panic!("{name}: frame {n} should be out of range")
    };
    let err = err.to_string();
    assert!(err.contains("out of range"), "{err}");
}

#[test]
fn random_access_hevc_portrait() {
    check("clip-a.mp4");
}

#[test]
fn random_access_h264() {
    check("clip-b.mp4");
}

#[test]
fn random_access_mpeg4_part2() {
    check("clip-d.mp4");
}

#[test]
fn random_access_mpeg1_program_stream() {
    check("clip-e.mpg");
}

/// A stream-copied trim (`ffmpeg -ss 3.3 -c copy`, what lossless cutters and phone editors
/// make): its edit list starts mid-GOP and marks the pre-roll packets discard. Frame 0 is the
/// first shown frame, the count is ffprobe's decoded count, the first frame is ffmpeg's own
/// first decoded frame, and random access works across the hidden pre-roll.
#[test]
fn random_access_trimmed_mp4_with_edit_list() {
    let Some(src) = common::clip("clip-f.mp4") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let trimmed = dir.path().join("trimmed.mp4");
    let ok = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-ss", "3.3", "-i"])
        .arg(&src)
        .args(["-t", "8", "-c", "copy"])
        .arg(&trimmed)
        .status()
        .unwrap()
        .success();
    assert!(ok, "ffmpeg could not trim clip-f");
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v", "-count_frames"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,nb_frames",
            "-of",
            "csv=p=0",
        ])
        .arg(&trimmed)
        .output()
        .unwrap();
    let counts = String::from_utf8_lossy(&probe.stdout).trim().to_string();
    let (declared, decoded) = counts.split_once(',').unwrap();
    let (declared, decoded): (u32, u32) = (declared.parse().unwrap(), decoded.parse().unwrap());
    assert!(
        declared > decoded,
        "the trim should carry hidden pre-roll packets ({counts})"
    );
    let mut reader = VideoReader::open(&trimmed).unwrap();
    assert_eq!(
        reader.frame_count(),
        decoded,
        "frames = ffmpeg's decoded frames"
    );
    check_path("trimmed clip-f", &trimmed);

    // Frame 0 and the last frame, pixel for pixel against ffmpeg's decode (the Y plane).
    for index in [0, decoded - 1] {
        let ours = reader.frame_at(index).unwrap();
        let raw = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-i"])
            .arg(&trimmed)
            .args(["-vf", &format!("select=eq(n\\,{index})"), "-frames:v", "1"])
            .args(["-f", "rawvideo", "-pix_fmt", "yuv420p", "-"])
            .output()
            .unwrap()
            .stdout;
        let (w, h) = (ours.width() as usize, ours.height() as usize);
        assert!(raw.len() >= w * h, "ffmpeg's frame {index}");
        let stride = ours.stride(0);
        let luma = ours.data(0);
        for y in 0..h {
            assert_eq!(
                &luma[y * stride..y * stride + w],
                &raw[y * w..(y + 1) * w],
                "frame {index}, row {y} differs from ffmpeg's decode"
            );
        }
    }
}
