//! Frame-accurate random access: `frame_at(i)` returns exactly the i-th frame of a full
//! sequential decode, in any order, on every codec of the real clips.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use retake::engine::media::VideoReader;

fn check(name: &str) {
    let Some(path) = common::clip(name) else {
        return;
    };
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
