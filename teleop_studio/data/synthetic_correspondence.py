"""A whole synthetic Vive-Baxter correspondence dataset, in the shape of the paper's collection.

Per demonstrator and per arm: the demonstrator moves that hand slowly in random directions from a
common neutral pose while the other hand and the head stay roughly still, and a trainer moves Baxter's
arm to follow. Recorded at ``rate_hz``: headset and both controllers (tracked, with noise and glitches)
and the 7 joints of the moved arm.

Pose arrays are (T, 7): position xyz in metres in the operator frame (x forward, y left, z up), then the
unit quaternion **wxyz** (as in ``teleop_studio.types``), w >= 0.

The paper reports 3-5 minutes per arm but also 44,941 right and 36,155 left samples at 40 Hz from 11
people, i.e. ~1.7 and ~1.4 minutes of 40 Hz data per person; the defaults match the sample counts.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from teleop_studio.data import synthetic_humans as humans
from teleop_studio.data import synthetic_trainer as trainer_model
from teleop_studio.errors import TeleopError
from teleop_studio.robot.description import load_baxter
from teleop_studio.types import ControllerInput, OperatorFrame, Pose

SIDES: tuple[humans.Side, ...] = ("right", "left")


class GeneratorConfigError(TeleopError, ValueError):
    """The synthetic-data generator was configured with impossible values."""


@dataclass(frozen=True)
class GeneratorParams:
    n_demonstrators: int = 11
    seed: int = 0
    rate_hz: float = 40.0
    right_duration_s: tuple[float, float] = (82.0, 122.0)  # mean 102 s -> ~44,900 samples over 11 people
    left_duration_s: tuple[float, float] = (66.0, 98.0)  # mean 82 s -> ~36,100
    ik_rate_hz: float = 10.0  # the trainer's IK runs on a subsampled track, splined back to rate_hz
    style: humans.MotionStyle = field(default_factory=humans.MotionStyle)
    noise: humans.TrackingNoise = field(default_factory=humans.TrackingNoise)

    def __post_init__(self) -> None:
        if self.n_demonstrators < 1:
            raise GeneratorConfigError(f"n_demonstrators={self.n_demonstrators}: ask for at least 1 demonstrator")
        if not 1.0 <= self.rate_hz <= 1000.0 or not 0.5 <= self.ik_rate_hz <= self.rate_hz:
            raise GeneratorConfigError(
                f"rate_hz={self.rate_hz}, ik_rate_hz={self.ik_rate_hz}: use 1 <= rate_hz <= 1000 and "
                "0.5 <= ik_rate_hz <= rate_hz"
            )
        for name in ("right_duration_s", "left_duration_s"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise GeneratorConfigError(f"{name}=({lo}, {hi}): give a (min, max) range with 0 < min <= max")

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


@dataclass(frozen=True)
class ArmSession:
    """One recording: the ``side`` hand moved, Baxter's ``side`` arm followed. All arrays have T rows."""

    side: humans.Side
    t_s: np.ndarray  # (T,)
    headset: np.ndarray  # (T, 7)
    left_controller: np.ndarray  # (T, 7)
    right_controller: np.ndarray  # (T, 7)
    q_rad: np.ndarray  # (T, 7) Baxter's moved arm, ArmSpec.joint_names order
    trainer: trainer_model.TrainerModel

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name in ("headset", "left_controller", "right_controller", "q_rad"):
            assert getattr(self, name).shape == (n, 7), (name, getattr(self, name).shape)

    def operator_frame(
        self, i: int, squeeze: tuple[float, float] = (0.0, 0.0), t_offset_s: float = 0.0
    ) -> OperatorFrame:
        """Sample ``i`` as the operator frame a live source would give (buttons released; ``squeeze`` is
        (left, right), e.g. (0, 1) to hold the right deadman); the one place session rows become frames."""

        def pose(row: np.ndarray) -> Pose:
            return Pose(np.array(row[:3], dtype=np.float64), np.array(row[3:], dtype=np.float64))

        return OperatorFrame(
            t_s=t_offset_s + float(self.t_s[i]),
            sequence=i,
            source="scripted",
            head=pose(self.headset[i]),
            left=ControllerInput(pose(self.left_controller[i]), trigger=0.0, squeeze=squeeze[0]),
            right=ControllerInput(pose(self.right_controller[i]), trigger=0.0, squeeze=squeeze[1]),
        )


@dataclass(frozen=True)
class Demonstrator:
    index: int
    body: humans.BodyModel
    habit: humans.ElbowHabit
    sessions: dict[humans.Side, ArmSession]

    @property
    def name(self) -> str:
        return f"demonstrator_{self.index:02d}"


@dataclass(frozen=True)
class CorrespondenceData:
    params: GeneratorParams
    demonstrators: tuple[Demonstrator, ...]

    def sample_count(self, side: humans.Side) -> int:
        return sum(len(d.sessions[side].t_s) for d in self.demonstrators)


