"""Manifest validation and window building (CONTRACT §1)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from retake_train.data import (
    TrainingSetError,
    build_windows,
    load_manifest,
    load_training_data,
    mouth_weight,
    to_unit,
)


def _edit(set_dir: Path, **changes: object) -> None:
    path = set_dir / "manifest.json"
    raw = json.loads(path.read_text())
    raw.update(changes)
    path.write_text(json.dumps(raw))


def test_missing_manifest_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(TrainingSetError, match=r"nothing[/\\]manifest\.json"):
        load_manifest(tmp_path / "nothing")


def test_wrong_version_is_refused(training_set: Path) -> None:
    _edit(training_set, version=1)
    with pytest.raises(TrainingSetError, match=r"manifest\.json: manifest version 1 is not supported"):
        load_manifest(training_set)


def test_wrong_format_is_refused(training_set: Path) -> None:
    _edit(training_set, format="something-else")
    with pytest.raises(TrainingSetError, match="format is 'something-else'"):
        load_manifest(training_set)


def test_split_must_agree_with_held_out_from(training_set: Path) -> None:
    _edit(training_set, held_out_from=5)
    with pytest.raises(TrainingSetError, match=r"frames\[\d+\]: frame 5 has split 'train'"):
        load_manifest(training_set)


def test_bad_json_and_missing_field(training_set: Path) -> None:
    raw = json.loads((training_set / "manifest.json").read_text())
    del raw["crop_size"]
    (training_set / "manifest.json").write_text(json.dumps(raw))
    with pytest.raises(TrainingSetError, match="missing field 'crop_size'"):
        load_manifest(training_set)
    (training_set / "manifest.json").write_text("{not json")
    with pytest.raises(TrainingSetError, match="not valid JSON"):
        load_manifest(training_set)


def test_windows_are_consecutive_and_never_held_out(training_set: Path) -> None:
    m = load_manifest(training_set)
    # frames 0..11 without 4, held out from 9: train 0,1,2,3,5,6,7,8
    assert [f.index for f in m.frames] == [0, 1, 2, 3, 5, 6, 7, 8, 9, 10, 11]
    train = [[m.frames[p].index for p in w] for w in build_windows(m.frames, 3, "train")]
    assert train == [[0, 1, 2], [1, 2, 3], [5, 6, 7], [6, 7, 8]]
    held = [[m.frames[p].index for p in w] for w in build_windows(m.frames, 3, "held_out")]
    assert held == [[9, 10, 11]]  # [7, 8, 9] and [8, 9, 10] straddle the split: in neither


def test_no_training_window_is_an_error(tmp_path: Path) -> None:
    from synth import write_training_set

    d = write_training_set(tmp_path / "s", n=8, held_out_from=6, missing=(2, 4))
    with pytest.raises(TrainingSetError, match=r"manifest\.json: no training window of 3"):
        load_training_data(d, 3)


def test_a_set_without_held_out_frames_loads_with_an_empty_validation(tmp_path: Path) -> None:
    from synth import write_training_set

    # `retake export-training-set --frames 0..8` of a long clip: nothing is held out.
    d = write_training_set(tmp_path / "s", n=8, held_out_from=100, missing=())
    data = load_training_data(d, 3)
    assert len(data.train) == 6
    assert len(data.validation) == 0
    assert tuple(data.validation.windows.shape) == (0, 0)


def test_image_size_is_checked(tmp_path: Path) -> None:
    from synth import write_training_set

    d = write_training_set(tmp_path / "s")
    _edit(d, crop_size=64)
    with pytest.raises(TrainingSetError, match="is 32x32, expected 64x64"):
        load_training_data(d, 3)


def test_tensors_and_weights(training_set: Path) -> None:
    data = load_training_data(training_set, 3)
    r, x, f, m = data.train[0]
    assert r.shape == (3, 3, 32, 32) and f.shape == (3, 3, 32, 32) and m.shape == (3, 1, 32, 32)
    assert x.shape == (3, 3, 32, 32)
    assert r.dtype == torch.uint8
    assert to_unit(torch.tensor([0, 255], dtype=torch.uint8)).tolist() == [-1.0, 1.0]
    w = mouth_weight(torch.tensor([0, 255, 51], dtype=torch.uint8))
    assert w.tolist() == pytest.approx([1.0, 10.0, 2.8])
    # the synthetic mouth is on in the fixture: the weight reaches 10 somewhere, 1 elsewhere
    wm = mouth_weight(m)
    assert float(wm.max()) == pytest.approx(10.0) and float(wm.min()) == pytest.approx(1.0)
    # composite and transfer image equal the target away from the lower face
    assert torch.equal(r[:, :, :4], f[:, :, :4]) and torch.equal(x[:, :, :4], f[:, :, :4])
    assert not torch.equal(r, f) and not torch.equal(x, f) and not torch.equal(x, r)


def test_augmentation_shifts_all_three_identically(training_set: Path) -> None:
    import random

    from retake_train.data import random_shift

    random.seed(3)
    x = torch.arange(2 * 16 * 16).reshape(2, 1, 16, 16)
    a, b = random_shift((x, x.clone()), 3)
    assert torch.equal(a, b) and not torch.equal(a, x)
