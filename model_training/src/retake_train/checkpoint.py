"""Training checkpoints: networks, optimisers, step, elapsed time, config, training-set info."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from .config import RunConfig
from .io_util import atomic_write

CHECKPOINT_FORMAT = "retake-train-checkpoint"
CHECKPOINT_VERSION = 1


class CheckpointError(Exception):
    """A checkpoint that cannot be read or does not fit the run."""


@dataclass
class Checkpoint:
    """Everything needed to resume a run or export its generator."""

    config: RunConfig
    step: int
    elapsed_s: float
    training_set: dict[str, Any]
    generator: dict[str, Any]
    d_s: dict[str, Any] | None = None
    d_t: dict[str, Any] | None = None
    opt_g: dict[str, Any] | None = None
    opt_d: dict[str, Any] | None = None


def save_checkpoint(path: Path, ckpt: Checkpoint) -> None:
    """Serialise with torch.save into memory, then write the file atomically."""
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "config": ckpt.config.to_dict(),
        "step": ckpt.step,
        "elapsed_s": ckpt.elapsed_s,
        "training_set": ckpt.training_set,
        "generator": ckpt.generator,
        "d_s": ckpt.d_s,
        "d_t": ckpt.d_t,
        "opt_g": ckpt.opt_g,
        "opt_d": ckpt.opt_d,
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write(path, lambda fh: fh.write(buf.getbuffer()))


def load_checkpoint(path: Path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`; CheckpointError names the file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(f"{path}: cannot read checkpoint ({e})") from e
    if not isinstance(raw, dict) or raw.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a retake training checkpoint")
    if raw.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {raw.get('version')!r}, expected {CHECKPOINT_VERSION}"
        )
    return Checkpoint(
        config=RunConfig.from_dict(raw["config"]),
        step=int(raw["step"]),
        elapsed_s=float(raw["elapsed_s"]),
        training_set=dict(raw["training_set"]),
        generator=raw["generator"],
        d_s=raw.get("d_s"),
        d_t=raw.get("d_t"),
        opt_g=raw.get("opt_g"),
        opt_d=raw.get("opt_d"),
    )
