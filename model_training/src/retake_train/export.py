"""ONNX export of the generator and its ``model.json`` sidecar (CONTRACT §2).

The TorchScript exporter (``dynamo=False``) writes one self-contained ``model.onnx`` at opset
17 with fixed shapes ``[1,15,C,C] -> [1,3,C,C]``; the engine loads only that file.
"""

from __future__ import annotations

import copy
import io
import warnings
from pathlib import Path
from typing import Any

import onnx
import torch

from .config import HISTORY, RunConfig, config_hash
from .io_util import atomic_write, atomic_write_json
from .models import IN_CHANNELS, OUT_CHANNELS, Generator, count_parameters

OPSET = 17
INPUT_NAME = "input"
OUTPUT_NAME = "output"
SIDECAR_FORMAT = "retake-neural-renderer"
SIDECAR_VERSION = 2
INPUT_LAYOUT = ["composite_t-2", "composite_t-1", "composite_t", "output_t-2", "output_t-1",
                "transfer_t"]


def export_onnx(generator: torch.nn.Module, crop_size: int, path: Path) -> None:
    """Export ``generator`` (eval mode, CPU, float32) to a single-file ONNX model, atomically."""
    model = copy.deepcopy(generator).to("cpu").float().eval()
    dummy = torch.zeros(1, IN_CHANNELS, crop_size, crop_size)
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            model, (dummy,), buf, dynamo=False, opset_version=OPSET,
            input_names=[INPUT_NAME], output_names=[OUTPUT_NAME], do_constant_folding=True,
        )
    proto = onnx.load_from_string(buf.getvalue())
    onnx.checker.check_model(proto)
    data = proto.SerializeToString()  # weights inline: no external .data file
    atomic_write(Path(path), lambda fh: fh.write(data))


def onnx_io(path: Path) -> dict[str, tuple[str, list[int]]]:
    """``{"input": (name, shape), "output": (name, shape)}`` read back from an ONNX file."""
    graph = onnx.load(str(path)).graph

    def dims(v: onnx.ValueInfoProto) -> list[int]:
        return [d.dim_value for d in v.type.tensor_type.shape.dim]

    return {"input": (graph.input[0].name, dims(graph.input[0])),
            "output": (graph.output[0].name, dims(graph.output[0]))}


def sidecar(
    *, crop_size: int, training_set: dict[str, Any], config_hash_hex: str, preset: str,
    parameters: int, steps: int, onnx_name: str = "model.onnx",
) -> dict[str, Any]:
    """The ``model.json`` object with every field of CONTRACT §2."""
    return {
        "format": SIDECAR_FORMAT,
        "version": SIDECAR_VERSION,
        "onnx": onnx_name,
        "input_name": INPUT_NAME,
        "output_name": OUTPUT_NAME,
        "input_shape": [1, IN_CHANNELS, crop_size, crop_size],
        "output_shape": [1, OUT_CHANNELS, crop_size, crop_size],
        "crop_size": crop_size,
        "history": HISTORY,
        "input_layout": list(INPUT_LAYOUT),
        "color_range": [-1.0, 1.0],
        "training_set": dict(training_set),
        "config_hash": config_hash_hex,
        "preset": preset,
        "parameters": parameters,
        "steps": steps,
        "torch_version": torch.__version__.split("+")[0],
        "opset": OPSET,
    }


def export_model(
    generator: torch.nn.Module, cfg: RunConfig, training_set: dict[str, Any], steps: int,
    out_dir: Path,
) -> tuple[Path, Path]:
    """Write ``out_dir/model.onnx`` and ``out_dir/model.json``; return their paths."""
    out_dir = Path(out_dir)
    onnx_path, json_path = out_dir / "model.onnx", out_dir / "model.json"
    export_onnx(generator, cfg.crop_size, onnx_path)
    meta = sidecar(
        crop_size=cfg.crop_size, training_set=training_set, config_hash_hex=config_hash(cfg),
        preset=cfg.preset, parameters=count_parameters(generator), steps=steps,
    )
    atomic_write_json(json_path, meta)
    return onnx_path, json_path


def generator_from_state(cfg: RunConfig, state: dict[str, Any]) -> Generator:
    """A generator of ``cfg.model`` with the weights ``state`` (DDP ``module.`` prefixes removed)."""
    g = Generator(cfg.model)
    g.load_state_dict({k.removeprefix("module."): v for k, v in state.items()})
    return g.eval()
