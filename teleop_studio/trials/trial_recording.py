"""An MCAP recording of one headless trial, in the console's format (``DemoWriter``), with the trial's events.

Headless trials run faster than real time on one thread, so the writer is used directly (no recorder
thread to fall behind): every operator frame, gate decision, command and robot state of the trial arm,
plus the referee's events (``trial.running``, ``trial.grasp``, ..., ``trial.outcome``) on the events channel.
Log times are the loop's simulated clock.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from teleop_studio.control.loop import ControlLoop
from teleop_studio.data.recording import DemoWriter, RecordingMetadata
from teleop_studio.robot.description import ARM_SIDES
from teleop_studio.sim.world import SimWorld
from teleop_studio.trials.trial import PickPlaceTrial
from teleop_studio.types import OperatorFrame

if TYPE_CHECKING:
    from teleop_studio.trials.runner import TrialSpec


class TrialRecorder:
    """Writes one trial; ``tick`` after each control tick, ``close`` at the end (writes the outcome)."""

    def __init__(self, writer: DemoWriter):
        self.writer = writer
        self._events_written = 0

    @classmethod
    def open(cls, path: Path, spec: TrialSpec, world: SimWorld) -> TrialRecorder:
        path.parent.mkdir(parents=True, exist_ok=True)
        metadata = RecordingMetadata(
            scene=world.scene.name,
            retargeter=spec.retargeter,
            seed=spec.seed,
            operator_id=spec.operator.name,
            params={
                "kind": "pick_and_place_trial",
                "trial_index": str(spec.trial_index),
                "order_index": str(spec.order_index),
                "time_limit_s": str(spec.time_limit_s),
                "operator": "simulated (teleop_studio.trials.simulated_operator); SYNTHETIC",
            },
        )
        names = {side: world.description.arm(side).joint_names for side in ARM_SIDES}
        return cls(DemoWriter(path, metadata, names))

    def tick(self, t_s: float, frame: OperatorFrame, loop: ControlLoop, trial: PickPlaceTrial) -> None:
        w = self.writer
        w.write_operator_frame(frame)
        for decision in loop.last_decisions().values():
            w.write_gate(decision, t_s)
            w.write_command(decision.command, t_s)
        w.write_robot_state(loop.robot_state(), t_s)
        self._write_events(t_s, trial)

    def close(self, t_s: float, trial: PickPlaceTrial) -> None:
        try:
            self._write_events(t_s, trial)
        finally:
            self.writer.close()

    def _write_events(self, t_s: float, trial: PickPlaceTrial) -> None:
        events = trial.events()
        for event in events[self._events_written :]:
            self.writer.write_event(f"trial.{event.name}", t_s, detail=event.detail, sim_time_s=f"{event.t_s:.4f}")
        self._events_written = len(events)
