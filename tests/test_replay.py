"""Replay of recorded VR sessions: header-order parsing, clear errors, and a real recording driving the
right arm through gate -> IK -> SimWorld without a single out-of-limits command."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_studio.control import ControlLoop, LoopConfig
from teleop_studio.models import IkRetargeter
from teleop_studio.operators.frames import operator_from_unity
from teleop_studio.operators.gizmo import GizmoSource
from teleop_studio.operators.replay import ReplayError, ReplayFormatError, ReplaySource, load_vr_tracking_csv
from teleop_studio.sim.world import SimWorld

HALF = math.radians(30) / 2
ROT_W, ROT_Y = math.cos(HALF), math.sin(HALF)  # 30 degrees about Unity's y (up)


class FakeClock:
    def __init__(self) -> None:
        self.t = 50.0

    def __call__(self) -> float:
        return self.t


def write_csv(tmp_path, order: str, rows: int = 3, bad_cell: str | None = None):
    """A tiny recording with quaternion columns in ``order`` (e.g. 'xyzw' or 'wxyz')."""
    header = ["idx", "delta_time_ms"]
    for dev in ("head", "right_hand"):
        header += [f"{dev}_pos_{a}" for a in "xyz"] + [f"{dev}_rot_{a}" for a in order]
    quat = {"w": ROT_W, "x": 0.0, "y": ROT_Y, "z": 0.0}
    lines = [",".join(header)]
    for i in range(rows):
        cells = [str(i), str(10.0 * i)]
        for pos in ((0.0, 160.0, 0.0), (20.0 + i, 120.0, 30.0)):
            cells += [str(v) for v in pos] + [str(quat[a]) for a in order]
        lines.append(",".join(cells))
    if bad_cell is not None:
        lines[2] = lines[2].replace(str(ROT_W), bad_cell, 1)
    path = tmp_path / f"rec_{order}.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("order", ["xyzw", "wxyz", "zyxw"])
def test_quaternion_order_is_read_from_the_header(tmp_path, order):
    rec = load_vr_tracking_csv(write_csv(tmp_path, order))
    expected_pos, expected_quat = operator_from_unity(np.array([0.2, 1.2, 0.3]), np.array([ROT_W, 0.0, ROT_Y, 0.0]))
    np.testing.assert_allclose(rec.hands["right"].position_m[0], expected_pos, atol=1e-12)  # cm -> m, Unity -> op
    np.testing.assert_allclose(rec.hands["right"].quat_wxyz[0], expected_quat, atol=1e-12)
    np.testing.assert_allclose(rec.t_s, [0.0, 0.01, 0.02])
    assert "left" not in rec.hands


def test_malformed_csv_gives_clear_errors(tmp_path):
    with pytest.raises(ReplayError, match="does not exist"):
        load_vr_tracking_csv(tmp_path / "nope.csv")
    with pytest.raises(ReplayFormatError, match=r"line 3: column 'head_rot_w' = 'abc' is not a number"):
        load_vr_tracking_csv(write_csv(tmp_path, "wxyz", bad_cell="abc"))
    missing = tmp_path / "missing.csv"
    missing.write_text(
        "delta_time_ms,head_pos_x,head_pos_y,head_pos_z,head_rot_w,head_rot_x,head_rot_y\n0,1,2,3,1,0,0\n"
    )
    with pytest.raises(ReplayFormatError, match=r"\['head_rot_z'\] are missing"):
        load_vr_tracking_csv(missing)
    no_time = tmp_path / "no_time.csv"
    no_time.write_text("t,head_pos_x\n0,1\n")
    with pytest.raises(ReplayFormatError, match="no 'delta_time_ms' column"):
        load_vr_tracking_csv(no_time)


def test_playback_follows_recorded_timing_on_the_given_clock(tmp_path):
    clock = FakeClock()
    source = ReplaySource(load_vr_tracking_csv(write_csv(tmp_path, "xyzw")), clock=clock, squeeze=0.8, trigger=0.3)
    first = source.latest()
    assert first is not None and first.sequence == 0 and first.right is not None
    assert (first.right.squeeze, first.right.trigger) == (0.8, 0.3) and first.left is None
    assert source.latest() is first  # same sample until its time is up: the gate sees no new sample
    clock.t += 0.0105
    assert source.latest().sequence == 1
    clock.t += 1.0
    assert source.latest().sequence == 2 and source.finished


def test_gizmo_walks_toward_the_handle_and_is_thread_safe_state():
    gizmo = GizmoSource()
    start = gizmo.latest().right.grip.position_m
    gizmo.set_deadman("right", True)
    gizmo.set_hand_target("right", start + [0.1, 0, 0], np.array([1.0, 0, 0, 0]))
    f = gizmo.latest()
    assert f.right.squeeze == 1.0 and f.left.squeeze == 0.0
    np.testing.assert_allclose(f.right.grip.position_m - start, [0.02, 0, 0])
    for _ in range(10):
        f = gizmo.latest()
    np.testing.assert_allclose(f.right.grip.position_m - start, [0.1, 0, 0])


def test_real_bowling_session_drives_the_right_arm_within_limits(reference_dir):
    rec = load_vr_tracking_csv(reference_dir / "vr_tracking" / "liebers_labstudy21_bowling.csv")
    clock = FakeClock()
    source = ReplaySource(rec, clock=clock)
    with SimWorld("pick_and_place") as world:
        spec = world.description.arm("right")
        sent = []
        command = world.command

        def checked_command(cmd):
            sent.append(cmd)
            command(cmd)

        world.command = checked_command  # type: ignore[method-assign]
        loop = ControlLoop(world, source, IkRetargeter(), LoopConfig(sides=("right",)), clock=clock)
        statuses = []
        while not source.finished:
            statuses.append(loop.tick())
            clock.t += loop.period_s
    q = np.array([c.q_target_rad for c in sent])  # (N, 7)
    assert len(q) == len(statuses) > 500
    assert np.isfinite(q).all()
    assert (q >= spec.lower_rad).all() and (q <= spec.upper_rad).all()
    active = sum(s.arms["right"].status == "active" for s in statuses)
    assert active > 0.5 * len(statuses), {s.arms["right"].reason for s in statuses}
    assert not statuses[-1].estop
    assert np.abs(np.diff(q, axis=0)).max() <= spec.velocity_limit_rad_s.max() * loop.period_s + 1e-9
