"""Two iterations of the tiny preset, JSON progress lines, checkpoints, resume, errors."""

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

SRC = Path(__file__).resolve().parents[1] / "src"


def _events(out: str) -> list[dict]:
    lines = [line for line in out.splitlines() if line.strip()]
    events = [json.loads(line) for line in lines]  # stdout carries nothing but JSON lines
    assert all("event" in e for e in events)
    return events


def test_two_iterations_write_checkpoint_and_events(training_set: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    rc = main(["train", "--data", str(training_set), "--out", str(run), "--preset", "tiny",
               "--steps", "2", "--device", "cpu"])
    assert rc == 0
    events = _events(capsys.readouterr().out)
    kinds = [e["event"] for e in events]
    assert kinds[0] == "start" and kinds[-1] == "done"
    start = events[0]
    assert start == {"event": "start", "preset": "tiny", "parameters": start["parameters"],
                     "frames": 8, "crop_size": 32, "device": "cpu"}
    assert start["parameters"] > 1000
    steps = [e for e in events if e["event"] == "step"]
    assert [s["step"] for s in steps] == [1, 2]
    assert steps[-1]["progress"] == 1.0 and 0 < steps[0]["progress"] < 1
    for s in steps:
        assert set(s) == {"event", "step", "elapsed_s", "progress", "loss_g", "loss_l1",
                          "loss_s", "loss_t", "loss_d"}
        assert s["loss_l1"] > 0 and s["loss_g"] >= s["loss_l1"]
    val = [e for e in events if e["event"] == "validation"]
    assert len(val) == 2 and 0 < val[0]["l1"] < 1 and val[0]["l1_mouth"] > val[0]["l1"]
    ck = [e for e in events if e["event"] == "checkpoint"]
    assert ck and ck[-1]["step"] == 2 and Path(ck[-1]["path"]) == run / "checkpoint.pt"
    assert events[-1] == {"event": "done", "steps": 2, "onnx": str(run / "model.onnx"),
                          "sidecar": str(run / "model.json")}
    c = load_checkpoint(run / "checkpoint.pt")
    assert c.step == 2 and c.config.preset == "tiny" and c.opt_g is not None
    assert c.training_set["frames_trained"] == 8 and c.training_set["source_sha256"] == "ab" * 32
    assert (run / "model.onnx").stat().st_size > 1000
    assert not [p for p in run.iterdir() if p.name.endswith(".tmp")]

    # resume: continues the step count and the weights
    before = {k: v.clone() for k, v in c.generator.items()}
    rc = main(["train", "--data", str(training_set), "--out", str(run),  # preset from checkpoint
               "--steps", "4", "--resume", "--device", "cpu"])
    assert rc == 0
    events = _events(capsys.readouterr().out)
    assert [e["step"] for e in events if e["event"] == "step"] == [3, 4]
    assert events[-1]["steps"] == 4
    c2 = load_checkpoint(run / "checkpoint.pt")
    assert c2.step == 4 and c2.elapsed_s > c.elapsed_s
    assert any(not torch.equal(before[k], c2.generator[k]) for k in before)
    sidecar = json.loads((run / "model.json").read_text())
    assert sidecar["steps"] == 4 and sidecar["preset"] == "tiny"


def test_crop_not_divisible_by_depth_is_an_error(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from synth import write_training_set

    d = write_training_set(tmp_path / "s", crop=30)
    rc = main(["train", "--data", str(d), "--out", str(tmp_path / "run"), "--preset", "tiny",
               "--steps", "1"])
    cap = capsys.readouterr()
    assert rc == 1
    ev = _events(cap.out)
    assert ev[-1]["event"] == "error" and "crop_size 30" in ev[-1]["message"]
    assert "2^depth = 4" in cap.err


def test_missing_manifest_exits_1_with_one_error_line(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    p = subprocess.run([sys.executable, "-m", "retake_train", "train", "--data",
                        str(tmp_path / "nowhere"), "--out", str(tmp_path / "run"),
                        "--preset", "tiny", "--steps", "1"],
                       check=False, capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 1
    events = _events(p.stdout)
    assert len(events) == 1 and events[0]["event"] == "error"
    assert "nowhere/manifest.json" in events[0]["message"]
    err_lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(err_lines) == 1 and err_lines[0].startswith("retake_train: error: ")


def test_resume_without_checkpoint_is_an_error(training_set: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["train", "--data", str(training_set), "--out", str(tmp_path / "empty"),
               "--preset", "tiny", "--steps", "1", "--resume"])
    assert rc == 1
    assert "no checkpoint" in _events(capsys.readouterr().out)[-1]["message"]


@pytest.mark.skipif(not os.environ.get("RETAKE_TRAINING_SET"),
                    reason="set RETAKE_TRAINING_SET to a set exported by the engine")
def test_real_exported_set_trains(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["train", "--data", os.environ["RETAKE_TRAINING_SET"], "--out",
               str(tmp_path / "run"), "--preset", "tiny", "--steps", "2"])
    assert rc == 0
    assert _events(capsys.readouterr().out)[-1]["event"] == "done"


def test_validation_of_the_initial_generator_equals_the_identity_baseline(
        training_set: Path) -> None:
    from retake_train.config import PRESETS
    from retake_train.data import load_training_data
    from retake_train.models import Generator
    from retake_train.train import validate

    data = load_training_data(training_set, 3)
    base = validate(None, data, 2, torch.device("cpu"))
    got = validate(Generator(PRESETS["tiny"].model), data, 2, torch.device("cpu"))
    assert base is not None and got is not None
    assert base["l1"] > 0.001 and base["l1_mouth"] > base["l1"]  # the transfer image is not the frame
    assert got["l1"] == pytest.approx(base["l1"], abs=2e-3)  # residual head starts at identity
    assert got["l1_mouth"] == pytest.approx(base["l1_mouth"], abs=2e-3)


def test_history_other_than_2_is_refused(training_set: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = training_set / "manifest.json"
    raw = json.loads(path.read_text())
    raw["history"] = 3
    path.write_text(json.dumps(raw))
    rc = main(["train", "--data", str(training_set), "--out", str(tmp_path / "run"),
               "--preset", "tiny", "--steps", "1"])
    assert rc == 1
    msg = _events(capsys.readouterr().out)[-1]["message"]
    assert "manifest.json: history is 3, expected 2" in msg


def test_learning_rate_is_constant_then_decays_linearly() -> None:
    from retake_train.config import TrainConfig
    from retake_train.train import lr_scale

    tc = TrainConfig(lr_final_fraction=0.1)
    assert lr_scale(tc, 0.0) == 1.0 and lr_scale(tc, 0.5) == 1.0
    assert abs(lr_scale(tc, 0.75) - 0.55) < 1e-9
    assert abs(lr_scale(tc, 1.0) - 0.1) < 1e-9
    assert lr_scale(TrainConfig(lr_decay="none"), 0.9) == 1.0
