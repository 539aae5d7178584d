"""ONNX export: parity with PyTorch, the sidecar (CONTRACT §2), make-test-model, bench-onnx."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from retake_train.cli import main
from retake_train.config import HISTORY, PRESETS, RunConfig, config_hash
from retake_train.export import export_model, onnx_io
from retake_train.models import Generator, count_parameters

SIDECAR_KEYS = {"format", "version", "onnx", "input_name", "output_name", "input_shape",
                "output_shape", "crop_size", "history", "input_layout", "color_range",
                "training_set", "config_hash", "preset", "parameters", "steps",
                "torch_version", "opset"}
TRAINING_SET = {"source_sha256": "cd" * 32, "crop_size": 0, "manifest_version": 2,
                "frames_trained": 480, "held_out_from": 480}


def _randomised(preset: str, seed: int = 0) -> tuple[Generator, RunConfig]:
    p = PRESETS[preset]
    cfg = RunConfig(preset=preset, crop_size=p.crop_size, history=HISTORY, model=p.model,
                    train=p.train)
    torch.manual_seed(seed)
    g = Generator(p.model)
    with torch.no_grad():  # perturb every weight (the residual head starts at zero)
        for prm in g.parameters():
            prm.add_(torch.randn_like(prm) * 0.05)
    return g.eval(), cfg


@pytest.mark.parametrize("preset", ["tiny", "cpu-small"])
def test_onnx_matches_pytorch(preset: str, tmp_path: Path) -> None:
    g, cfg = _randomised(preset)
    ts = dict(TRAINING_SET, crop_size=cfg.crop_size)
    onnx_path, json_path = export_model(g, cfg, ts, 123, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json", "model.onnx"]
    c = cfg.crop_size
    x = torch.rand(1, 18, c, c) * 2 - 1
    x[:, 9:] = 0.0  # also the zero slots of the first frame of a region
    with torch.no_grad():
        want = g(x).numpy()
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    got = sess.run(["output"], {"input": x.numpy()})[0]
    assert got.shape == (1, 3, c, c)
    assert float(np.abs(want).max()) > 0.1  # a model that does something
    assert float(np.abs(got - want).max()) <= 1e-4
    assert float(got.min()) >= -1.0 and float(got.max()) <= 1.0

    meta = json.loads(json_path.read_text())
    assert set(meta) == SIDECAR_KEYS
    io = onnx_io(onnx_path)
    assert io["input"] == (meta["input_name"], meta["input_shape"]) == ("input", [1, 18, c, c])
    assert io["output"] == (meta["output_name"], meta["output_shape"]) == ("output", [1, 3, c, c])
    assert meta["crop_size"] == meta["training_set"]["crop_size"] == c
    assert meta["training_set"] == ts
    assert meta["history"] == 2 and meta["opset"] == 17 and meta["steps"] == 123
    assert meta["input_layout"] == ["composite_t-2", "composite_t-1", "composite_t",
                                    "output_t-2", "output_t-1", "transfer_t"]
    assert meta["parameters"] == count_parameters(g)
    assert meta["config_hash"] == config_hash(cfg) and len(meta["config_hash"]) == 64
    assert meta["torch_version"] == torch.__version__.split("+")[0]
    model = onnx.load(str(onnx_path))
    assert model.opset_import[0].version == 17
    assert all(t.data_location != onnx.TensorProto.EXTERNAL for t in model.graph.initializer)


def test_export_command_from_checkpoint(training_set: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    assert main(["train", "--data", str(training_set), "--out", str(run), "--preset", "tiny",
                 "--steps", "1", "--validate-every", "100"]) == 0
    capsys.readouterr()
    out = tmp_path / "exported"
    assert main(["export", "--checkpoint", str(run / "checkpoint.pt"), "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["steps"] == 1
    a = json.loads((run / "model.json").read_text())
    b = json.loads((out / "model.json").read_text())
    assert a == dict(b, onnx=a["onnx"]) and b["training_set"]["source_sha256"] == "ab" * 32
    assert (run / "model.onnx").read_bytes() == (out / "model.onnx").read_bytes()


def test_make_test_model_with_mismatched_sidecar(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m"
    assert main(["make-test-model", "--crop", "64", "--out", str(out), "--sidecar-crop", "128",
                 "--source-sha256", "ef" * 32]) == 0
    capsys.readouterr()
    io = onnx_io(out / "model.onnx")
    assert io["input"] == ("input", [1, 18, 64, 64]) and io["output"] == ("output", [1, 3, 64, 64])
    meta = json.loads((out / "model.json").read_text())
    assert set(meta) == SIDECAR_KEYS
    assert meta["crop_size"] == 128 and meta["training_set"]["crop_size"] == 128
    assert meta["input_shape"] == [1, 18, 128, 128] and meta["output_shape"] == [1, 3, 128, 128]
    assert meta["training_set"]["source_sha256"] == "ef" * 32
    sess = ort.InferenceSession(str(out / "model.onnx"), providers=["CPUExecutionProvider"])
    y = sess.run(None, {"input": np.zeros((1, 18, 64, 64), np.float32)})[0]
    assert y.shape == (1, 3, 64, 64) and float(np.abs(y).max()) > 0  # random, not identity

    same = tmp_path / "same"
    assert main(["make-test-model", "--crop", "32", "--out", str(same)]) == 0
    capsys.readouterr()
    meta = json.loads((same / "model.json").read_text())
    assert meta["crop_size"] == 32 and onnx_io(same / "model.onnx")["input"][1][2] == 32


def test_presets_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["presets", "--json"]) == 0
    presets = {p["name"]: p for p in json.loads(capsys.readouterr().out)}
    assert presets["cpu-small"]["crop_size"] == 128 and presets["gpu-full"]["crop_size"] == 256
    assert presets["tiny"]["model"]["depth"] == 2


def test_gpu_full_is_paper_scale() -> None:
    n = count_parameters(Generator(PRESETS["gpu-full"].model))
    assert 70e6 < n < 80e6  # the paper: 75 M


def test_bench_onnx(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["make-test-model", "--crop", "32", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["bench-onnx", str(tmp_path / "model.onnx"), "--runs", "3"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["input_shape"] == [1, 18, 32, 32] and res["ms_median"] > 0
