//! Reading a file again does not keep what the last read read: clip-f opened (which indexes
//! every packet) and its audio decoded 30 times leaves the process's resident memory where
//! one pass left it. Before `media::read_packet`, every reader that reused a packet leaked
//! each packet's data (≈ the file's size per pass: 110 MB here). Its own test binary, so the
//! memory is this work's alone.
#![allow(clippy::unwrap_used)]

mod common;

use retake::engine::media::{AudioReader, VideoReader};

fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap();
    kb / 1024.0
}

fn one_pass(path: &std::path::Path) {
    let mut video = VideoReader::open(path).unwrap();
    // A few frames (the reader skips the audio packets between them).
    for _ in 0..30 {
        video.next_frame().unwrap().unwrap();
    }
    let audio = AudioReader::open(path, Some(16_000), Some(1))
        .unwrap()
        .unwrap();
    assert!(audio.read_all().unwrap().frames() > 16_000 * 70);
}

#[test]
fn reading_a_file_again_keeps_nothing_of_the_last_read() {
    let Some(path) = common::clip("clip-f.mp4") else {
        return;
    };
    let size_mb = std::fs::metadata(&path).unwrap().len() as f64 / 1e6;
    // Two passes first, so the allocator's and FFmpeg's own one-off buffers are in place.
    one_pass(&path);
    one_pass(&path);
    let before = rss_mb();
    for _ in 0..30 {
        one_pass(&path);
    }
    let grown = rss_mb() - before;
    eprintln!("30 reads of clip-f ({size_mb:.1} MB): resident memory grew {grown:.1} MB");
    assert!(
        grown < 10.0 * size_mb,
        "grew {grown:.1} MB over 30 reads of a {size_mb:.1} MB file: packets are kept"
    );
}
