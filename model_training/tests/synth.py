"""A small synthetic training set in the engine's manifest format (CONTRACT §1)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image


def write_training_set(
    root: Path, *, n: int = 12, crop: int = 32, held_out_from: int = 9,
    missing: tuple[int, ...] = (4,), version: int = 2,
) -> Path:
    """Frames 0..n-1 minus ``missing``: a face-coloured disc whose "mouth" (a red ellipse)
    opens and closes; the composite replaces the lower half with a flat grey rendering, the
    transfer image with the mouth of frame i+3 (a donor with the wrong opening)."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "frames").mkdir(exist_ok=True)
    yy, xx = np.mgrid[0:crop, 0:crop].astype(np.float32) / crop
    frames = []
    bg = np.stack([0.2 + 0.3 * xx, 0.3 + 0.2 * yy, 0.5 + 0 * xx], axis=-1)
    face = ((xx - 0.5) ** 2 + (yy - 0.5) ** 2) < 0.16
    img = np.where(face[..., None], np.array([0.85, 0.65, 0.5]), bg)

    def with_mouth(k: int) -> tuple[np.ndarray, np.ndarray]:
        opening = 0.04 + 0.06 * (0.5 + 0.5 * np.sin(k * 0.9))
        mouth_d = ((xx - 0.5) / 0.15) ** 2 + ((yy - 0.68) / opening) ** 2
        mouth = np.clip(1.5 - mouth_d, 0, 1)  # smooth 1 inside, 0 away
        return img * (1 - mouth[..., None]) + np.array([0.6, 0.1, 0.15]) * mouth[..., None], mouth

    for i in range(n):
        if i in missing:
            continue
        target, mouth = with_mouth(i)
        donor, _ = with_mouth(i + 3)
        lower = face & (yy > 0.55)
        mask = lower.astype(np.float32)
        composite = np.where(lower[..., None], np.array([0.55, 0.55, 0.55]) * (1 - mouth[..., None]),
                             target)
        transfer = np.where(lower[..., None], donor, target)
        names = {k: f"frames/{i:06d}_{k[0] if k != 'mouth' else 'm'}.png" for k in
                 ("composite", "transfer", "target", "mouth", "mask")}
        names["composite"] = f"frames/{i:06d}_r.png"
        names["target"] = f"frames/{i:06d}_f.png"
        names["mask"] = f"frames/{i:06d}_a.png"
        Image.fromarray((composite * 255).round().astype(np.uint8)).save(root / names["composite"])
        Image.fromarray((target * 255).round().astype(np.uint8)).save(root / names["target"])
        Image.fromarray((transfer * 255).round().astype(np.uint8)).save(root / names["transfer"])
        Image.fromarray((mouth * 255).round().astype(np.uint8), "L").save(root / names["mouth"])
        Image.fromarray((mask * 255).astype(np.uint8), "L").save(root / names["mask"])
        frames.append({"index": i, "split": "held_out" if i >= held_out_from else "train",
                       **names, "donor": (i + 30) % n,
                       "crop": {"x0": 10.0, "y0": 20.0, "size": 4.0 * crop}})
    manifest = {
        "format": "retake-training-set", "version": version, "source": "/abs/synthetic.mp4",
        "source_sha256": "ab" * 32, "fps": 30.0, "frame_size": [360, 640], "crop_size": crop,
        "history": 2, "held_out_from": held_out_from, "donor_min_gap": 30, "frames": frames,
    }
    (root / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return root
