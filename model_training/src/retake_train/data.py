"""The training set exported by the engine (CONTRACT §1): manifest, windows, tensors.

All frames are decoded once and kept in memory as uint8 (clip-a: ~600 frames at 128² is
~100 MB). A *window* is ``history + 1`` consecutive source indices that are all present; train
windows use only ``"train"`` frames, validation windows only ``"held_out"`` frames.
"""

from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image
from torch import Tensor

MANIFEST_FORMAT = "retake-training-set"
MANIFEST_VERSION = 2
SPLITS = ("train", "held_out")


class TrainingSetError(Exception):
    """A training set that cannot be used; the message names the file and what was expected."""


@dataclass(frozen=True)
class FrameEntry:
    """One frame of the manifest."""

    index: int
    split: str
    composite: Path
    transfer: Path
    target: Path
    mouth: Path
    mask: Path


@dataclass(frozen=True)
class Manifest:
    """The parsed, validated ``manifest.json``."""

    path: Path
    source: str
    source_sha256: str
    fps: float
    crop_size: int
    history: int
    held_out_from: int
    frames: list[FrameEntry]

    def training_set_info(self) -> dict[str, Any]:
        """The ``training_set`` block of the model sidecar (CONTRACT §2)."""
        return {
            "source_sha256": self.source_sha256,
            "crop_size": self.crop_size,
            "manifest_version": MANIFEST_VERSION,
            "frames_trained": sum(1 for f in self.frames if f.split == "train"),
            "held_out_from": self.held_out_from,
        }


