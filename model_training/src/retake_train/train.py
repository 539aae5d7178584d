"""The training loop (Sec. 3.5.1): recurrent generator, spatial + temporal discriminators.

Each iteration runs the 3-step unroll once, updates D_s and D_t on that batch (outputs
detached), then updates G on the same batch against the just-updated discriminators. Under
``torchrun`` (WORLD_SIZE > 1) every network is wrapped in DistributedDataParallel, each rank
trains on its share of the global batch and only rank 0 logs, validates, checkpoints and
exports (:mod:`retake_train.distributed`).
"""

from __future__ import annotations

import dataclasses
import itertools
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn
from torch.nn.parallel import DistributedDataParallel as DDP
from torch.utils.data import DataLoader, RandomSampler

from .checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from .config import HISTORY, PRESETS, RunConfig, TrainConfig, check_crop
from .data import (
    TrainingData,
    TrainingSetError,
    load_manifest,
    load_training_data,
    mouth_weight,
    to_unit,
)
from .distributed import (
    DistInfo,
    RankShard,
    barrier,
    finish_distributed,
    init_distributed,
    mean_over_ranks,
    per_rank_batch,
    rank0_decides,
)
from .export import export_model
from .io_util import emit, log
from .losses import Unroll, discriminator_loss, generator_adversarial, reconstruction_loss
from .models import Generator, count_parameters, spatial_discriminator, temporal_discriminator

CHECKPOINT_NAME = "checkpoint.pt"


@dataclass(frozen=True)
class TrainRequest:
    """What the ``train`` command was asked to do."""

    data: Path
    out: Path
    preset: str | None = None
    """None: the checkpoint's preset with --resume, else cpu-small."""
    minutes: float | None = None
    steps: int | None = None
    resume: bool = False
    device: str = "auto"
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)
    """TrainConfig fields to override (batch_size, log_every, ...)."""


def _run_config(req: TrainRequest, crop_size: int, base: RunConfig | None) -> RunConfig:
    assert req.preset is not None
    if req.preset not in PRESETS:
        raise ValueError(f"unknown preset {req.preset!r} (expected one of {', '.join(PRESETS)})")
    preset = PRESETS[req.preset]
    train = base.train if base is not None else preset.train
    changes: dict[str, Any] = dict(req.overrides)
    if req.minutes is not None or req.steps is not None:
        changes["minutes"], changes["steps"] = req.minutes, req.steps
    train = dataclasses.replace(train, **changes)
    if train.minutes is None and train.steps is None:
        raise ValueError("give --minutes or --steps (the preset sets neither)")
    model = base.model if base is not None else preset.model
    return RunConfig(preset=req.preset, crop_size=crop_size, history=HISTORY, model=model, train=train)


def _set_requires_grad(modules: list[nn.Module], flag: bool) -> None:
    for m in modules:
        for p in m.parameters():
            p.requires_grad_(flag)


def _progress(tc: TrainConfig, step: int, elapsed: float) -> float:
    parts = []
    if tc.minutes is not None:
        parts.append(elapsed / max(tc.minutes * 60.0, 1e-9))
    if tc.steps is not None:
        parts.append(step / max(tc.steps, 1))
    return min(1.0, max(parts))


def lr_scale(tc: TrainConfig, progress: float) -> float:
    """Factor on the learning rates at ``progress`` in [0, 1] (see ``TrainConfig.lr_decay``)."""
    if tc.lr_decay == "none" or progress <= 0.5:
        return 1.0
    t = min(1.0, (progress - 0.5) / 0.5)
    return 1.0 - t * (1.0 - tc.lr_final_fraction)


def _to_device(batch: list[Tensor],
               device: torch.device) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    r, x, f, m = (t.to(device, non_blocking=True) for t in batch)
    return to_unit(r), to_unit(x), to_unit(f), mouth_weight(m)


@torch.no_grad()
def validate(generator: nn.Module | None, data: TrainingData, batch_size: int,
             device: torch.device) -> dict[str, float] | None:
    """L1 on the held-out windows at the last unrolled step (the one with full history, as at
    inference), in [-1,1] units: ``l1`` over all pixels, ``l1_mouth`` weighted by m/255.

    ``generator=None`` scores the transfer image x_t itself (the identity baseline the
    generator starts from)."""
    if len(data.validation) == 0:
        return None
    was_training = generator.training if generator is not None else False
    unroll = Unroll(generator.eval()) if generator is not None else None
    total = mouth_err = mouth_w = 0.0
    count = 0
    for batch in DataLoader(data.validation, batch_size=batch_size, shuffle=False):
        r, x, f, m = (t.to(device) for t in batch)
        r, x, f = to_unit(r), to_unit(x), to_unit(f)
        pred = unroll(r, x)[:, -1] if unroll is not None else x[:, -1]
        err = (pred - f[:, -1]).abs()
        mw = m[:, -1].float() / 255.0
        total += float(err.sum())
        count += err.numel()
        mouth_err += float((err * mw).sum())
        mouth_w += float(mw.sum()) * 3
    if generator is not None:
        generator.train(was_training)
    return {"l1": total / count, "l1_mouth": mouth_err / mouth_w if mouth_w > 0 else 0.0}


