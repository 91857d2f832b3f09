"""A 30-second studio session recorded to MCAP and read back (the demonstrations issue's round trip),
then replayed: the recorded operator drives the simulated robot again."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from teleop_studio.bench.loop import produce_synthetic_frames
from teleop_studio.control.loop import ControlLoop, LoopConfig
from teleop_studio.data import DemoReader
from teleop_studio.models.registry import make_retargeter
from teleop_studio.operators.recorded import RecordedFramesSource
from teleop_studio.operators.source import SlotSource
from teleop_studio.serve import RECORDED_CLOUD_POINTS, ServeConfig, Studio
from teleop_studio.sim.world import SimWorld

SESSION_S = 30.0
RATES_HZ = {
    "/operator/head": 90.0,
    "/operator/right/grip": 90.0,
    "/robot/right/command": 120.0,
    "/robot/left/command": 120.0,
    "/robot/right/joint_states": 120.0,
    "/gate/right": 120.0,
    "/sensors/head/cloud": 20.0,
    "/sensors/left_wrist/image": 25.0,
    "/sensors/right_wrist/image": 25.0,
}


PRODUCED: dict[str, float] = {}  # what the sources actually produced during the session, per topic


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("session") / "session.mcap"
    studio = Studio(ServeConfig(source="webxr", console_port=0, headset_port=0, sensors=True))
    synthetic, stop = SlotSource("synthetic"), threading.Event()
    studio.add_source("synthetic", synthetic)
    studio.loop.request_source(synthetic)
    producer = threading.Thread(target=produce_synthetic_frames, args=(synthetic, 90.0, stop), daemon=True)
    try:
        studio.start()
        producer.start()
        time.sleep(2.0)  # sensors and loop warm
        assert studio.rig is not None
        ticks0, frames0, inputs0 = studio.loop.status().tick, studio.rig.frame_counts(), synthetic.slot.writes
        studio.start_recording(path, operator_id="synthetic-operator")
        time.sleep(SESSION_S)
        stats = studio.stop_recording()
        ticks1, frames1, inputs1 = studio.loop.status().tick, studio.rig.frame_counts(), synthetic.slot.writes
        PRODUCED.update({"ticks": ticks1 - ticks0, "operator": inputs1 - inputs0, "head": frames1[0] - frames0[0]})
        PRODUCED["wrist"] = frames1[1] - frames0[1]
        assert stats.messages_dropped == 0, stats
    finally:
        stop.set()
        studio.close()
    return path


@pytest.mark.slow
def test_every_stream_is_there_at_its_rate_in_time_order(recording: Path) -> None:
    """Counts are within 2 % of what the sources produced (the decimated cloud: at most what the camera made,
    with nothing dropped): the recorder loses nothing. Whether the sources
    reach their nominal rates is a speed target and lives in `teleop-studio bench record`; here each stream
    only has to be alive (at least half its rate, so a loaded CI machine does not fail a correctness test)."""
    reader = DemoReader(recording)
    summary = reader.summary()
    assert summary.indexed and not summary.truncated
    produced = {
        "/operator/head": PRODUCED["operator"],
        "/operator/right/grip": PRODUCED["operator"],
        "/robot/right/command": PRODUCED["ticks"],
        "/robot/left/command": PRODUCED["ticks"],
        "/robot/right/joint_states": PRODUCED["ticks"],
        "/gate/right": PRODUCED["ticks"],
        "/sensors/head/cloud": PRODUCED["head"],  # decimated to <= 20 Hz by the recorder: checked below
        "/sensors/left_wrist/image": PRODUCED["wrist"],
        "/sensors/right_wrist/image": PRODUCED["wrist"],
    }
    for topic, rate in RATES_HZ.items():
        count, made = summary.counts.get(topic, 0), produced[topic]
        if topic == "/sensors/head/cloud":  # kept at most every 50 ms, so the count depends on the frame timing;
            assert count <= made, f"{topic}: recorded {count} > {made} produced"  # losses: messages_dropped == 0
        else:
            assert abs(count - made) <= 0.02 * made, f"{topic}: recorded {count} of {made:.0f} produced"
        assert count >= 0.5 * rate * SESSION_S, f"{topic}: only {count / SESSION_S:.1f} Hz recorded"
        t = summary.log_times_ns[topic]
        assert np.all(np.diff(t) > 0), f"{topic} timestamps are not monotonic"
    meta = reader.metadata()
    assert meta.scene == "pick_and_place" and meta.operator_id == "synthetic-operator"


@pytest.mark.slow
def test_images_decode_and_the_cloud_has_the_recorded_point_count(recording: Path) -> None:
    reader = DemoReader(recording)
    image = next(iter(reader.wrist_images("right")))
    assert image.rgb.shape == (200, 320, 3) and image.rgb.std() > 5
    t_s, cloud = next(iter(reader.clouds()))
    assert RECORDED_CLOUD_POINTS // 2 <= len(cloud.points_base_m) <= RECORDED_CLOUD_POINTS  # every k-th point
    assert np.isfinite(cloud.points_base_m).all()
    assert np.median(cloud.points_base_m[:, 2]) == pytest.approx(-0.176, abs=0.1)  # mostly the table top


@pytest.mark.slow
def test_replay_drives_the_robot_again(recording: Path) -> None:
    frames = DemoReader(recording).operator_frames()
    assert len(frames) > 2000
    clock = [0.0]
    with SimWorld("pick_and_place") as world:
        start = world.state().arms["right"].T_base_ee[:3, 3].copy()
        loop = ControlLoop(
            world, RecordedFramesSource(frames, clock=lambda: clock[0]), make_retargeter("ik"), clock=lambda: clock[0],
            config=LoopConfig(rate_hz=120.0),
        )  # fmt: skip
        path = []
        for tick in range(3 * 120):
            clock[0] = tick / 120
            status = loop.tick()
            path.append(world.state().arms["right"].T_base_ee[:3, 3] - start)
        assert status.arms["right"].status == "active", status.arms["right"].reason
        assert np.ptp(np.array(path), axis=0).max() > 0.03  # the recorded hand circles 5 cm: the gripper follows
