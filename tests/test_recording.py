"""Recording: MCAP round trip at the studio's rates, kill -9 recovery, disk failures, the background recorder."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from teleop_studio.control.safety_gate import GateCounters, GateDecision
from teleop_studio.data import (
    DemoReader,
    DemoWriter,
    Recorder,
    RecorderConfig,
    RecordingError,
    RecordingMetadata,
)
from teleop_studio.data import mcap_schemas as s
from teleop_studio.data.recording import fake_full_disk
from teleop_studio.geometry import matrix_from_quat_wxyz
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.types import ArmCommand, ArmState, ControllerInput, OperatorFrame, PointCloud, Pose, RobotState

JOINTS: dict[ArmSide, tuple[str, ...]] = {
    side: tuple(f"{side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")) for side in ARM_SIDES
}
META = RecordingMetadata(
    scene="pick_and_place", retargeter="ik", model_version="v0", seed=7, operator_id="op1", params={"note": "test"}
)
RATES_HZ = {"operator": 90.0, "control": 120.0, "cloud": 20.0, "wrist": 25.0}


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q)


def operator_frame(i: int, t_s: float, rng: np.random.Generator) -> OperatorFrame:
    hands = {}
    for side in ("left", "right"):
        joints = np.concatenate([rng.normal(size=(25, 3)), np.array([_unit(q) for q in rng.normal(size=(25, 4))])], 1)
        hands[side] = ControllerInput(
            Pose(rng.normal(size=3), _unit(rng.normal(size=4))),
            trigger=float(rng.random()),
            squeeze=float(rng.random()),
            buttons=(True, False, True),
            axes=(0.25, -0.5),
            hand_joints=joints if side == "left" else None,
        )
    return OperatorFrame(
        t_s=t_s, sequence=i, source="scripted", head=Pose(rng.normal(size=3), _unit(rng.normal(size=4))), **hands
    )


def robot_state(t_s: float, rng: np.random.Generator) -> RobotState:
    arms = {}
    for side in ("left", "right"):
        T = np.eye(4)
        T[:3, :3] = matrix_from_quat_wxyz(_unit(rng.normal(size=4)))
        T[:3, 3] = rng.normal(size=3)
        arms[side] = ArmState(
            q_rad=rng.normal(size=7),
            dq_rad_s=rng.normal(size=7),
            T_base_ee=T,
            gripper_opening_m=0.02,
            gripper_closed_cmd=side == "left",
            holding="cube" if side == "left" else None,
        )
    return RobotState(sim_time_s=t_s - 100.0, arms=arms)  # type: ignore[arg-type]


def gate(side: ArmSide, q: np.ndarray) -> GateDecision:
    cmd = ArmCommand(side=side, q_target_rad=q, gripper_closed=False)
    return GateDecision(
        side=side,
        status="active",
        reason="following the operator",
        command=cmd,
        counters=GateCounters(velocity_clamps=3),
    )


def cloud(n: int, rng: np.random.Generator) -> PointCloud:
    return PointCloud(rng.normal(size=(n, 3)).astype(np.float32), rng.integers(0, 255, (n, 3), dtype=np.uint8), 0.0)


def image(rng: np.random.Generator) -> np.ndarray:
    img = np.zeros((200, 320, 3), np.uint8)
    img[:, :, 0] = np.linspace(0, 255, 320, dtype=np.uint8)  # smooth, so JPEG stays close
    img[50:150, 100:200, 1] = int(rng.integers(0, 255))
    return img


def schedule(duration_s: float, t0_s: float = 1000.0) -> list[tuple[float, str]]:
    events = [(t0_s + k / hz, name) for name, hz in RATES_HZ.items() for k in range(int(round(duration_s * hz)))]
    return sorted(events)


def write_session(path: Path, duration_s: float, n_points: int, seed: int = 0) -> tuple[list[OperatorFrame], list]:
    """Simulated clock: writes as fast as it can, stamps at the target rates."""
    rng = np.random.default_rng(seed)
    frames, states = [], []
    with DemoWriter(path, META, JOINTS) as w:
        w.write_event("trial_start", 1000.0, trial=1)
        for i, (t, name) in enumerate(schedule(duration_s)):
            if name == "operator":
                frames.append(operator_frame(i, t, rng))
                w.write_operator_frame(frames[-1])
            elif name == "control":
                state = robot_state(t, rng)
                states.append(state)
                w.write_robot_state(state, t)
                for side in ("left", "right"):
                    w.write_command(ArmCommand(side, state.arms[side].q_rad, side == "left"), t)  # type: ignore[arg-type]
                    w.write_gate(gate(side, state.arms[side].q_rad), t)
            elif name == "cloud":
                w.write_cloud(cloud(n_points, rng), t)
            else:
                for side in ("left", "right"):
                    w.write_wrist_image(side, image(rng), t)  # type: ignore[arg-type]
    return frames, states


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float, list[OperatorFrame], list]:
    path = tmp_path_factory.mktemp("rec") / "session.mcap"
    duration_s = 30.0
    t0 = time.perf_counter()
    frames, states = write_session(path, duration_s, n_points=20_000)
    print(
        f"wrote {duration_s:.0f} s of streams in {time.perf_counter() - t0:.2f} s, {path.stat().st_size / 1e6:.1f} MB"
    )
    return path, duration_s, frames, states


def test_round_trip_counts_and_order(session) -> None:
    path, duration_s, _, _ = session
    with DemoReader(path) as r:
        summary = r.summary()
        assert summary.indexed and not summary.truncated
        expected = {s.HEAD_TOPIC: 90, s.OPERATOR_META_TOPIC: 90, s.CLOUD_TOPIC: 20, s.EVENTS_TOPIC: 1 / duration_s}
        for side in ("left", "right"):
            expected |= {
                s.operator_topics(side)["grip"]: 90,
                s.operator_topics(side)["buttons"]: 90,
                s.command_topic(side): 120,
                s.joint_states_topic(side): 120,
                s.ee_topic(side): 120,
                s.gripper_topic(side): 120,
                s.gate_topic(side): 120,
                s.wrist_topic(side): 25,
            }
        expected[s.operator_topics("left")["hand_joints"]] = 90
        assert set(summary.counts) == set(expected)
        for topic, hz in expected.items():
            assert abs(summary.counts[topic] - hz * duration_s) <= max(1, 0.02 * hz * duration_s), topic
            assert np.all(np.diff(summary.log_times_ns[topic]) > 0), f"{topic} log times not monotonic"
        meta = r.metadata()
        assert meta == META


def test_round_trip_values(session) -> None:
    path, _, frames, states = session
    with DemoReader(path) as r:
        back = r.operator_frames()
        assert len(back) == len(frames)
        for a, b in zip(frames[::97], back[::97]):
            assert (a.sequence, a.source) == (b.sequence, b.source)
            assert abs(a.t_s - b.t_s) < 1e-9
            np.testing.assert_allclose(b.head.position_m, a.head.position_m)
            np.testing.assert_allclose(b.head.quat_wxyz, a.head.quat_wxyz)
            for side in ("left", "right"):
                ca, cb = getattr(a, side), getattr(b, side)
                np.testing.assert_allclose(cb.grip.quat_wxyz, ca.grip.quat_wxyz)
                assert (cb.trigger, cb.squeeze, cb.buttons, cb.axes) == (ca.trigger, ca.squeeze, ca.buttons, ca.axes)
            assert a.left is not None and b.left is not None and b.right is not None
            np.testing.assert_allclose(np.asarray(b.left.hand_joints), np.asarray(a.left.hand_joints))
            assert b.right.hand_joints is None
        got_states = r.robot_states()
        assert len(got_states) == len(states)
        sa, sb = states[5], got_states[5].state
        assert sb.sim_time_s == sa.sim_time_s
        for side in ARM_SIDES:
            np.testing.assert_allclose(sb.arms[side].q_rad, sa.arms[side].q_rad)
            np.testing.assert_allclose(sb.arms[side].dq_rad_s, sa.arms[side].dq_rad_s)
            np.testing.assert_allclose(sb.arms[side].T_base_ee, sa.arms[side].T_base_ee, atol=1e-12)
            assert sb.arms[side].holding == sa.arms[side].holding
        cmds = r.commands("left")
        np.testing.assert_allclose(cmds[5].command.q_target_rad, sa.arms["left"].q_rad)
        assert cmds[5].command.gripper_closed and not r.commands("right")[5].command.gripper_closed
        g = r.gate_records("right")[0]
        assert g.status == "active" and g.counters["velocity_clamps"] == 3
        t_cloud, pc = next(r.clouds())
        assert pc.points_base_m.shape == (20_000, 3) and pc.colors_rgb.dtype == np.uint8
        img = next(r.wrist_images("left"))
        assert img.rgb.shape == (200, 320, 3) and img.rgb.dtype == np.uint8
        assert np.abs(img.rgb.astype(int) - image(np.random.default_rng(0)).astype(int))[:, :, 0].mean() < 4
        assert r.events()[0].name == "trial_start" and r.events()[0].fields == {"trial": "1"}


def test_cloud_values_round_trip(tmp_path: Path) -> None:
    pc = cloud(500, np.random.default_rng(3))
    with DemoWriter(tmp_path / "c.mcap", META, JOINTS) as w:
        w.write_cloud(pc, 1.0)
    with DemoReader(tmp_path / "c.mcap") as r:
        _, back = next(r.clouds())
    np.testing.assert_array_equal(back.points_base_m, pc.points_base_m)
    np.testing.assert_array_equal(back.colors_rgb, pc.colors_rgb)


CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from teleop_studio.data import Recorder, RecordingMetadata
    sys.path.insert(0, {tests!r})
    from test_recording import JOINTS, META, cloud, image, robot_state
    rng = np.random.default_rng(0)
    rec = Recorder(JOINTS)
    rec.start({path!r}, META)
    pc, img = cloud(20_000, rng), image(rng)
    seq, start = 0, time.monotonic()
    while True:
        t = time.monotonic()
        rec.offer_event("tick", t, seq=seq)
        rec.offer_robot_state(robot_state(t, rng), t)
        rec.offer_cloud(pc, t)
        rec.offer_wrist_image("left", img, t)
        print(seq, time.time(), flush=True)
        seq += 1
        time.sleep(max(0.0, start + seq / 120 - time.monotonic()))
    """
)


