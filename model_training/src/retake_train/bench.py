"""Inference timing of an exported generator through ONNX Runtime on the CPU."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np


def bench_onnx(path: Path, threads: int = 2, runs: int = 50, warmup: int = 5,
               spin: bool = True) -> dict[str, Any]:
    """Median / min / mean ms per frame of ``path`` with ``threads`` intra-op threads
    (``spin=False``: ONNX Runtime's threads sleep instead of spinning between ops)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    if not spin:
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    shape = [int(d) for d in inp.shape]
    x = np.random.default_rng(0).uniform(-1, 1, size=shape).astype(np.float32)
    for _ in range(warmup):
        sess.run(None, {inp.name: x})
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        sess.run(None, {inp.name: x})
        times.append((time.perf_counter() - t) * 1000.0)
    return {"model": str(path), "input_shape": shape, "threads": threads, "spin": spin, "runs": runs,
            "ms_median": round(statistics.median(times), 3), "ms_min": round(min(times), 3),
            "ms_mean": round(statistics.fmean(times), 3)}
