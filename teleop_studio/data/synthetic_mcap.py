"""Synthetic correspondence sessions in the console's own MCAP format, and MCAP sessions back to arrays.

A synthetic session is written exactly as a console recording would be: operator frames (headset and both
controllers, no buttons) and robot joint states at the generator's 40 Hz, the moved arm from the trainer,
the other arm resting at neutral. The generator's parameters, the demonstrator's body and the moved arm go
into the metadata, so a training run can always say which data it saw. Writing is deterministic: the log
times come from the session's own clock and nothing reads the wall clock, so the same seed gives the same bytes.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from teleop_studio.data.dataset import DatasetError, DemonstratorArrays, preprocess
from teleop_studio.data.reading import DemoReader
from teleop_studio.data.recording import DemoWriter, RecordingMetadata, WriterConfig
from teleop_studio.data.synthetic_correspondence import ArmSession, CorrespondenceData, Demonstrator, GeneratorParams
from teleop_studio.robot.description import ARM_SIDES, load_baxter
from teleop_studio.robot.kinematics import arm_kinematics
from teleop_studio.types import ArmState, RobotState

SYNTHETIC_SCENE = "correspondence_synthetic"
_T0_S = 1.0  # sessions start at 1 s on their own clock (log time 0 is reserved by some viewers)


def write_session_mcap(demonstrator: Demonstrator, session: ArmSession, params: GeneratorParams, path: Path) -> Path:
    """One demonstrator's one-arm session -> ``path`` (an MCAP file the console's reader opens)."""
    description = load_baxter()
    moved = session.side
    q = session.q_rad  # (T, 7)
    T_base_ee = arm_kinematics(moved).forward(q)  # (T, 4, 4)
    dq = np.gradient(q, session.t_s, axis=0)  # (T, 7)
    rest = {s: description.arm(s).neutral_rad for s in ARM_SIDES if s != moved}
    T_rest = {s: arm_kinematics(s).forward(q_rest) for s, q_rest in rest.items()}
    metadata = RecordingMetadata(
        scene=SYNTHETIC_SCENE,
        retargeter="trainer",
        seed=params.seed,
        operator_id=demonstrator.name,
        params={
            "moved_arm": moved,
            "generator": params.to_json(),
            "body": json.dumps(asdict(demonstrator.body)),
            "elbow_habit": json.dumps(asdict(demonstrator.habit)),
            "trainer": json.dumps(asdict(session.trainer)),
            "synthetic": "true",
        },
    )
    joint_names = {s: description.arm(s).joint_names for s in ARM_SIDES}
    with DemoWriter(path, metadata, joint_names, WriterConfig(compression="zstd", flush_every_s=None)) as writer:
        for i, t in enumerate(session.t_s):
            t_s = _T0_S + float(t)
            writer.write_operator_frame(session.operator_frame(i, t_offset_s=_T0_S))
            arms = {moved: ArmState(q[i], dq[i], T_base_ee[i], 0.02, False, None)}
            for s, q_rest in rest.items():
                arms[s] = ArmState(q_rest, np.zeros(7), T_rest[s], 0.02, False, None)
            writer.write_robot_state(RobotState(sim_time_s=float(t), arms=arms), t_s)  # type: ignore[arg-type]
    return path


def write_dataset_mcap(data: CorrespondenceData, out_dir: Path) -> list[Path]:
    """Every demonstrator's sessions -> ``out_dir/<demonstrator>_<arm>.mcap``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for demonstrator in data.demonstrators:
        for side, session in sorted(demonstrator.sessions.items()):
            paths.append(
                write_session_mcap(demonstrator, session, data.params, out_dir / f"{demonstrator.name}_{side}.mcap")
            )
    return paths


def load_session_mcap(path: Path, side: str | None = None) -> DemonstratorArrays:
    """A recorded or synthetic session -> training arrays for the moved arm (the seed's preprocessing).

    ``side`` defaults to the ``moved_arm`` in the metadata; recordings without it need ``side``.
    """
    if not Path(path).is_file():
        raise DatasetError(f"{path} does not exist; record or generate the session first")
    reader = DemoReader(path)
    meta = reader.metadata()
    side = side or meta.params.get("moved_arm")
    if side not in ARM_SIDES:
        raise DatasetError(f"{path}: say which arm was moved (side='left'/'right'); the metadata does not")
    frames = reader.operator_frames()
    states = {round(ts.t_s, 6): ts.state for ts in reader.robot_states()}
    if not frames:
        raise DatasetError(f"{path}: no operator frames (/operator/*); was an operator connected while recording?")
    if not states:
        raise DatasetError(f"{path}: no robot joint states (/robot/*/joint_states); the recording is incomplete")
    rows = [(f, states.get(round(f.t_s, 6))) for f in frames]
    paired = [(f, st) for f, st in rows if st is not None and f.left is not None and f.right is not None]
    if not paired:
        raise DatasetError(f"{path}: no operator frame has a robot state at the same time and both controllers")

    def poses(get) -> np.ndarray:
        return np.array([np.concatenate([get(f).position_m, get(f).quat_wxyz]) for f, _ in paired])  # (T, 7)

    headset = poses(lambda f: f.head)
    left = poses(lambda f: f.left.grip)
    right = poses(lambda f: f.right.grip)
    q = np.array([st.arms[side].q_rad for _, st in paired])  # type: ignore[index]
    return preprocess(meta.operator_id or Path(path).stem, side, headset, left, right, q)


def load_mcap_directory(directory: Path, side: str) -> list[DemonstratorArrays]:
    """All ``*.mcap`` sessions of ``side`` in a directory, one DemonstratorArrays per demonstrator."""
    paths = sorted(Path(directory).glob(f"*_{side}.mcap")) or sorted(Path(directory).glob("*.mcap"))
    if not paths:
        raise DatasetError(f"no .mcap sessions in {directory}; run `teleop-studio synth correspondence --out DIR`")
    sessions = [load_session_mcap(p) for p in paths]
    sessions = [d for d in sessions if d.side == side]
    if not sessions:
        raise DatasetError(f"no {side}-arm sessions in {directory}")
    return sessions