def _field(obj: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in obj:
        raise TrainingSetError(f"{where}: missing field {key!r}")
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise TrainingSetError(f"{where}: field {key!r} has the wrong type ({value!r})")
    return value


def load_manifest(directory: Path | str) -> Manifest:
    """Read and validate ``DIR/manifest.json``; raise TrainingSetError naming the file."""
    path = Path(directory) / "manifest.json"
    if not path.is_file():
        raise TrainingSetError(f"{path}: no training-set manifest (run `retake export-training-set`)")
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise TrainingSetError(f"{path}: not valid JSON ({e})") from e
    if not isinstance(raw, dict):
        raise TrainingSetError(f"{path}: expected a JSON object")
    fmt = raw.get("format")
    if fmt != MANIFEST_FORMAT:
        raise TrainingSetError(f"{path}: format is {fmt!r}, expected {MANIFEST_FORMAT!r}")
    version = raw.get("version")
    if version != MANIFEST_VERSION:
        raise TrainingSetError(
            f"{path}: manifest version {version!r} is not supported (expected {MANIFEST_VERSION})"
        )
    where = str(path)
    crop = _field(raw, "crop_size", int, where)
    history = _field(raw, "history", int, where)
    if crop <= 0:
        raise TrainingSetError(f"{path}: crop_size must be positive, got {crop}")
    if history < 0:
        raise TrainingSetError(f"{path}: history must be >= 0, got {history}")
    held_out_from = _field(raw, "held_out_from", int, where)
    frames_raw = _field(raw, "frames", list, where)
    root = path.parent
    frames: list[FrameEntry] = []
    seen: set[int] = set()
    for k, fr in enumerate(frames_raw):
        fw = f"{path}: frames[{k}]"
        if not isinstance(fr, dict):
            raise TrainingSetError(f"{fw}: expected an object")
        index = _field(fr, "index", int, fw)
        split = _field(fr, "split", str, fw)
        if split not in SPLITS:
            raise TrainingSetError(f"{fw}: split {split!r} is not one of {SPLITS}")
        if (split == "held_out") != (index >= held_out_from):
            raise TrainingSetError(
                f"{fw}: frame {index} has split {split!r} but held_out_from is {held_out_from}"
            )
        if index in seen:
            raise TrainingSetError(f"{fw}: frame index {index} appears twice")
        seen.add(index)
        files = {key: root / _field(fr, key, str, fw) for key in ("composite", "transfer", "target", "mouth", "mask")}
        frames.append(FrameEntry(index=index, split=split, **files))
    frames.sort(key=lambda f: f.index)
    return Manifest(
        path=path,
        source=str(raw.get("source", "")),
        source_sha256=_field(raw, "source_sha256", str, where),
        fps=float(_field(raw, "fps", (int, float), where)),
        crop_size=crop,
        history=history,
        held_out_from=held_out_from,
        frames=frames,
    )


def build_windows(frames: list[FrameEntry], length: int, split: str) -> list[list[int]]:
    """Positions (into ``frames``, sorted by index) of every run of ``length`` consecutive
    source indices that are all present and all in ``split``."""
    windows: list[list[int]] = []
    for start in range(len(frames) - length + 1):
        run = frames[start : start + length]
        consecutive = all(run[k + 1].index == run[k].index + 1 for k in range(length - 1))
        if consecutive and all(f.split == split for f in run):
            windows.append(list(range(start, start + length)))
    return windows


def _load_png(path: Path, mode: str, crop: int, manifest: Path) -> np.ndarray:
    try:
        with Image.open(path) as im:
            if im.size != (crop, crop):
                raise TrainingSetError(
                    f"{manifest}: {path.name} is {im.size[0]}x{im.size[1]}, expected {crop}x{crop}"
                )
            arr = np.array(im.convert(mode), dtype=np.uint8)
    except (OSError, ValueError) as e:
        if isinstance(e, TrainingSetError):
            raise
        raise TrainingSetError(f"{manifest}: cannot read image {path} ({e})") from e
    return arr[:, :, None] if arr.ndim == 2 else arr


class FrameStore:
    """All frames of a manifest decoded to uint8 tensors: composite/transfer/target [N,3,C,C],
    mouth [N,1,C,C]."""

    def __init__(self, manifest: Manifest) -> None:
        c = manifest.crop_size
        n = len(manifest.frames)
        self.composite = torch.empty((n, 3, c, c), dtype=torch.uint8)
        self.transfer = torch.empty((n, 3, c, c), dtype=torch.uint8)
        self.target = torch.empty((n, 3, c, c), dtype=torch.uint8)
        self.mouth = torch.empty((n, 1, c, c), dtype=torch.uint8)
        for k, fr in enumerate(manifest.frames):
            for dst, p, mode in ((self.composite, fr.composite, "RGB"),
                                 (self.transfer, fr.transfer, "RGB"),
                                 (self.target, fr.target, "RGB"), (self.mouth, fr.mouth, "L")):
                dst[k] = torch.from_numpy(_load_png(p, mode, c, manifest.path)).permute(2, 0, 1)


class WindowDataset(torch.utils.data.Dataset):
    """Training / validation windows as uint8 tensors r, x, f [T,3,C,C] and m [T,1,C,C]."""

    def __init__(self, store: FrameStore, windows: list[list[int]], augment_shift: int = 0) -> None:
        self.store = store
        # Shape [N, T] even when there is no window (e.g. a training set without held-out frames).
        width = len(windows[0]) if windows else 0
        self.windows = torch.tensor(windows, dtype=torch.long).reshape(len(windows), width)
        self.augment_shift = augment_shift

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        idx = self.windows[i]
        s = self.store
        r, x, f, m = s.composite[idx], s.transfer[idx], s.target[idx], s.mouth[idx]
        if self.augment_shift > 0:
            r, x, f, m = random_shift((r, x, f, m), self.augment_shift)
        return r, x, f, m


def random_shift(tensors: tuple[Tensor, ...], max_shift: int) -> tuple[Tensor, ...]:
    """Translate every tensor [..., C, C] by the same random (dx, dy), replicating the border.

    Every image of a window gets the identical transform, so they stay aligned.
    """
    dx, dy = random.randint(-max_shift, max_shift), random.randint(-max_shift, max_shift)
    if dx == 0 and dy == 0:
        return tensors
    out = []
    for t in tensors:
        c = t.shape[-1]
        rows = (torch.arange(c) - dy).clamp(0, c - 1)
        cols = (torch.arange(c) - dx).clamp(0, c - 1)
        out.append(t[..., rows, :][..., :, cols])
    return tuple(out)


def to_unit(x: Tensor) -> Tensor:
    """uint8 [0,255] -> float [-1,1] (``x / 127.5 - 1``, CONTRACT §2)."""
    return x.float() / 127.5 - 1.0


def mouth_weight(m: Tensor) -> Tensor:
    """Loss weight ``1 + 9 * m / 255`` from the uint8 mouth mask (CONTRACT §1)."""
    return 1.0 + 9.0 * m.float() / 255.0


@dataclass
class TrainingData:
    """Manifest, decoded frames and the train / validation window datasets."""

    manifest: Manifest
    train: WindowDataset
    validation: WindowDataset


def load_training_data(directory: Path | str, unroll: int, augment_shift: int = 0,
                       manifest: Manifest | None = None) -> TrainingData:
    """Load a training set (decoding every image); raise TrainingSetError when it has no
    training window. ``manifest``: an already loaded manifest of ``directory``."""
    manifest = manifest if manifest is not None else load_manifest(directory)
    train_windows = build_windows(manifest.frames, unroll, "train")
    if not train_windows:
        raise TrainingSetError(
            f"{manifest.path}: no training window of {unroll} consecutive 'train' frames "
            f"({sum(f.split == 'train' for f in manifest.frames)} train frames)"
        )
    val_windows = build_windows(manifest.frames, unroll, "held_out")
    for w in train_windows:
        assert all(manifest.frames[p].split == "train" for p in w), "held-out frame in a train window"
    store = FrameStore(manifest)
    return TrainingData(
        manifest=manifest,
        train=WindowDataset(store, train_windows, augment_shift),
        validation=WindowDataset(store, val_windows, 0),
    )
