"""Command line: ``python -m retake_train {train,export,presets,make-test-model,bench-onnx}``.

Errors in the input (missing manifest, wrong version, no training window, bad checkpoint)
print one line ``retake_train: error: ...`` on stderr and exit with status 1; ``train`` also
prints an ``{"event": "error"}`` line on stdout (under torchrun: rank 0 only).
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from pathlib import Path

import torch

from .checkpoint import CheckpointError
from .config import HISTORY, PRESETS, RunConfig, config_hash, presets_json
from .data import MANIFEST_VERSION, TrainingSetError
from .distributed import dist_info
from .io_util import atomic_write_json, emit

_EXPECTED = (TrainingSetError, CheckpointError, ValueError, FileNotFoundError)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m retake_train", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train a generator on an exported training set")
    t.add_argument("--data", required=True, type=Path, help="folder with manifest.json")
    t.add_argument("--out", required=True, type=Path, help="run folder (checkpoint, model)")
    t.add_argument("--preset", choices=sorted(PRESETS),
                   help="default: cpu-small, or the checkpoint's with --resume")
    budget = t.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, help="total wall-clock budget (over resumes)")
    budget.add_argument("--steps", type=int, help="total number of iterations (over resumes)")
    t.add_argument("--resume", action="store_true", help="continue from RUN/checkpoint.pt")
    t.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    for name, kind in (("batch-size", int), ("log-every", int), ("checkpoint-every", int),
                       ("validate-every", int), ("seed", int), ("augment-shift", int)):
        t.add_argument(f"--{name}", type=kind, help="override the preset's value")

    e = sub.add_parser("export", help="export a checkpoint's generator to ONNX + sidecar")
    e.add_argument("--checkpoint", required=True, type=Path)
    e.add_argument("--out", required=True, type=Path)

    pr = sub.add_parser("presets", help="list the presets")
    pr.add_argument("--json", action="store_true", help="as JSON (with crop_size)")

    m = sub.add_parser("make-test-model",
                       help="export a randomly initialised tiny generator (engine contract tests)")
    m.add_argument("--crop", required=True, type=int, help="the ONNX model's real crop size")
    m.add_argument("--out", required=True, type=Path)
    m.add_argument("--sidecar-crop", type=int, help="crop size the sidecar claims (default: --crop)")
    m.add_argument("--source-sha256", default="0" * 64)
    m.add_argument("--seed", type=int, default=0)

    b = sub.add_parser("bench-onnx", help="ONNX Runtime CPU ms/frame of a model")
    b.add_argument("model", type=Path)
    b.add_argument("--threads", type=int, default=2)
    b.add_argument("--runs", type=int, default=50)
    b.add_argument("--no-spin", action="store_true", help="ORT threads sleep between ops")
    return p


def _fail(message: str, json_event: bool) -> int:
    dd = dist_info()
    rank = f" (rank {dd.rank})" if dd.world > 1 else ""
    print(f"retake_train: error{rank}: {message}", file=sys.stderr, flush=True)
    if json_event and dd.main:  # under torchrun only rank 0 prints on stdout
        emit("error", message=message)
    return 1


def _cmd_train(a: argparse.Namespace) -> int:
    from .engine_watch import exit_with_engine
    from .train import TrainRequest, train

    exit_with_engine()

    overrides = {k: v for k, v in {
        "batch_size": a.batch_size, "log_every": a.log_every,
        "checkpoint_every": a.checkpoint_every, "validate_every": a.validate_every,
        "seed": a.seed, "augment_shift": a.augment_shift}.items() if v is not None}
    train(TrainRequest(data=a.data, out=a.out, preset=a.preset, minutes=a.minutes,
                       steps=a.steps, resume=a.resume, device=a.device, overrides=overrides))
    return 0


def _cmd_export(a: argparse.Namespace) -> int:
    from .checkpoint import load_checkpoint
    from .export import export_model, generator_from_state

    ck = load_checkpoint(a.checkpoint)
    g = generator_from_state(ck.config, ck.generator)
    onnx_path, json_path = export_model(g, ck.config, ck.training_set, ck.step, a.out)
    print(json.dumps({"onnx": str(onnx_path), "sidecar": str(json_path), "steps": ck.step}))
    return 0


def _cmd_make_test_model(a: argparse.Namespace) -> int:
    from .export import export_onnx, sidecar
    from .models import Generator, count_parameters

    preset = PRESETS["tiny"]
    cfg = RunConfig(preset="tiny", crop_size=a.crop, history=HISTORY, model=preset.model,
                    train=preset.train)
    from .config import check_crop

    check_crop(a.crop, cfg.model, "--crop")
    torch.manual_seed(a.seed)
    g = Generator(cfg.model).eval()
    for p in g.head.parameters():  # a random model, not the identity the real init gives
        torch.nn.init.normal_(p, std=0.1)
    claimed = a.sidecar_crop if a.sidecar_crop is not None else a.crop
    export_onnx(g, a.crop, a.out / "model.onnx")
    meta = sidecar(crop_size=claimed, training_set={
        "source_sha256": a.source_sha256, "crop_size": claimed, "manifest_version": MANIFEST_VERSION,
        "frames_trained": 0, "held_out_from": 0}, config_hash_hex=config_hash(cfg),
        preset="tiny", parameters=count_parameters(g), steps=0)
    atomic_write_json(a.out / "model.json", meta)
    print(json.dumps({"onnx": str(a.out / "model.onnx"), "sidecar": str(a.out / "model.json"),
                      "onnx_crop": a.crop, "sidecar_crop": claimed}))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    a = _parser().parse_args(argv)
    try:
        if a.command == "train":
            return _cmd_train(a)
        if a.command == "export":
            return _cmd_export(a)
        if a.command == "presets":
            if a.json:
                print(json.dumps(presets_json(), indent=2))
            else:
                for p in PRESETS.values():
                    print(f"{p.name:10} crop {p.crop_size:4}  {p.description}")
            return 0
        if a.command == "make-test-model":
            return _cmd_make_test_model(a)
        if a.command == "bench-onnx":
            from .bench import bench_onnx

            if not a.model.is_file():
                raise FileNotFoundError(f"{a.model}: no such model")
            print(json.dumps(bench_onnx(a.model, a.threads, a.runs, spin=not a.no_spin)))
            return 0
    except _EXPECTED as e:
        return _fail(str(e), json_event=a.command == "train")
    except Exception as e:  # noqa: BLE001 - the engine still gets one error event
        traceback.print_exc()
        return _fail(f"{type(e).__name__}: {e}", json_event=a.command == "train")
    return 2
