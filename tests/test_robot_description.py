from pathlib import Path

import numpy as np
import pytest

from teleop_studio import RobotDescriptionError
from teleop_studio.robot import find_baxter_urdf, load_baxter


def test_finds_installed_baxter():
    d = load_baxter()
    assert d.source_urdf.name == "baxter.urdf" and d.urdf_path.is_file()
    assert "package://" not in d.urdf_path.read_text()
    assert len(d.disabled_collision_pairs) > 300
    for side in ("left", "right"):
        arm = d.arm(side)
        assert len(arm.joint_names) == 7 and arm.ee_link == f"{side}_gripper"
        assert np.all(arm.lower_rad < arm.upper_rad) and np.all(arm.velocity_limit_rad_s > 0)
        assert np.all((arm.neutral_rad >= arm.lower_rad) & (arm.neutral_rad <= arm.upper_rad))


def test_missing_description_names_the_fix(tmp_path: Path):
    with pytest.raises(RobotDescriptionError, match="example-robot-data"):
        find_baxter_urdf([tmp_path / "nowhere" / "baxter.urdf"])


def test_unknown_arm_lists_choices():
    with pytest.raises(RobotDescriptionError, match="left"):
        load_baxter().arm("middle")  # type: ignore[arg-type]
