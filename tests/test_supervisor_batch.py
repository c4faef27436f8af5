"""The batched supervisor (``smgym.supervisor.BatchSupervisor``, one compiled call for B robots) against B scalar
``SlidingModeSupervisor`` samples fed the same inputs: random constraint values, gradients and commands that keep
rows active, the guard armed and the blocking count running, in task mode (B = I - J^+ J per robot, one robot's
J rank-deficient so that its projector comes from the resolver's SVD) and in joint mode."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smgym import scenario
from smgym.resolution import NullSpace
from smgym.supervisor import SlidingModeSupervisor
from smgym.supervisor.batch import BatchSupervisor, supports
from smgym.supervisor.kernels import STOPS

ROBOTS = 5


def _inputs(rng, N, n, m):
    sigma = rng.uniform(-0.02, 0.01, (ROBOTS, N))  # near the boundary: rows switch in and out
    grad = rng.normal(0.0, 1.0, (ROBOTS, N, n))
    dsdt = rng.normal(0.0, 0.05, (ROBOTS, N))
    J = rng.normal(0.0, 1.0, (ROBOTS, m, n))
    J[2, 1] = 1e-7 * J[2, 0]  # robot 2: numerically rank-deficient, its B from the SVD
    cmd = rng.normal(0.0, 0.5, (ROBOTS, n))
    return sigma, grad, dsdt, J, cmd


@pytest.mark.parametrize("mode", ["task", "joint"])
def test_the_batch_takes_every_robot_s_sample_as_the_scalar_supervisor(mode):
    sc = scenario.load("planar6r-reach")
    p = dataclasses.replace(sc.supervisor, block_violation=1.0, report_bound=False, alpha_ar=20.0)
    assert supports(p) is None
    N, n, m = sc.constraints.size, sc.robot.n, sc.task.m
    batch = BatchSupervisor(sc.constraints.K, n, ROBOTS, p, resolver=sc.resolver if mode == "task" else None)
    one = [SlidingModeSupervisor(sc.constraints.K, n, p) for _ in range(ROBOTS)]
    null = NullSpace(sc.resolver)
    rng = np.random.default_rng(0)
    active = stops = 0
    for k in range(300):
        sigma, grad, dsdt, J, cmd = _inputs(rng, N, n, m)
        if k == 0:  # start inside every constraint (the scalar supervisor checks the first state)
            sigma = -np.abs(sigma) - 1e-3
        qdot = batch.step(sigma, grad, dsdt, J if mode == "task" else None, cmd)
        for r, s in enumerate(one):
            null.update(J[r])
            B = null if mode == "task" else np.eye(n)
            want = s.step(sigma[r], grad[r], dsdt[r], B, cmd[r])
            np.testing.assert_allclose(qdot[r], want, rtol=0, atol=1e-12, err_msg=f"sample {k}, robot {r}")
            assert batch.time_scale[r] == pytest.approx(s.time_scale, abs=1e-15)
            np.testing.assert_array_equal(batch.active[r], s.info.active)
            assert STOPS[batch.stop[r]] == s.info.blocked
            np.testing.assert_allclose(batch.b_sm[r], s.b_sm, atol=1e-12)
            np.testing.assert_allclose(batch.phi[r], s.info.phi, atol=1e-12)
            active += int(s.info.active.any())
            stops += s.info.blocked is not None
    # rows active and blocks in the run: measured 1,500 active robot-samples of 1,500 and 766 stops (task mode)
    assert active >= 500 and stops >= 250, (active, stops)


def test_settings_without_a_batched_form_are_named():
    sc = scenario.load("planar6r-reach")
    for change, word in (({"law": "pinv"}, "law='pinv'"), ({"non_transversal": "yield"}, "yield")):
        p = dataclasses.replace(sc.supervisor, **change)
        assert word in supports(p)
        with pytest.raises(ValueError, match=word):
            BatchSupervisor(sc.constraints.K, sc.robot.n, 2, p)
