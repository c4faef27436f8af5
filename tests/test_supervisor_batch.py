"""The batched supervisor (``smgym.supervisor.BatchSupervisor``, one compiled call for B robots) against B
``SlidingModeSupervisor`` (each its batch of one) fed the same inputs: each robot keeps its own state (b_SM, b_Y,
f_AR, active set, blocking count, the QP's fallbacks, its limiter), whatever the others do. Random constraint values,
gradients and commands with none, one or several rows active, held for a while and then new each sample, so that
every stop occurs (non-transversal, repeated, and the guard's violation when it is armed), in task mode (B = I - J^+ J
per robot, one robot's J rank-deficient so that its projector comes from the resolver's SVD) and in joint mode, for
every law, with yielding, the variant and rate-limited joints. (That the sample itself is the paper's is
tests/test_supervisor.py's job, against the paper's statements.)"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smgym import scenario
from smgym.control.actuation import RateLimiter
from smgym.resolution import NullSpace
from smgym.supervisor import SlidingModeSupervisor
from smgym.supervisor.batch import BatchSupervisor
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


SETTINGS = {"transpose": {}, "pinv": {"law": "pinv"}, "qp": {"law": "qp"},
            "yield": {"non_transversal": "yield"}, "in-band": {"variant": "in-band"},
            "limited": {"limited": True}}


@pytest.mark.parametrize("guard", [1.0, None], ids=["guard", "no-guard"])
@pytest.mark.parametrize("mode", ["task", "joint"])
@pytest.mark.parametrize("setting", list(SETTINGS))
def test_the_batch_takes_every_robot_s_sample_as_its_own_supervisor(mode, guard, setting):
    sc = scenario.load("planar6r-reach")
    change = dict(SETTINGS[setting])
    limited = change.pop("limited", False)
    p = dataclasses.replace(sc.supervisor, block_violation=guard, report_bound=False, alpha_ar=20.0, **change)
    N, n, m = sc.constraints.size, sc.robot.n, sc.task.m
    lim = sc.robot.limits

    def limiter(robots=None):
        return RateLimiter(lim.velocity, lim.acceleration, sc.Ts, robots=robots) if limited else None

    share = 0.5 if limited else None
    batch = BatchSupervisor(sc.constraints.K, n, ROBOTS, p, resolver=sc.resolver if mode == "task" else None,
                            limiter=limiter(ROBOTS), brake_share=share)
    one = [SlidingModeSupervisor(sc.constraints.K, n, p, limiter=limiter(), brake_share=share) for _ in range(ROBOTS)]
    null = NullSpace(sc.resolver)
    rng = np.random.default_rng(0)
    active, stops = 0, {}
    for k in range(300):
        if k % 120 == 0 or k >= 240:  # held for 120 samples twice (repeated activity blocks), then new each sample
            sigma, grad, dsdt, J, cmd = _inputs(rng, N, n, m)
        if k == 0:  # start inside every constraint (the scalar supervisor checks the first state)
            sigma = -np.abs(sigma) - 1e-3
        if limited:
            measured = rng.uniform(-0.5, 0.5, (ROBOTS, n))
            batch.limiter.measured(measured)
        qdot = batch.step(sigma, grad, dsdt, J if mode == "task" or limited else None, cmd)
        for r, s in enumerate(one):
            null.update(J[r])
            if limited:
                s.limiter.measured(measured[r])
            want = s.step(sigma[r], grad[r], dsdt[r], null if mode == "task" else None, cmd[r], J=J[r])
            np.testing.assert_allclose(qdot[r], want, rtol=0, atol=1e-12, err_msg=f"sample {k}, robot {r}")
            assert batch.time_scale[r] == pytest.approx(s.time_scale, abs=1e-15)
            assert batch.progress[r] == pytest.approx(s.progress, abs=1e-15)
            np.testing.assert_array_equal(batch.active[r], s.info.active)
            assert STOPS[batch.stop[r]] == s.info.blocked
            np.testing.assert_allclose(batch.b_sm[r], s.b_sm, atol=1e-12)
            np.testing.assert_allclose(batch.b_y[r], s.batch.b_y[0], atol=1e-12)
            np.testing.assert_allclose(batch.phi[r], s.info.phi, atol=1e-12)
            assert batch.law_fallbacks[r] == s.law_fallbacks and batch.yield_fallbacks[r] == s.yield_fallbacks
            active += int(s.info.active.any())
            stops[s.info.blocked] = stops.get(s.info.blocked, 0) + 1
    # rows active and every kind of stop in the run, measured over the cases: 960-1,070 of 1,500 robot-samples with
    # active rows, 180 non-transversal stops without yielding, repeated and violation (with the guard) stops
    assert active >= 320, active
    assert setting == "yield" or stops.get("non-transversal", 0) >= 60, stops
    assert stops.get("repeated", 0) + stops.get("violation", 0) >= 15, stops
    assert guard is None or stops.get("violation", 0) >= 10, stops


def test_a_non_finite_input_names_its_robot_and_its_entry():
    sc = scenario.load("planar6r-reach")
    p = dataclasses.replace(sc.supervisor, report_bound=False)
    N, n, m = sc.constraints.size, sc.robot.n, sc.task.m
    batch = BatchSupervisor(sc.constraints.K, n, ROBOTS, p, resolver=sc.resolver)
    sigma, grad, dsdt, J, cmd = _inputs(np.random.default_rng(1), N, n, m)
    sigma = -np.abs(sigma) - 1e-3  # inside: the first sample checks the initial state
    grad[3, 2, 4] = np.inf
    with pytest.raises(ValueError, match=r"robot 3: grad has non-finite entries at \[\[2, 4\]\]"):
        batch.step(sigma, grad, dsdt, J, cmd)
    with pytest.raises(ValueError, match="shapes"):
        batch.step(sigma[:2], grad, dsdt, J, cmd)
