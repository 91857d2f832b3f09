"""``--executor ray``: trials as Ray tasks on a local Ray instance (the same code a cluster would run)."""

from __future__ import annotations

import pytest

from teleop_studio.trials.schedule import plan_trials, run_trials
from teleop_studio.trials.simulated_operator import make_operators

ray = pytest.importorskip("ray", reason="Ray is the optional 'ray' extra (pip install 'teleop-studio[ray]')")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    yield
    ray.shutdown()


@pytest.mark.slow
def test_ray_tasks_run_trials_and_return_them_in_plan_order(local_ray):
    specs = plan_trials(["constant"], make_operators(2, seed=0), 1, seed=3, time_limit_s=1.0)
    runs = run_trials(specs, "ray", workers=2)
    assert [r.spec for r in runs] == specs
    assert all(r.result.outcome == "timeout" and not r.result.success for r in runs)
    assert ray.is_initialized()  # an instance started by the caller is left running for them