def test_kill_9_recovers_all_but_the_last_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    script = CHILD.format(tests=str(Path(__file__).parent), path=str(path))
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    kill_after_s = 2.5 + random.Random(1234).random() * 1.5
    lines: list[str] = []
    assert child.stdout is not None
    first = child.stdout.readline()  # the child is recording once it reports
    assert first, "the recording child died before its first sample"
    started = time.monotonic()
    lines.append(first)
    while time.monotonic() - started < kill_after_s:
        lines.append(child.stdout.readline())
    os.kill(child.pid, signal.SIGKILL)
    kill_wall = time.time()
    lines += child.stdout.read().splitlines()
    child.wait()
    reported = [(int(a), float(b)) for a, b in (ln.split() for ln in lines if ln.strip())]
    with DemoReader(path) as r:
        summary = r.summary()
        assert not summary.indexed and summary.truncated
        got = {int(e.fields["seq"]) for e in r.events()}
        assert len(r.robot_states()) > 0
    must_have = {seq for seq, wall in reported if wall < kill_wall - 1.0}
    assert len(must_have) > 150
    assert must_have <= got, f"lost {len(must_have - got)} messages older than 1 s"
    print(f"killed after {kill_after_s:.2f} s, recovered {summary.messages_recovered} messages")


def test_unwritable_path_raises_recording_error(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="does not exist"):
        DemoWriter(tmp_path / "missing" / "x.mcap", META, JOINTS)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: a read-only directory is still writable")
        with pytest.raises(RecordingError, match="not writable"):
            DemoWriter(ro / "x.mcap", META, JOINTS)
    finally:
        ro.chmod(0o700)


