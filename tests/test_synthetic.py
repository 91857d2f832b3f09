"""Synthetic Vive-Baxter correspondence data: determinism, validity, the paper's non-linearity check."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import PolynomialFeatures, StandardScaler

from teleop_studio.data import dataset as ds
from teleop_studio.data.synthetic_correspondence import (
    GeneratorConfigError,
    generate_correspondence,
    save_demonstrator_npz,
)
from teleop_studio.errors import TeleopError
from teleop_studio.robot.description import load_baxter

SMALL = {"n_demonstrators": 4, "right_duration_s": (40.0, 40.0), "left_duration_s": (40.0, 40.0)}
FIELDS = ("t_s", "headset", "left_controller", "right_controller", "q_rad")


@pytest.fixture(scope="module")
def small():
    return generate_correspondence(seed=0, **SMALL)


def _poly():
    return make_pipeline(StandardScaler(), PolynomialFeatures(2), LinearRegression())


def test_same_seed_same_arrays_and_different_seed_differs(small):
    again = generate_correspondence(
        seed=0, n_demonstrators=1, right_duration_s=(40.0, 40.0), left_duration_s=(40.0, 40.0)
    )
    other = generate_correspondence(
        seed=1, n_demonstrators=1, right_duration_s=(40.0, 40.0), left_duration_s=(40.0, 40.0)
    )
    for side in ("right", "left"):
        for name in FIELDS:
            a = getattr(small.demonstrators[0].sessions[side], name)
            np.testing.assert_array_equal(a, getattr(again.demonstrators[0].sessions[side], name))
        assert not np.allclose(small.demonstrators[0].sessions[side].q_rad, other.demonstrators[0].sessions[side].q_rad)


def test_shapes_finite_and_within_baxter_limits(small):
    baxter = load_baxter()
    for d in small.demonstrators:
        for side, s in d.sessions.items():
            n = len(s.t_s)
            assert n == 1600
            for name in FIELDS[1:]:
                values = getattr(s, name)
                assert values.shape == (n, 7) and np.isfinite(values).all(), name
            for pose in (s.headset, s.left_controller, s.right_controller):
                np.testing.assert_allclose(np.linalg.norm(pose[:, 3:], axis=1), 1.0, atol=1e-9)
            spec = baxter.arm(side)
            assert (s.q_rad >= spec.lower_rad - 1e-12).all() and (s.q_rad <= spec.upper_rad + 1e-12).all()
            speed = np.abs(np.diff(s.q_rad, axis=0)) * small.params.rate_hz
            assert (speed <= spec.velocity_limit_rad_s + 1e-9).all()
            moving = s.right_controller if side == "right" else s.left_controller
            idle = s.left_controller if side == "right" else s.right_controller
            assert np.ptp(moving[:, :3], axis=0).max() > 0.2  # the moved hand travels
            assert np.median(np.abs(idle[:, :3] - np.median(idle[:, :3], axis=0))) < 0.03  # the other stays


def _interleaved_blocks(arrays, block: int = 80, every: int = 5):
    """Within-demonstrator split: every ``every``-th 2-second block of each session is held out."""
    train, test = [], []
    for a in arrays:
        held = (np.arange(len(a.inputs)) // block) % every == 0
        train.append((a.inputs[~held], a.targets_rad[~held]))
        test.append((a.inputs[held], a.targets_rad[held]))
    joined = [[np.concatenate([t[i] for t in part]) for i in (0, 1)] for part in (train, test)]
    return joined[0], joined[1]


def test_polynomial_beats_linear_on_held_out_samples(small):
    """The seed's check that the map is non-linear: per joint, degree-2 polynomial regression has a significantly
    lower error than linear regression on held-out samples of the training demonstrators (Wilcoxon, p < 0.01).
    Across people the extra flexibility does not pay on our data: `teleop-studio evaluate correspondence`
    reports that comparison (the significance table), it is a result, not a property of the generator."""
    for side in ("right", "left"):
        (X, Y), (X_te, Y_te) = _interleaved_blocks(ds.from_generated(small, side))
        err_lin = ((LinearRegression().fit(X, Y).predict(X_te) - Y_te) ** 2).mean(axis=1)  # (N,)
        err_poly = ((_poly().fit(X, Y).predict(X_te) - Y_te) ** 2).mean(axis=1)
        p = stats.wilcoxon(err_lin, err_poly, alternative="greater").pvalue
        print(f"{side}: RMSE linear {np.sqrt(err_lin.mean()):.3f} poly {np.sqrt(err_poly.mean()):.3f} p={p:.2e}")
        assert p < 0.01 and err_poly.mean() < err_lin.mean()


def test_held_out_demonstrator_is_harder_than_a_random_split(small):
    arrays = ds.from_generated(small, "right")
    split = ds.leave_one_out(arrays, "demonstrator_01")
    model = _poly().fit(split.train_inputs, split.train_targets_rad)
    loo = np.sqrt(np.mean((model.predict(split.test_inputs) - split.test_targets_rad) ** 2))
    (X_tr, Y_tr), (X_te, Y_te) = _interleaved_blocks(arrays)
    within = np.sqrt(np.mean((_poly().fit(X_tr, Y_tr).predict(X_te) - Y_te) ** 2))
    assert loo > within, (loo, within)


def test_npz_round_trip(small, tmp_path: Path):
    for d in small.demonstrators[:2]:
        save_demonstrator_npz(d, small.params, tmp_path)
    loaded = ds.load_npz_directory(tmp_path, "left")
    direct = ds.from_generated(small, "left")[:2]
    assert [a.name for a in loaded] == [a.name for a in direct]
    for a, b in zip(loaded, direct):
        np.testing.assert_array_equal(a.inputs, b.inputs)
        np.testing.assert_array_equal(a.targets_rad, b.targets_rad)


def test_bad_data_errors(small, tmp_path: Path):
    s = small.demonstrators[0].sessions["right"]
    q_nan = s.q_rad.copy()
    q_nan[5, 2] = np.nan
    with pytest.raises(ds.DatasetError, match=r"demonstrator_00.*q_rad.*sample 5"):
        ds.preprocess("demonstrator_00", "right", s.headset, s.left_controller, s.right_controller, q_nan)
    with pytest.raises(ds.DatasetError, match="headset has shape"):
        ds.preprocess("d", "right", s.headset[:, :3], s.left_controller, s.right_controller, s.q_rad)
    one = ds.from_generated(small, "right")[:1]
    with pytest.raises(ds.DatasetError, match="at least 2 demonstrators"):
        ds.leave_one_out(one, one[0].name)
    with pytest.raises(ds.DatasetError, match="choose one of"):
        ds.leave_one_out(ds.from_generated(small, "right"), "nobody")
    np.savez_compressed(tmp_path / "partial.npz", right_t_s=s.t_s)
    with pytest.raises(ds.DatasetError, match="missing arrays"):
        ds.load_npz(tmp_path / "partial.npz", "right")
    with pytest.raises(TeleopError, match="no .npz files"):
        ds.load_npz_directory(tmp_path / "empty", "right")
    with pytest.raises(GeneratorConfigError, match="at least 1"):
        generate_correspondence(n_demonstrators=0)


@pytest.mark.slow
def test_default_generation_matches_the_paper_sample_counts():
    start = time.perf_counter()
    data = generate_correspondence()
    elapsed = time.perf_counter() - start
    right, left = data.sample_count("right"), data.sample_count("left")
    print(f"default generation {elapsed:.1f} s: {right} right, {left} left samples")
    assert abs(right - 44941) < 0.1 * 44941
    assert abs(left - 36155) < 0.1 * 36155
