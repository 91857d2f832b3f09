"""03 · A correspondence model from demonstrations: fit one on synthetic data, save it, drive the arm with it.

Purpose: the learned retargeter's life cycle in a few lines (data -> fit -> file -> retargeter -> robot).
Demonstrates: ``make_regressor``, ``save``/``load_regressor``, ``CorrespondenceRetargeter`` in a ``ControlLoop``,
and the held-out error on a person the model never saw. The data is SYNTHETIC (``synth correspondence``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from teleop_studio import ControlLoop, LoopConfig, SimWorld
from teleop_studio.data.dataset import from_generated, leave_one_out
from teleop_studio.data.synthetic_correspondence import generate_correspondence
from teleop_studio.models.correspondence import CorrespondenceRetargeter, load_regressor, make_regressor
from teleop_studio.operators.recorded import RecordedFramesSource


def main(kind: str = "svr-rbf", seconds_per_person: float = 20.0) -> None:
    data = generate_correspondence(n_demonstrators=3, seed=0, right_duration_s=(seconds_per_person,) * 2,
                                   left_duration_s=(seconds_per_person,) * 2)  # fmt: skip
    people = from_generated(data, "right")
    split = leave_one_out(people, people[-1].name)
    model = make_regressor(kind, "right").fit(split.train_inputs, split.train_targets_rad)
    rmse = np.sqrt(np.mean((model.predict_batch(split.test_inputs) - split.test_targets_rad) ** 2))
    print(f"{kind}: trained on {len(split.train_inputs)} samples; RMSE on unseen {split.held_out}: {rmse:.3f} rad")

    path = model.save(Path(tempfile.mkdtemp()) / f"{kind}_right.joblib")
    retargeter = CorrespondenceRetargeter({"right": load_regressor(path)}, name=kind)

    session = data.demonstrators[-1].sessions["right"]  # the unseen person's hands drive the simulated arm

    frames = [session.operator_frame(i, squeeze=(0.0, 1.0)) for i in range(400)]  # right deadman held
    clock = [0.0]
    with SimWorld("pick_and_place") as world:
        source = RecordedFramesSource(frames, clock=lambda: clock[0])
        loop = ControlLoop(world, source, retargeter, LoopConfig(rate_hz=120), clock=lambda: clock[0])
        errors = []
        for tick in range(int(frames[-1].t_s * 120)):
            clock[0] = tick / 120
            status = loop.tick()
            errors.append(np.abs(world.state().arms["right"].q_rad - session.q_rad[min(tick // 3, 399)]).mean())
        arm = status.arms["right"]
        print(f"arm {arm.status} ({arm.reason}); mean |q - trainer's q| over the last second "
              f"{np.mean(errors[-120:]):.3f} rad (model error on an unseen person, plus lag)")  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", default="svr-rbf")
    parser.add_argument("--seconds-per-person", type=float, default=20.0)
    args = parser.parse_args()
    main(args.kind, args.seconds_per_person)
