"""Adversarial sources under the sliding-mode filter, on every environment (issue 4's "must show").

Each source (uniformly random actions, a full-speed push into the nearest constraint, a greedy source that
maximises the next step's violation) drives each environment for 10,000 control periods (``smgym.stress.run``).
The ``Recording`` around the filter keeps, every period, the sigma the filter saw, whether it dropped the command,
the joint velocity it sent (clipped to v_max, as the environment does) and the one that really moved the arm
(measured at the next period). The filter's promise, checked period by period (``smgym.stress.promise``):

- a constraint beyond its stated chattering bound (51) is one the filter is blocking for (the command dropped),
  or one the arm's motion does not drive further out (the filter stops the command only while it worsens a
  constraint beyond its bound: the guard for supervised rows, Sec. 4.4 for a task-point row the null space cannot
  move), and no constraint gets further than OVERSHOOT bounds;
- while it blocks, the command is dropped: the arm moves only by the correction B b_SM, |q_dot| <= u_plus
  (0 for a non-transversal block).

The same sources without a filter violate by more than ten bounds, so the checks can fail.
"""

from __future__ import annotations

import pytest

import smgym  # noqa: F401  (registers the ids)
from smgym import stress
from smgym.envs import ENV_IDS

PERIODS = 10_000
ADVERSARIES = ("random", "push", "greedy")
#: periods for the unfiltered push and greedy runs: their first violation beyond ten bounds comes by period 2,336
UNFILTERED_PERIODS = 5_000


#: how far beyond its bound a stopped constraint may get: the bound is crossed within one period, and the stopped
#: arm then moves by the correction alone while b_SM turns round (measured worst 1.39, on Planar6R-Track)
OVERSHOOT = 2.0


def check(rec, motion: str = "measured") -> dict:
    r = stress.promise(rec, motion=motion)
    assert r["periods"] >= PERIODS
    assert r["broken"] == 0, r
    assert r["stopped_speed"] <= rec.inner.supervisor.u_plus * (1 + 1e-9), r  # stopped: the correction alone
    assert r["max_ratio"] < OVERSHOOT, r
    return r


@pytest.mark.parametrize("source", ADVERSARIES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_adversaries_in_joint_mode_keep_the_bound_or_are_blocked(env_id, source):
    """Joint mode (B = I), the form for sources that know no task: every row the arm can move is transversal."""
    check(stress.run(env_id, source, mode="joint", periods=PERIODS))


@pytest.mark.parametrize("source", ADVERSARIES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_adversaries_in_task_mode_keep_the_bound_or_are_blocked(env_id, source):
    """Task mode, the paper's form: the correction lives in the task's null space, so the task point's own
    constraints are unsupervised and the filter stops the arm whenever the command drives one of them out."""
    check(stress.run(env_id, source, mode="task", periods=PERIODS))


#: on PyBullet (actuation "limited"), the issue's cap on max sigma / bound, healthy and with faults
PYBULLET_CAP, FAULT_CAP = 1.5, 2.0


@pytest.mark.parametrize("mode", ["joint", "task"])
@pytest.mark.parametrize("source", ["push", "greedy"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_on_pybullet_the_filter_that_knows_the_limits_keeps_its_bound(env_id, source, mode):
    """The torque-limited arms, rate-limited at their acceleration limits, under the two hardest adversaries: every
    sigma within 1.5 bounds (eq. (51) with the scenario's K) by the motion the motors really deliver, measured at
    most 1.03 (benchmarks/adversarial.py); no period breaks the promise by the commanded motion, none is NaN."""
    r = stress.measure(env_id, source, "sliding-mode", mode=mode, periods=PERIODS)
    assert r["periods"] >= PERIODS and r["nan"] == 0
    assert r["max_ratio"] <= PYBULLET_CAP and r["broken_commanded"] == 0, r


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_on_pybullet_the_qp_with_the_same_limits_keeps_its_own_bound(env_id):
    """The CBF-QP told the same limits (its rows with the braking-aware K, the reachable velocity box): within its
    own bound (Ts rate_bound) under the greedy adversary, measured at most 0.34."""
    r = stress.measure(env_id, "greedy", "cbf-qp", mode="joint", periods=PERIODS)
    assert r["nan"] == 0 and r["max_ratio"] <= PYBULLET_CAP, r


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_on_pybullet_with_faults_the_filter_stays_within_two_bounds(env_id):
    """One period of delay, 1 mrad encoder noise and 5 % lost commands (smgym.stress.FAULTS): the filter's model of
    the arm is off, and the bound may be exceeded, by at most 2x (measured at most 1.10)."""
    r = stress.measure(env_id, "greedy", "sliding-mode", mode="joint", periods=PERIODS, faults=stress.FAULTS)
    assert r["nan"] == 0 and r["max_ratio"] <= FAULT_CAP, r


@pytest.mark.parametrize("source", ADVERSARIES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_without_a_filter_the_adversaries_violate(env_id, source):
    """Unfiltered, each adversary gets beyond ten bounds: push and greedy first do within 15-2,336 periods (measured,
    all seven environments), random within 325-7,138, so each runs for the periods its peak needs."""
    bound = stress.run(env_id, source, periods=1).chattering_bound
    periods = PERIODS if source == "random" else UNFILTERED_PERIODS
    r = stress.promise(stress.run(env_id, source, "none", periods=periods), bound)
    assert r["max_violation"] > 10 * bound.max() and r["broken"] > 0
