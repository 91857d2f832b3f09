import numpy as np
import pytest

from teleop_studio import TeleopError
from teleop_studio.operators.recorded import RecordedFramesSource
from teleop_studio.types import ControllerInput, OperatorFrame, Pose


def _frames(n: int, rate_hz: float = 50.0) -> list[OperatorFrame]:
    head = Pose(np.array([0.0, 0.0, 1.6]), np.array([1.0, 0, 0, 0]))
    return [
        OperatorFrame(
            t_s=10.0 + i / rate_hz,
            sequence=i,
            source="webxr",
            head=head,
            right=ControllerInput(Pose(np.array([0.3 + 0.001 * i, 0, 1.1]), np.array([1.0, 0, 0, 0])), 0.0, 1.0),
        )
        for i in range(n)
    ]


def test_plays_at_recorded_timing_and_restamps():
    t = [100.0]
    src = RecordedFramesSource(_frames(50), clock=lambda: t[0])
    assert src.latest().sequence == 0
    t[0] += 0.5
    frame = src.latest()
    assert frame.sequence == 25 and frame.t_s == pytest.approx(100.5) and frame.source == "replay"
    assert frame.right.squeeze == 1.0  # buttons come from the recording
    t[0] += 0.001
    assert src.latest() is frame  # same sample, same stamp: it ages like a live stream
    t[0] += 10.0
    assert src.latest().sequence == 49  # not looping: holds the last sample (and goes stale)


def test_loops_and_refuses_empty_or_disordered():
    t = [0.0]
    src = RecordedFramesSource(_frames(10), clock=lambda: t[0], loop=True)
    src.latest()
    t[0] = 0.2 + 0.01  # one period past the end
    assert src.latest().sequence == 0
    with pytest.raises(TeleopError):
        RecordedFramesSource([])
    with pytest.raises(TeleopError):
        RecordedFramesSource(list(reversed(_frames(3))))
