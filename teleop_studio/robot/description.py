"""Where the real Baxter lives on disk, and what we need to know about it.

The ``example-robot-data`` package installs the URDF, meshes and SRDF as data files (under
``cmeel.prefix/share/example-robot-data``); it has no importable module, so we find the files through the
installed distribution's file list, falling back to the interpreter's data prefixes.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

from teleop_studio.errors import RobotDescriptionError

ArmSide = Literal["left", "right"]
ARM_SIDES: tuple[ArmSide, ...] = ("left", "right")
_PACKAGE_URI = "package://example-robot-data/robots/baxter_description/"
_RELATIVE_URDF = Path("example-robot-data/robots/baxter_description/urdf/baxter.urdf")


@dataclass(frozen=True)
class ArmSpec:
    """One Baxter arm: its 7 joints (shoulder to wrist), their limits and its frames."""

    side: ArmSide
    joint_names: tuple[str, ...]
    lower_rad: np.ndarray  # (7,)
    upper_rad: np.ndarray  # (7,)
    velocity_limit_rad_s: np.ndarray  # (7,)
    ee_link: str  # tool tip between the fingers, 0.1327 m past the gripper base
    hand_camera_link: str
    finger_joints: tuple[str, str]  # (driven, mimic); the mimic moves by -1 x the driven joint
    finger_open_m: float  # travel of the driven finger joint when fully open

    @property
    def neutral_rad(self) -> np.ndarray:
        """Baxter's 'untuck' pose: arms forward and bent, grippers above the table."""
        return np.array(_NEUTRAL_RAD[self.side])


_NEUTRAL_RAD: dict[ArmSide, tuple[float, ...]] = {
    "right": (0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50),
    "left": (-0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50),
}


@dataclass(frozen=True)
class BaxterDescription:
    """Paths to the installed Baxter files plus the parsed facts every other module needs."""

    source_urdf: Path  # as installed, with package:// mesh URIs
    urdf_path: Path  # our copy with absolute mesh paths (pybullet cannot resolve package://)
    srdf_path: Path
    mesh_root: Path
    arms: dict[ArmSide, ArmSpec]
    disabled_collision_pairs: tuple[tuple[str, str], ...]
    head_camera_link: str = "head_camera_link"
    base_link: str = "base"

    def arm(self, side: ArmSide) -> ArmSpec:
        if side not in self.arms:
            raise RobotDescriptionError(f"unknown arm {side!r}; choose one of {list(self.arms)}")
        return self.arms[side]


def baxter_urdf_candidates() -> list[Path]:
    """Where ``baxter.urdf`` may be, most specific first."""
    candidates: list[Path] = []
    extra = os.environ.get("TELEOP_STUDIO_BAXTER_URDF")
    if extra:
        candidates.append(Path(extra))
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        for file in dist.files or ():
            if str(file).endswith("baxter_description/urdf/baxter.urdf"):
                candidates.append(Path(str(dist.locate_file(file))))
    except importlib.metadata.PackageNotFoundError:
        pass
    prefixes = dict.fromkeys([sys.prefix, sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    for prefix in prefixes:
        for share in (Path(prefix) / "cmeel.prefix/share", Path(prefix) / "share"):
            candidates.append(share / _RELATIVE_URDF)
    return candidates


def find_baxter_urdf(candidates: list[Path] | None = None) -> Path:
    """Locate ``baxter.urdf`` installed by ``example-robot-data``; raise with the fix if missing."""
    candidates = baxter_urdf_candidates() if candidates is None else candidates
    for path in candidates:
        if path.is_file():
            return path.resolve()
    looked = ", ".join(str(c) for c in candidates[:4]) or "nowhere (no candidates)"
    raise RobotDescriptionError(
        "Baxter's URDF was not found: install the 'example-robot-data' package "
        "(pip install example-robot-data) or set TELEOP_STUDIO_BAXTER_URDF to the path of baxter.urdf. "
        f"Looked in: {looked}"
    )


def cache_dir() -> Path:
    """Where generated files (absolute-path URDF, simplified meshes) are cached; $TELEOP_STUDIO_CACHE overrides."""
    root = os.environ.get("TELEOP_STUDIO_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "teleop_studio"
    )
    path = Path(root)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        path = Path(tempfile.gettempdir()) / "teleop_studio"
        path.mkdir(parents=True, exist_ok=True)
    return path


def _write_absolute_urdf(source: Path, mesh_package_root: Path) -> Path:
    text = source.read_text()
    text = text.replace(_PACKAGE_URI, str(mesh_package_root) + "/")
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    target = cache_dir() / f"baxter_{digest}.urdf"
    if not target.exists():
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(target)  # atomic: parallel processes never read a half-written file
    return target


def _parse_disabled_pairs(srdf: Path) -> tuple[tuple[str, str], ...]:
    root = ET.parse(srdf).getroot()
    pairs = []
    for item in root.iter("disable_collisions"):
        a, b = item.get("link1"), item.get("link2")
        if a and b:
            pairs.append((a, b))
    return tuple(pairs)


def _parse_arm(root: ET.Element, side: ArmSide) -> ArmSpec:
    names = tuple(f"{side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    joints = {j.get("name"): j for j in root.findall("joint")}  # not <transmission>/<joint>
    lower, upper, vel = [], [], []
    for name in names:
        limit = joints[name].find("limit")
        if limit is None:
            raise RobotDescriptionError(f"joint {name} has no <limit> in the URDF")
        lower.append(float(limit.get("lower", "nan")))
        upper.append(float(limit.get("upper", "nan")))
        vel.append(float(limit.get("velocity", "nan")))
    prefix = side[0]
    driven = f"{prefix}_gripper_l_finger_joint"
    finger_limit = joints[driven].find("limit")
    assert finger_limit is not None
    return ArmSpec(
        side=side,
        joint_names=names,
        lower_rad=np.array(lower),
        upper_rad=np.array(upper),
        velocity_limit_rad_s=np.array(vel),
        ee_link=f"{side}_gripper",
        hand_camera_link=f"{side}_hand_camera_link",
        finger_joints=(driven, f"{prefix}_gripper_r_finger_joint"),
        finger_open_m=float(finger_limit.get("upper", "0.02")),
    )


@lru_cache(maxsize=1)
def load_baxter() -> BaxterDescription:
    """Find and parse the installed Baxter once per process."""
    source = find_baxter_urdf()
    package_root = source.parent.parent  # .../baxter_description
    srdf = package_root / "srdf" / "baxter_manipulation.srdf"
    if not srdf.is_file():
        raise RobotDescriptionError(f"Baxter's SRDF is missing at {srdf}; reinstall example-robot-data")
    root = ET.parse(source).getroot()
    return BaxterDescription(
        source_urdf=source,
        urdf_path=_write_absolute_urdf(source, package_root),
        srdf_path=srdf,
        mesh_root=package_root / "meshes",
        arms={side: _parse_arm(root, side) for side in ARM_SIDES},
        disabled_collision_pairs=_parse_disabled_pairs(srdf),
    )
