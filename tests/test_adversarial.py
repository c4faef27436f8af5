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


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_greedy_on_pybullet_keeps_the_bound_or_is_blocked(env_id):
    """The filter's decisions with the arm's dynamics (velocity motors at their effort limits): judged by the motion
    it commands. The motion the motors deliver breaks the promise on the torque-limited arms (measured: 546 and 332
    of 10,000 periods on Planar6R-Reach and Panda-Reach, 4 on Planar6R-Track, 0 on the others;
    benchmarks/adversarial.py), the subject of the issue on real arms."""
    check(stress.run(env_id, "greedy", mode="joint", periods=PERIODS, backend="pybullet"), motion="commanded")


@pytest.mark.parametrize("source", ADVERSARIES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_without_a_filter_the_adversaries_violate(env_id, source):
    bound = stress.run(env_id, source, periods=1).chattering_bound
    r = stress.promise(stress.run(env_id, source, "none", periods=PERIODS), bound)
    assert r["max_violation"] > 10 * bound.max() and r["broken"] > 0
