"""``teleop-studio replay FILE``: a recorded session's operator drives the robot again, in the console."""

from __future__ import annotations

from teleop_studio.data import DemoReader
from teleop_studio.errors import TeleopError


def main_replay(cmd) -> None:  # cmd: cli.ReplayCommand
    from teleop_studio.models.registry import RETARGETERS
    from teleop_studio.operators.recorded import RecordedFramesSource
    from teleop_studio.serve import ServeConfig, serve

    reader = DemoReader(cmd.file)
    summary = reader.summary()
    meta = reader.metadata()
    state = "truncated, recovered by a linear scan" if summary.truncated else "complete"
    print(f"{cmd.file}: {summary.messages_recovered} messages ({state}); metadata {meta}")
    for topic, count in sorted(summary.counts.items()):
        print(f"  {topic:<36} {count}")
    if cmd.summary_only:
        return
    frames = reader.operator_frames()
    if not frames:
        raise TeleopError(f"{cmd.file} holds no operator frames to replay; record a session with an operator")
    scene = meta.scene
    source = RecordedFramesSource(frames, loop=cmd.loop)
    retargeter = meta.retargeter if meta.retargeter in RETARGETERS else ServeConfig.retargeter
    print(f"replaying through the {retargeter!r} retargeter (recorded with {meta.retargeter!r})")
    config = ServeConfig(
        scene=scene,  # type: ignore[arg-type]
        retargeter=retargeter,
        source="webxr",
        console_port=cmd.console_port,
        headset_port=cmd.headset_port,
        sensors=cmd.sensors,
        duration_s=cmd.duration_s,
    )
    serve(config, extra_sources={"replay": source}, initial_source="replay")
