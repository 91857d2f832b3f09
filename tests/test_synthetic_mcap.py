"""Synthetic sessions in the console's MCAP format: same seed, same bytes; read back into training arrays."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from teleop_studio.data import DemoReader
from teleop_studio.data.dataset import DatasetError, from_generated
from teleop_studio.data.synthetic_correspondence import generate_correspondence
from teleop_studio.data.synthetic_mcap import load_mcap_directory, load_session_mcap, write_dataset_mcap


@pytest.fixture(scope="module")
def small():
    return generate_correspondence(n_demonstrators=2, seed=3, right_duration_s=(12, 14), left_duration_s=(10, 12))


def _digest(paths: list[Path]) -> list[str]:
    return [hashlib.sha256(p.read_bytes()).hexdigest() for p in paths]


def test_same_seed_same_bytes_and_metadata(small, tmp_path: Path) -> None:
    a = write_dataset_mcap(small, tmp_path / "a")
    b = write_dataset_mcap(small, tmp_path / "b")
    assert [p.name for p in a] == [p.name for p in b] and _digest(a) == _digest(b)
    meta = DemoReader(a[0]).metadata()
    assert meta.params["synthetic"] == "true" and meta.params["moved_arm"] in ("left", "right")
    assert '"seed": 3' in meta.params["generator"]


def test_mcap_round_trip_matches_the_in_memory_dataset(small, tmp_path: Path) -> None:
    write_dataset_mcap(small, tmp_path)
    for side in ("left", "right"):
        from_files = load_mcap_directory(tmp_path, side)
        in_memory = from_generated(small, side)
        assert [d.side for d in from_files] == [side] * len(in_memory)
        for f, m in zip(from_files, in_memory):
            assert f.inputs.shape == m.inputs.shape and f.inputs.shape[1] == 14
            np.testing.assert_allclose(f.inputs[:, [0, 1, 2, 7, 8, 9]], m.inputs[:, [0, 1, 2, 7, 8, 9]], atol=1e-6)
            np.testing.assert_allclose(f.targets_rad, m.targets_rad, atol=1e-9)


def test_missing_file_and_missing_streams_are_named(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        load_session_mcap(tmp_path / "nope.mcap")
    with pytest.raises(DatasetError, match="no .mcap sessions"):
        load_mcap_directory(tmp_path, "right")
