"""Shared fixtures: a synthetic training set, the package on sys.path."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "src"))

from synth import write_training_set


@pytest.fixture
def training_set(tmp_path: Path) -> Path:
    """12 frames at crop 32, frame 4 missing, frames >= 9 held out."""
    return write_training_set(tmp_path / "set")
