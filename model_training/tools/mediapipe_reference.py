#!/usr/bin/env python3
"""Reference landmarks from MediaPipe 0.10.21's own FaceMesh, for checking engine::face.

Runs the legacy solution ``mp.solutions.face_mesh.FaceMesh`` with ``refine_landmarks=False``
(the 468-point mesh, the graph ``face_landmark_front_cpu``), ``max_num_faces=1`` and the
default confidences (0.5 / 0.5). ``--mode video`` (default) is ``static_image_mode=False``:
the detector runs only when no face was tracked on the previous frame, and each frame's ROI
comes from the previous frame's landmarks -- the mode ``TrackMode::Video`` reproduces.
``--mode static`` detects on every frame.

Frames come either from a raw file of packed RGB24 frames (``--raw``, what the Rust test
writes so both sides see identical pixels) or from a video decoded by OpenCV (``--video``).

Writes JSON: ``{"mediapipe": version, "mode", "width", "height", "fps_processed",
"fps_with_decode", "peak_rss_mb", "frames": [{"index", "face", "landmarks": [[x, y, z] * 468]}]}`` with x, y in pixels of the
frame and z on the x scale (MediaPipe's normalized z times the frame width), like
``retake track --json``. ``fps_processed`` counts FaceMesh.process calls only; ``fps_with_decode`` also the reading
(and, with ``--video``, OpenCV's decoding and RGB conversion).

Needs the venv made by installer/face_models.sh (mediapipe==0.10.21, numpy<2).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def peak_rss_mb() -> float:
    """VmHWM of this process (ru_maxrss would include the parent's peak, inherited at fork)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return 0.0


def raw_frames(path: Path, width: int, height: int, count: int | None):
    import numpy as np

    size = width * height * 3
    with path.open("rb") as f:
        index = 0
        while count is None or index < count:
            buf = f.read(size)
            if len(buf) < size:
                if buf:
                    sys.exit(f"{path}: truncated frame {index} ({len(buf)} of {size} bytes)")
                return
            yield index, np.frombuffer(buf, dtype=np.uint8).reshape(height, width, 3)
            index += 1


def video_frames(path: Path, count: int | None):
    import cv2

    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        sys.exit(f"{path}: OpenCV cannot open this video")
    index = 0
    while count is None or index < count:
        ok, bgr = cap.read()
        if not ok:
            break
        yield index, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        index += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--raw", type=Path, help="file of packed RGB24 frames")
    src.add_argument("--video", type=Path, help="video file, decoded with OpenCV")
    ap.add_argument("--width", type=int, help="frame width (with --raw)")
    ap.add_argument("--height", type=int, help="frame height (with --raw)")
    ap.add_argument("--count", type=int, default=None, help="at most this many frames")
    ap.add_argument("--mode", choices=["video", "static"], default="video")
    ap.add_argument("--out", type=Path, required=True, help="JSON output")
    ap.add_argument("--no-landmarks", action="store_true", help="timing only: omit landmarks")
    args = ap.parse_args()
    if args.raw and not (args.width and args.height):
        ap.error("--raw needs --width and --height")

    import mediapipe as mp

    frames = (
        raw_frames(args.raw, args.width, args.height, args.count)
        if args.raw
        else video_frames(args.video, args.count)
    )
    out_frames = []
    width = height = 0
    busy = 0.0
    wall_start = time.perf_counter()
    with mp.solutions.face_mesh.FaceMesh(
        static_image_mode=args.mode == "static",
        max_num_faces=1,
        refine_landmarks=False,
        min_detection_confidence=0.5,
        min_tracking_confidence=0.5,
    ) as mesh:
        for index, rgb in frames:
            height, width = rgb.shape[:2]
            t0 = time.perf_counter()
            result = mesh.process(rgb)
            busy += time.perf_counter() - t0
            faces = result.multi_face_landmarks or []
            entry = {"index": index, "face": bool(faces), "landmarks": []}
            if faces and not args.no_landmarks:
                entry["landmarks"] = [
                    [p.x * width, p.y * height, p.z * width] for p in faces[0].landmark
                ]
            out_frames.append(entry)
    wall = time.perf_counter() - wall_start
    report = {
        "mediapipe": mp.__version__,
        "mode": args.mode,
        "width": width,
        "height": height,
        "fps_processed": len(out_frames) / busy if busy > 0 else 0.0,
        "fps_with_decode": len(out_frames) / wall if wall > 0 else 0.0,
        "peak_rss_mb": peak_rss_mb(),
        "frames": out_frames,
    }
    args.out.write_text(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