def test_full_disk_raises_recording_error(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    w = DemoWriter(tmp_path / "full.mcap", META, JOINTS, stream=fake_full_disk(200_000))
    with pytest.raises(RecordingError, match="disk is full"):
        for i in range(200):
            w.write_cloud(cloud(5_000, rng), float(i))
            w.write_operator_frame(operator_frame(i, float(i), rng))
        w.close()
    with pytest.raises(RecordingError, match="already failed"):
        w.write_event("x", 1.0)
    w.close()  # closes quietly: the failure was reported once


def test_recorder_survives_full_disk_and_never_blocks(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    rec = Recorder(JOINTS, RecorderConfig(queue_size=64))
    rec.start(tmp_path / "full.mcap", META, stream=fake_full_disk(300_000))
    pc = cloud(20_000, rng)
    worst = 0.0
    for i in range(400):
        t = 0.01 * i
        t0 = time.perf_counter()
        rec.offer_cloud(pc, t)
        rec.offer_operator_frame(operator_frame(i, t, rng))
        worst = max(worst, time.perf_counter() - t0)
    time.sleep(0.3)
    stats = rec.stop()
    assert stats.error is not None and "disk is full" in stats.error
    assert stats.messages_dropped > 0
    assert worst < 0.25, f"an offer blocked for {worst * 1e3:.1f} ms"  # a blocked offer waits forever


def test_recorder_decimates_and_writes(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    rec = Recorder(JOINTS)
    rec.start(tmp_path / "live.mcap", META)
    img = image(rng)
    for i in range(300):  # 3 s of 100 Hz offers on a simulated clock
        t = 10.0 + i / 100
        rec.offer_wrist_image("left", img, t)
        rec.offer_cloud(cloud(100, rng), t)
        rec.offer_operator_frame(operator_frame(i, t, rng))
    stats = rec.stop()
    assert stats.error is None and stats.messages_dropped == 0
    with DemoReader(tmp_path / "live.mcap") as r:
        counts = r.summary().counts
    # 25 Hz and 20 Hz over 3 s; the first sample may come half a period early (the decimator's slack).
    assert counts[s.wrist_topic("left")] in (75, 76) and counts[s.CLOUD_TOPIC] in (60, 61)
    assert counts[s.HEAD_TOPIC] == 300
    with pytest.raises(RecordingError, match="does not exist"):
        rec.start(tmp_path / "nope" / "x.mcap", META)
    assert not rec.recording


def test_writer_config_validation() -> None:
    from teleop_studio.data import WriterConfig

    with pytest.raises(RecordingError, match="flush_every_s"):
        WriterConfig(flush_every_s=2.0)


@pytest.mark.slow
def test_bench_record_smoke() -> None:
    from teleop_studio.bench.record import bench_record

    result = bench_record(duration_s=1.0)
    assert result["recorder_error"] == 0.0 and result["messages_dropped"] == 0.0
    assert result["loop_hz_with_recorder"] > 100 and result["record_bytes_per_s"] > 0