def generate_correspondence(
    n_demonstrators: int = 11,
    seed: int = 0,
    rate_hz: float = 40.0,
    right_duration_s: tuple[float, float] = (82.0, 122.0),
    left_duration_s: tuple[float, float] = (66.0, 98.0),
    ik_rate_hz: float = 10.0,
) -> CorrespondenceData:
    """Generate the dataset; same arguments -> identical arrays. Demonstrator i depends only on (seed, i)."""
    params = GeneratorParams(
        n_demonstrators=n_demonstrators,
        seed=seed,
        rate_hz=rate_hz,
        right_duration_s=right_duration_s,
        left_duration_s=left_duration_s,
        ik_rate_hz=ik_rate_hz,
    )
    return generate_from_params(params)


def generate_from_params(params: GeneratorParams) -> CorrespondenceData:
    description = load_baxter()
    kins = {side: trainer_model.ArmPointKinematics(description, description.arm(side)) for side in SIDES}
    demonstrators = tuple(_demonstrator(params, i, kins) for i in range(params.n_demonstrators))
    return CorrespondenceData(params=params, demonstrators=demonstrators)


def _demonstrator(
    params: GeneratorParams, index: int, kins: dict[humans.Side, trainer_model.ArmPointKinematics]
) -> Demonstrator:
    rng = np.random.default_rng([params.seed, index])
    body = humans.sample_body(rng)
    habit = humans.sample_elbow_habit(rng)
    sessions = {side: _session(params, rng, body, habit, side, kins[side]) for side in SIDES}
    return Demonstrator(index=index, body=body, habit=habit, sessions=sessions)


def _session(
    params: GeneratorParams,
    rng: np.random.Generator,
    body: humans.BodyModel,
    habit: humans.ElbowHabit,
    moved: humans.Side,
    kin: trainer_model.ArmPointKinematics,
) -> ArmSession:
    rate, style = params.rate_hz, params.style
    duration = rng.uniform(*(params.right_duration_s if moved == "right" else params.left_duration_s))
    n = int(round(duration * rate))
    torso = style.torso_sway_m * humans.smooth_noise(rng, n, 3, rate, 4.0)  # (n, 3)
    moving_path = humans.moving_hand_path(rng, body, moved, body.shoulder_m(moved), n, rate, style)
    postures, grips = {}, {}
    for side in SIDES:
        shoulder = body.shoulder_m(side) + torso  # (n, 3)
        if side == moved:
            wrist = moving_path + 0.5 * torso
            wobble = habit.wrist_wobble_rad
        else:
            drift = style.idle_hand_drift_m * humans.smooth_noise(rng, n, 3, rate, 5.0)
            wrist = humans.neutral_wrist_m(body, side, body.shoulder_m(side)) + torso + drift
            wobble = 0.3 * habit.wrist_wobble_rad
        angles = wobble * humans.smooth_noise(rng, n, 3, rate, 2.5)  # (n, 3)
        angles -= angles[:1]  # both hands start at the common neutral orientation
        postures[side] = humans.arm_posture(body, habit, side, shoulder, wrist, angles)
        position, quat = humans.grip_pose(postures[side], body)
        grips[side] = humans.tracked(rng, position, quat, rate, params.noise)
    head_position, head_quat = humans.head_pose(rng, body, torso, postures[moved].wrist_m, rate, style)
    headset_noise = humans.TrackingNoise(position_std_m=0.5 * params.noise.position_std_m, glitch_rate_hz=0.0)
    headset = humans.tracked(rng, head_position, head_quat, rate, headset_noise)
    trainer = trainer_model.sample_trainer(rng)
    q = trainer_model.follow(postures[moved], kin, trainer, rate, rng, params.ik_rate_hz)
    return ArmSession(
        side=moved,
        t_s=np.arange(n) / rate,
        headset=headset,
        left_controller=grips["left"],
        right_controller=grips["right"],
        q_rad=q,
        trainer=trainer,
    )


def save_demonstrator_npz(demonstrator: Demonstrator, params: GeneratorParams, directory: Path) -> Path:
    """One compressed ``<name>.npz`` holding both arms' arrays (``<side>_<field>``) and JSON metadata."""
    directory.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for side, session in demonstrator.sessions.items():
        for name in ("t_s", "headset", "left_controller", "right_controller", "q_rad"):
            arrays[f"{side}_{name}"] = getattr(session, name)
    metadata = {
        "demonstrator": demonstrator.name,
        "index": demonstrator.index,
        "quaternion_order": "wxyz",
        "frame": "operator (x forward, y left, z up, metres)",
        "body": asdict(demonstrator.body),
        "elbow_habit": asdict(demonstrator.habit),
        "trainers": {side: asdict(s.trainer) for side, s in demonstrator.sessions.items()},
        "generator": json.loads(params.to_json()),
    }
    path = directory / f"{demonstrator.name}.npz"
    payload: dict[str, np.ndarray] = {"metadata_json": np.array(json.dumps(metadata)), **arrays}
    np.savez_compressed(path, **payload)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool
    return path
