"""The batched supervisor (``smgym.supervisor.BatchSupervisor``, one compiled call for B robots) against B scalar
``SlidingModeSupervisor`` samples fed the same inputs: random constraint values, gradients and commands with none, one
or several rows active, held for a while and then new each sample, so that every stop occurs (non-transversal,
repeated, and the guard's violation when it is armed), in task mode (B = I - J^+ J per robot, one robot's J
rank-deficient so that its projector comes from the resolver's SVD) and in joint mode."""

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
    sigma = rng.uniform(-0.3, -0.1, (ROBOTS, N))
    near = rng.random((ROBOTS, N)) < rng.uniform(0.0, 0.4, (ROBOTS, 1))  # 0 to 40 % of the rows near the boundary:
    sigma[near] = rng.uniform(-0.02, 0.01, near.sum())  # none, one or several active, switching in and out
    grad = rng.normal(0.0, 1.0, (ROBOTS, N, n))
    dsdt = rng.normal(0.0, 0.05, (ROBOTS, N))
    J = rng.normal(0.0, 1.0, (ROBOTS, m, n))
    J[2, 1] = 1e-7 * J[2, 0]  # robot 2: numerically rank-deficient, its B from the SVD
    grad[3, 0] = 0.0  # robot 3: row 0 fails eq. (44) (nothing moves it): the non-transversal block
    sigma[3, 0], dsdt[3, 0] = 0.02, 0.5
    sigma[4, 1] = 0.5  # robot 4: far out while the inputs are held (without the guard: the repeated block)
    cmd = rng.normal(0.0, 0.5, (ROBOTS, n))
    return sigma, grad, dsdt, J, cmd


@pytest.mark.parametrize("guard", [1.0, None], ids=["guard", "no-guard"])
@pytest.mark.parametrize("mode", ["task", "joint"])
def test_the_batch_takes_every_robot_s_sample_as_the_scalar_supervisor(mode, guard):
    sc = scenario.load("planar6r-reach")
    p = dataclasses.replace(sc.supervisor, block_violation=guard, report_bound=False, alpha_ar=20.0)
    assert supports(p) is None
    N, n, m = sc.constraints.size, sc.robot.n, sc.task.m
    batch = BatchSupervisor(sc.constraints.K, n, ROBOTS, p, resolver=sc.resolver if mode == "task" else None)
    one = [SlidingModeSupervisor(sc.constraints.K, n, p) for _ in range(ROBOTS)]
    null = NullSpace(sc.resolver)
    rng = np.random.default_rng(0)
    active, stops = 0, {}
    for k in range(300):
        if k % 120 == 0 or k >= 240:  # held for 120 samples twice (repeated activity blocks), then new each sample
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
            stops[s.info.blocked] = stops.get(s.info.blocked, 0) + 1
    # rows active and every kind of stop in the run, measured over the four cases: 1,032-1,070 of 1,500
    # robot-samples with active rows, 180 non-transversal stops, 47-80 repeated, 68-132 violation (with the guard)
    assert active >= 340, active
    assert stops.get("non-transversal", 0) >= 60 and stops.get("repeated", 0) >= 15, stops
    assert guard is None or stops.get("violation", 0) >= 20, stops


def test_settings_without_a_batched_form_are_named():
    sc = scenario.load("planar6r-reach")
    for change, word in (({"law": "pinv"}, "law='pinv'"), ({"non_transversal": "yield"}, "yield")):
        p = dataclasses.replace(sc.supervisor, **change)
        assert word in supports(p)
        with pytest.raises(ValueError, match=word):
            BatchSupervisor(sc.constraints.K, sc.robot.n, 2, p)


def test_a_non_finite_input_names_its_robot_and_its_entry():
    sc = scenario.load("planar6r-reach")
    p = dataclasses.replace(sc.supervisor, report_bound=False)
    N, n, m = sc.constraints.size, sc.robot.n, sc.task.m
    batch = BatchSupervisor(sc.constraints.K, n, ROBOTS, p, resolver=sc.resolver)
    sigma, grad, dsdt, J, cmd = _inputs(np.random.default_rng(1), N, n, m)
    grad[3, 2, 4] = np.inf
    with pytest.raises(ValueError, match=r"robot 3: grad has non-finite entries at \[\[2, 4\]\]"):
        batch.step(sigma, grad, dsdt, J, cmd)
    with pytest.raises(ValueError, match="shapes"):
        batch.step(sigma[:2], grad, dsdt, J, cmd)