def train(req: TrainRequest) -> dict[str, Any]:
    """Run (or resume) one training run; returns the ``done`` event's fields."""
    dd, device = init_distributed(req.device)
    try:
        return _train(req, dd, device)
    finally:
        finish_distributed(dd)


def _train(req: TrainRequest, dd: DistInfo, device: torch.device) -> dict[str, Any]:
    out = Path(req.out)
    if req.preset is None and not req.resume:
        req = dataclasses.replace(req, preset="cpu-small")
    ckpt_path = out / CHECKPOINT_NAME
    resumed: Checkpoint | None = None
    if req.resume:
        if not ckpt_path.is_file():
            raise CheckpointError(f"{ckpt_path}: --resume given but there is no checkpoint")
        resumed = load_checkpoint(ckpt_path)
        if req.preset is None:
            req = dataclasses.replace(req, preset=resumed.config.preset)
        if resumed.config.preset != req.preset:
            raise CheckpointError(
                f"{ckpt_path}: checkpoint is preset {resumed.config.preset!r}, not {req.preset!r}"
            )
    if req.preset not in PRESETS:
        raise ValueError(f"unknown preset {req.preset!r} (expected one of {', '.join(PRESETS)})")
    preset_train = PRESETS[req.preset].train
    unroll_len = preset_train.unroll
    manifest = load_manifest(req.data)  # cheap checks before decoding every image
    if manifest.history != HISTORY:
        raise TrainingSetError(f"{manifest.path}: history is {manifest.history}, expected {HISTORY}")
    cfg = _run_config(req, manifest.crop_size, resumed.config if resumed else None)
    check_crop(manifest.crop_size, cfg.model, str(manifest.path))
    data = load_training_data(req.data, unroll_len, cfg.train.augment_shift, manifest)
    tc = cfg.train
    if resumed is not None:
        if resumed.config.crop_size != manifest.crop_size:
            raise CheckpointError(
                f"{ckpt_path}: trained at crop {resumed.config.crop_size}, "
                f"{manifest.path} has crop {manifest.crop_size}")
        if resumed.training_set.get("source_sha256") != manifest.source_sha256:
            raise CheckpointError(f"{ckpt_path}: trained on another source video than {manifest.path}")

    random.seed(tc.seed + dd.rank)
    torch.manual_seed(tc.seed + dd.rank)
    g = Generator(cfg.model).to(device)
    d_s = spatial_discriminator(cfg.model).to(device)
    d_t = temporal_discriminator(cfg.model).to(device)
    opt_g = torch.optim.Adam(g.parameters(), lr=tc.lr_g, betas=tc.betas)
    opt_d = torch.optim.Adam(itertools.chain(d_s.parameters(), d_t.parameters()),
                             lr=tc.lr_d, betas=tc.betas)
    step, elapsed0 = 0, 0.0
    if resumed is not None:
        g.load_state_dict(resumed.generator)
        for net, state in ((d_s, resumed.d_s), (d_t, resumed.d_t)):
            if state is not None:
                net.load_state_dict(state)
        for opt, state in ((opt_g, resumed.opt_g), (opt_d, resumed.opt_d)):
            if state is not None:
                opt.load_state_dict(state)
        step, elapsed0 = resumed.step, resumed.elapsed_s

    unroll: nn.Module = Unroll(g, tc.detach_history)
    d_s_run: nn.Module = d_s
    d_t_run: nn.Module = d_t
    # One process's batch and order; under torchrun each rank takes its share of every batch.
    batch_size = max(1, min(tc.batch_size, len(data.train)))
    sampler: Any = RandomSampler(data.train,
                                 generator=torch.Generator().manual_seed(tc.seed + step))
    rank_batch = batch_size
    if dd.world > 1:
        rank_batch = per_rank_batch(batch_size, dd)
        ids = [device.index] if device.type == "cuda" else None
        # DDP copies rank 0's weights to every rank (the ranks were seeded differently).
        unroll, d_s_run, d_t_run = (DDP(m, device_ids=ids) for m in (unroll, d_s, d_t))
        sampler = RankShard(sampler, batch_size, dd.rank, dd.world)
    loader = DataLoader(data.train, batch_size=rank_batch, sampler=sampler, drop_last=True,
                        pin_memory=device.type == "cuda")

    parameters = count_parameters(g)
    training_set = manifest.training_set_info()
    if dd.main:
        emit("start", preset=cfg.preset, parameters=parameters,
             frames=training_set["frames_trained"], crop_size=cfg.crop_size, device=device.type)
        log(f"{len(data.train)} train windows, {len(data.validation)} validation windows, "
            f"D_s {count_parameters(d_s)} + D_t {count_parameters(d_t)} parameters, "
            f"world size {dd.world}, {torch.get_num_threads()} threads"
            + (f", resuming at step {step}" if resumed else ""))
        baseline = validate(None, data, batch_size, device)
        if baseline is not None:
            log(f"identity baseline (x_t, the transfer image, scored as the output): validation l1 "
                f"{baseline['l1']:.4f}, l1_mouth {baseline['l1_mouth']:.4f}")

    def save(at_step: int, elapsed: float) -> None:
        save_checkpoint(ckpt_path, Checkpoint(
            config=cfg, step=at_step, elapsed_s=elapsed, training_set=training_set,
            generator=g.state_dict(), d_s=d_s.state_dict(), d_t=d_t.state_dict(),
            opt_g=opt_g.state_dict(), opt_d=opt_d.state_dict()))
        emit("checkpoint", step=at_step, path=str(ckpt_path))

    def should_stop(at_step: int, elapsed: float) -> bool:
        return rank0_decides(_progress(tc, at_step, elapsed) >= 1.0, dd, device)

    t0 = time.monotonic()
    elapsed = elapsed0
    last_saved = step if resumed else -1
    while not should_stop(step, elapsed):
        for batch in loader:
            scale = lr_scale(tc, _progress(tc, step, elapsed))
            for opt, lr in ((opt_g, tc.lr_g), (opt_d, tc.lr_d)):
                for group in opt.param_groups:
                    group["lr"] = lr * scale
            r, x, f, w = _to_device(batch, device)
            o = unroll(r, x)
            _set_requires_grad([d_s, d_t], True)
            loss_d, _, _ = discriminator_loss(d_s_run, d_t_run, r, f, o, tc.gan_mode)
            opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            opt_d.step()
            _set_requires_grad([d_s, d_t], False)  # the G step reaches D unwrapped, no grads
            loss_l1 = reconstruction_loss(o, f, w)
            loss_s, loss_t = generator_adversarial(d_s, d_t, r, o, tc.gan_mode)
            loss_g = loss_l1 + tc.lambda_s * loss_s + tc.lambda_t * loss_t
            opt_g.zero_grad(set_to_none=True)
            loss_g.backward()
            opt_g.step()
            step += 1
            elapsed = elapsed0 + (time.monotonic() - t0)
            if step % tc.log_every == 0:  # every rank: the losses are averaged over ranks
                losses = mean_over_ranks([loss_g, loss_l1, loss_s, loss_t, loss_d], dd, device)
                if dd.main:
                    emit("step", step=step, elapsed_s=round(elapsed, 3),
                         progress=round(_progress(tc, step, elapsed), 5),
                         **dict(zip(("loss_g", "loss_l1", "loss_s", "loss_t", "loss_d"), losses)))
            if dd.main and step % tc.validate_every == 0:
                val = validate(g, data, batch_size, device)
                if val is not None:
                    emit("validation", step=step, **val)
            if dd.main and step % tc.checkpoint_every == 0:
                save(step, elapsed)
                last_saved = step
            if should_stop(step, elapsed):
                break
    _set_requires_grad([d_s, d_t], True)
    result: dict[str, Any] = {"steps": step}
    if dd.main:
        if step % tc.validate_every != 0:
            val = validate(g, data, batch_size, device)
            if val is not None:
                emit("validation", step=step, **val)
        if last_saved != step:
            save(step, elapsed)
        run_s = time.monotonic() - t0
        done_here = step - (resumed.step if resumed else 0)
        if done_here:
            log(f"{done_here} steps in {run_s:.1f} s ({run_s / done_here:.3f} s/step)")
        onnx_path, json_path = export_model(g, cfg, training_set, step, out)
        result.update(onnx=str(onnx_path), sidecar=str(json_path))
        emit("done", **result)
    barrier(dd)
    return result
