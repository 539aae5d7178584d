"""DDP under torchrun (gloo, CPU): 2 processes train the model 1 process would.

The same ``tiny`` run (global batch 4, 4 steps over 11 windows, so the batches' order
matters) once in this process and once as ``python -m torch.distributed.run --standalone
--nproc_per_node 2 -m retake_train train`` (what ``retake train --nproc 2`` starts): each rank
takes half of every batch and DDP averages the gradients, so the logged losses (averaged over
ranks) and the final weights must agree up to float rounding. The tolerances are far below
how much the loss moves from batch to batch and the weights move from their initial values,
so a wrong split (other windows, another order, a per-process batch) or unsynchronised
weights fail the test. Everything is seeded by the preset's seed; the CPU kernels involved are
deterministic, and measured the runs agree to ~1e-8 in the weights.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from retake_train.checkpoint import load_checkpoint
from retake_train.cli import main
from retake_train.config import PRESETS
from retake_train.models import Generator

SRC = Path(__file__).resolve().parents[1] / "src"
LOSSES = ("loss_g", "loss_l1", "loss_s", "loss_t", "loss_d")
STEPS = 4
LOSS_RTOL, LOSS_ATOL = 1e-4, 1e-6
WEIGHT_ATOL = 1e-5


def _events(out: str) -> list[dict]:
    events = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert all("event" in e for e in events)  # stdout carries nothing but JSON lines
    return events


def _args(data: Path, run: Path) -> list[str]:
    return ["train", "--data", str(data), "--out", str(run), "--preset", "tiny", "--steps",
            str(STEPS), "--batch-size", "4", "--device", "cpu"]


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= LOSS_ATOL + LOSS_RTOL * abs(a)


def test_two_gloo_processes_train_the_model_one_process_trains(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from synth import write_training_set

    data = write_training_set(tmp_path / "set", n=20, held_out_from=16)  # 11 train windows
    assert main(_args(data, tmp_path / "one")) == 0
    one = _events(capsys.readouterr().out)

    env = dict(os.environ, PYTHONPATH=str(SRC), OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone",
                        "--nproc_per_node", "2", "-m", "retake_train",
                        *_args(data, tmp_path / "two")],
                       check=False, capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr[-3000:]
    two = _events(p.stdout)

    # only rank 0 speaks and writes
    kinds = [e["event"] for e in two]
    assert kinds.count("start") == 1 and kinds.count("done") == 1, kinds
    assert "world size 2" in p.stderr
    assert (tmp_path / "two/model.onnx").is_file() and (tmp_path / "two/model.json").is_file()
    assert not [f for f in (tmp_path / "two").iterdir() if f.name.endswith(".tmp")]

    steps1 = [e for e in one if e["event"] == "step"]
    steps2 = [e for e in two if e["event"] == "step"]
    assert [s["step"] for s in steps1] == [s["step"] for s in steps2] == list(range(1, STEPS + 1))
    for a, b in zip(steps1, steps2):
        bad = {k: (a[k], b[k]) for k in LOSSES if not _close(a[k], b[k])}
        assert not bad, f"step {a['step']}: 1 process vs 2 processes {bad}"
    # The tolerance is tight: the loss differs from batch to batch by far more.
    l1 = [s["loss_l1"] for s in steps1]
    assert max(l1) - min(l1) > 100 * (LOSS_ATOL + LOSS_RTOL * max(l1)), l1
    val1 = [e for e in one if e["event"] == "validation"][-1]
    val2 = [e for e in two if e["event"] == "validation"][-1]
    assert _close(val1["l1"], val2["l1"]) and _close(val1["l1_mouth"], val2["l1_mouth"])

    c1, c2 = (load_checkpoint(tmp_path / run / "checkpoint.pt") for run in ("one", "two"))
    assert c1.step == c2.step == STEPS
    g1, g2 = c1.generator, c2.generator
    torch.manual_seed(0)  # the preset's seed: the weights both runs started from
    g0 = Generator(PRESETS["tiny"].model).state_dict()
    diff = max(float((g1[k] - g2[k]).abs().max()) for k in g1)
    moved = max(float((g1[k] - g0[k]).abs().max()) for k in g1)
    print(f"1 process: loss_g {[s['loss_g'] for s in steps1]}\n"
          f"2 processes: loss_g {[s['loss_g'] for s in steps2]}\n"
          f"max |w1 - w2| {diff:.3g}, max |w1 - w0| {moved:.3g}")
    assert diff < WEIGHT_ATOL, diff
    assert moved > 10 * WEIGHT_ATOL, moved


def test_a_batch_that_does_not_split_over_the_processes_is_refused() -> None:
    from retake_train.distributed import DistInfo, RankShard, per_rank_batch

    assert per_rank_batch(8, DistInfo(rank=1, world=4)) == 2
    with pytest.raises(ValueError, match="batch size 3 cannot be split evenly over 2"):
        per_rank_batch(3, DistInfo(rank=0, world=2))
    base = list(range(10))  # one process's order; batches [0..3], [4..7], [8, 9] dropped
    shards = [list(RankShard(base, 4, r, 2)) for r in range(2)]  # type: ignore[arg-type]
    assert shards == [[0, 1, 4, 5], [2, 3, 6, 7]]
    assert len(RankShard(base, 4, 0, 2)) == 4  # type: ignore[arg-type]
