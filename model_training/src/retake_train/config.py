"""Typed training configuration, the presets and the config hash.

A run is described by a :class:`RunConfig` (preset name, the crop size actually trained at, a
:class:`ModelConfig` and a :class:`TrainConfig`). ``config_hash`` is the SHA-256 of its canonical
JSON (sorted keys, no whitespace), written into the model sidecar (CONTRACT §2).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

HISTORY = 2
"""L in the paper: the generator sees L previous composites and outputs (CONTRACT: history 2)."""

UNROLL = HISTORY + 1
"""Number of recurrent steps unrolled per training window (L + 1 = 3, Eq. 6)."""


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of the generator and the two discriminators.

    The generator is a U-Net with ``depth`` stride-2 downsamplings; the crop size must be
    divisible by ``2 ** depth``. Channels double per level from ``base_channels`` up to
    ``max_channels``.
    """

    base_channels: int = 16
    depth: int = 4
    max_channels: int = 128
    blocks_per_level: int = 1
    """Extra 3x3 conv blocks after each downsampling and after each skip merge."""
    norm: str = "instance"
    """Generator normalisation: "instance", "batch" or "none"."""
    residual: bool = True
    """Output = tanh(head + atanh(x_t)) (identity on the transfer image at initialisation) instead of tanh(head)."""
    d_base_channels: int = 32
    d_layers: int = 3
    """Stride-2 layers of each PatchGAN discriminator (3 = pix2pix's 70x70 patches)."""
    d_max_channels: int = 256
    d_norm: str = "instance"


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation, loss weights, schedule and logging of one training run."""

    lr_g: float = 2e-4
    lr_d: float = 2e-4
    betas: tuple[float, float] = (0.5, 0.999)
    batch_size: int = 4
    """Windows per batch (per process under torchrun)."""
    lambda_s: float = 0.01
    """Weight of the spatial adversarial loss L_s (Eq. 5); the L1 term has weight 1."""
    lambda_t: float = 0.01
    """Weight of the temporal adversarial loss L_t (Eq. 5)."""
    gan_mode: str = "bce"
    # Learning rates stay constant for the first half of the budget, then fall linearly to
    # this fraction of their start (pix2pix's schedule; "none" keeps them constant).
    lr_decay: str = "linear-half"
    lr_final_fraction: float = 0.05
    """"bce" (the paper's log-loss, as BCE-with-logits, non-saturating for G) or "lsgan"."""
    unroll: int = UNROLL
    detach_history: bool = False
    """Detach the fed-back outputs o (False: gradients flow through the 3-step unroll)."""
    augment_shift: int = 0
    """Max random translation in pixels, identical for composite, target and mouth of a window."""
    log_every: int = 10
    checkpoint_every: int = 500
    validate_every: int = 250
    seed: int = 0
    minutes: float | None = 15.0
    """Total wall-clock training budget (summed over resumes); None: no time limit."""
    steps: int | None = None
    """Total number of iterations (summed over resumes); None: no step limit."""


@dataclass(frozen=True)
class Preset:
    """A named model + training configuration with its recommended crop size."""

    name: str
    crop_size: int
    model: ModelConfig
    train: TrainConfig
    description: str


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines one training run; hashed into the sidecar's ``config_hash``."""

    preset: str
    crop_size: int
    history: int
    model: ModelConfig
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of the whole config."""
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> RunConfig:
        """Inverse of :meth:`to_dict` (as stored in a checkpoint)."""
        train = dict(d["train"])
        train["betas"] = tuple(train["betas"])
        return RunConfig(
            preset=d["preset"],
            crop_size=int(d["crop_size"]),
            history=int(d["history"]),
            model=ModelConfig(**d["model"]),
            train=TrainConfig(**train),
        )


PRESETS: dict[str, Preset] = {
    "tiny": Preset(
        name="tiny",
        crop_size=32,
        model=ModelConfig(
            base_channels=4, depth=2, max_channels=8, blocks_per_level=0,
            d_base_channels=4, d_layers=2, d_max_channels=8,
        ),
        train=TrainConfig(batch_size=2, log_every=1, checkpoint_every=1000,
                          validate_every=1, minutes=None, steps=2),
        description="smoke tests only: ~4.6 k generator parameters, any crop divisible by 4",
    ),
    "cpu-small": Preset(
        name="cpu-small",
        crop_size=128,
        model=ModelConfig(
            base_channels=16, depth=4, max_channels=128, blocks_per_level=1,
            d_base_channels=16, d_layers=3, d_max_channels=128,
        ),
        train=TrainConfig(lr_g=5e-4, batch_size=4, log_every=10, checkpoint_every=250,
                          validate_every=250, minutes=15.0, steps=None),
        description="2 CPU cores, ~15 min at crop 128 (0.55 s/step idle); ~6 ms/frame in ONNX Runtime on 2 threads",
    ),
    "gpu-full": Preset(
        name="gpu-full",
        crop_size=256,
        model=ModelConfig(
            base_channels=64, depth=6, max_channels=512, blocks_per_level=3,
            d_base_channels=64, d_layers=3, d_max_channels=512,
        ),
        train=TrainConfig(batch_size=8, augment_shift=8, log_every=50, checkpoint_every=2000,
                          validate_every=1000, minutes=None, steps=100_000),
        description="paper scale (78 M generator parameters; the paper: 75 M), crop 256, one or more GPUs",
    ),
}


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: the form that is hashed."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def config_hash(cfg: RunConfig) -> str:
    """SHA-256 hex of the canonical JSON of the full run config."""
    return hashlib.sha256(canonical_json(cfg.to_dict()).encode("utf-8")).hexdigest()


def check_crop(crop_size: int, model: ModelConfig, where: str) -> None:
    """Raise ValueError unless ``crop_size`` is positive and divisible by ``2 ** depth``."""
    factor = 2 ** model.depth
    if crop_size <= 0 or crop_size % factor != 0:
        raise ValueError(
            f"crop_size {crop_size} in {where} is not divisible by 2^depth = {factor} "
            f"(the generator downsamples {model.depth} times); export the training set with "
            f"--crop a multiple of {factor}"
        )


def presets_json() -> list[dict[str, Any]]:
    """The presets as JSON-able dicts (for ``python -m retake_train presets --json``)."""
    return [dataclasses.asdict(p) for p in PRESETS.values()]
