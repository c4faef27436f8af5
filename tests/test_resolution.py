"""Tests for smgym.resolution: the SVD pseudo-inverse and null-space map of eqs. (5)-(8).

Expected values come from numpy.linalg.pinv, the closed forms J^T (J J^T)^-1 and J^T (J J^T + rho^2 I)^-1, a KKT
solve of the weighted minimum-norm problem, a Tikhonov limit, and the paper's null-space basis [V~ O].
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import smgym.resolution.svd as svd_module
from smgym.resolution import Resolution, Resolver
from smgym.robots import Task, planar

SETTINGS = settings(max_examples=40, deadline=None)
seeds = st.integers(min_value=0, max_value=2**32 - 1)
dims = st.integers(1, 4).flatmap(lambda m: st.tuples(st.just(m), st.integers(m + 1, 8)))  # redundant: m < n


def full_rank(rng: np.random.Generator, m: int, n: int) -> np.ndarray:
    """A well-conditioned m x n matrix (singular values in [0.5, 3])."""
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    S = np.zeros((m, n))
    S[np.arange(m), np.arange(m)] = np.sort(rng.uniform(0.5, 3.0, m))[::-1]
    return U @ S @ V.T


def with_rank(rng: np.random.Generator, m: int, n: int, r: int) -> np.ndarray:
    """An m x n matrix of exact rank r (product of m x r and r x n factors)."""
    return rng.normal(size=(m, r)) @ rng.normal(size=(r, n))


def spd(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return A @ A.T + 0.5 * np.eye(n)


# ---------------------------------------------------------------------------- plain pseudo-inverse, eq. (6)
@SETTINGS
@given(mn=dims, seed=seeds)
def test_full_rank_pseudo_inverse(mn, seed):
    m, n = mn
    J = full_rank(np.random.default_rng(seed), m, n)
    res = Resolver(n)(J)
    assert isinstance(res, Resolution)
    assert res.rank == m
    np.testing.assert_allclose(J @ res.pinv, np.eye(m), atol=1e-10)
    np.testing.assert_allclose(res.pinv, np.linalg.pinv(J), atol=1e-10)
    np.testing.assert_allclose(res.pinv, J.T @ np.linalg.inv(J @ J.T), atol=1e-10)  # right pseudo-inverse
    np.testing.assert_allclose(res.singular_values, np.linalg.svd(J, compute_uv=False), atol=1e-12)


@SETTINGS
@given(mn=dims, seed=seeds)
def test_null_space_projector(mn, seed):
    m, n = mn
    rng = np.random.default_rng(seed)
    J = full_rank(rng, m, n)
    res = Resolver(n)(J)
    B = res.B
    np.testing.assert_allclose(J @ B, 0.0, atol=1e-10)
    np.testing.assert_allclose(B @ B, B, atol=1e-10)  # idempotent
    np.testing.assert_allclose(B, B.T, atol=1e-12)  # symmetric
    assert np.trace(B) == pytest.approx(n - m, abs=1e-10)
    np.testing.assert_allclose(B @ res.pinv, 0.0, atol=1e-10)  # J^+ p lies in the row space, orthogonal to null(J)
    # eq. (6): J^+ p + B b solves J q = p for every b, and B b leaves the task untouched
    p, b = rng.normal(size=m), rng.normal(size=n)
    np.testing.assert_allclose(J @ (res.pinv @ p + B @ b), p, atol=1e-10)
    # B agrees with the paper's basis [V~ O] of eq. (6): B_paper B_paper^T is the orthogonal projector onto null(J)
    V = np.linalg.svd(J)[2].T
    np.testing.assert_allclose(B, V[:, m:] @ V[:, m:].T, atol=1e-10)


@SETTINGS
@given(mn=dims, seed=seeds, data=st.data())
def test_rank_deficient_jacobian(mn, seed, data):
    m, n = mn
    r = data.draw(st.integers(0, m - 1), label="rank")
    rng = np.random.default_rng(seed)
    J = with_rank(rng, m, n, r) if r > 0 else np.zeros((m, n))
    res = Resolver(n)(J)
    assert res.rank == r
    assert np.trace(res.B) == pytest.approx(n - r, abs=1e-8)
    np.testing.assert_allclose(J @ res.B, 0.0, atol=1e-9)
    np.testing.assert_allclose(res.B @ res.B, res.B, atol=1e-9)
    np.testing.assert_allclose(res.pinv, np.linalg.pinv(J, rtol=1e-6), atol=1e-9)
    # the Moore-Penrose conditions
    P = res.pinv
    np.testing.assert_allclose(J @ P @ J, J, atol=1e-9)
    np.testing.assert_allclose(P @ J @ P, P, atol=1e-9)
    np.testing.assert_allclose(J @ P, (J @ P).T, atol=1e-9)
    np.testing.assert_allclose(P @ J, (P @ J).T, atol=1e-9)


def test_zero_jacobian_has_rank_zero_and_full_null_space():
    res = Resolver(4)(np.zeros((2, 4)))
    assert res.rank == 0
    np.testing.assert_array_equal(res.pinv, 0.0)
    np.testing.assert_array_equal(res.B, np.eye(4))


def test_stretched_planar_arm_loses_rank():
    ch = planar(3, 1.0)
    task = Task.of(ch, "p3", ["x", "y"])
    resolver = Resolver(ch.n)
    stretched = resolver(task.jacobian(ch.forward(np.zeros(3))))
    # fully stretched along x: every joint moves the tip along y only (J = [[0, 0, 0], [3, 2, 1]]), so rank 1
    assert stretched.rank == 1
    assert np.trace(stretched.B) == pytest.approx(2.0)
    np.testing.assert_allclose(stretched.B @ np.array([3.0, 2.0, 1.0]), 0.0, atol=1e-12)
    bent = resolver(task.jacobian(ch.forward(np.array([0.3, 0.8, -0.5]))))
    assert bent.rank == 2
    assert np.trace(bent.B) == pytest.approx(1.0)


def test_rcond_sets_the_numerical_rank():
    U, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(2, 2)))
    V, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(4, 4)))
    J = U @ np.diag([2.0, 2e-7]) @ V[:, :2].T  # second singular value at 1e-7 of the first
    assert Resolver(4)(J).rank == 1  # default rcond 1e-6: treated as zero (footnote 1)
    np.testing.assert_allclose(Resolver(4)(J).B, np.eye(4) - np.outer(V[:, 0], V[:, 0]), atol=1e-12)
    assert Resolver(4, rcond=1e-8)(J).rank == 2


# ---------------------------------------------------------------------------- damped least squares, eq. (8)
@SETTINGS
@given(mn=dims, seed=seeds, rho=st.floats(1e-3, 2.0), deficient=st.booleans())
def test_damped_inverse_is_eq8(mn, seed, rho, deficient):
    m, n = mn
    rng = np.random.default_rng(seed)
    J = with_rank(rng, m, n, m - 1) if deficient and m > 1 else full_rank(rng, m, n)
    res = Resolver(n, damping=rho)(J)
    expected = J.T @ np.linalg.inv(J @ J.T + rho**2 * np.eye(m))
    np.testing.assert_allclose(res.pinv, expected, atol=1e-9)
    # eq. (8) literally: the least-squares solution of [J; rho I] q = [p; 0]
    p = rng.normal(size=m)
    q_ls = np.linalg.lstsq(np.vstack([J, rho * np.eye(n)]), np.r_[p, np.zeros(n)], rcond=None)[0]
    np.testing.assert_allclose(res.pinv @ p, q_ls, atol=1e-9)
    # the null-space map stays that of the undamped J
    np.testing.assert_allclose(res.B, Resolver(n)(J).B, atol=1e-12)
    np.testing.assert_allclose(J @ res.B, 0.0, atol=1e-9)


def test_zero_damping_is_the_plain_pseudo_inverse():
    J = full_rank(np.random.default_rng(5), 2, 5)
    np.testing.assert_allclose(Resolver(5, damping=0.0)(J).pinv, np.linalg.pinv(J), atol=1e-12)


# ---------------------------------------------------------------------------- weighted resolution, eq. (7)
@SETTINGS
@given(mn=dims, seed=seeds)
def test_weighted_solution_is_the_wq_minimum_norm_solution(mn, seed):
    m, n = mn
    rng = np.random.default_rng(seed)
    J = full_rank(rng, m, n)
    Wq = spd(rng, n)
    Wp = full_rank(rng, m, m + 1)[:, :m] + 2 * np.eye(m)  # an invertible task weighting
    res = Resolver(n, Wp=Wp, Wq=Wq)(J)
    p_dot = rng.normal(size=m)
    q_dot = res.pinv @ p_dot
    np.testing.assert_allclose(J @ q_dot, p_dot, atol=1e-9)
    # brute force: KKT of min ||Wq q||^2 subject to J q = p_dot
    K = np.block([[2 * Wq.T @ Wq, J.T], [J, np.zeros((m, m))]])
    q_kkt = np.linalg.solve(K, np.r_[np.zeros(n), p_dot])[:n]
    np.testing.assert_allclose(q_dot, q_kkt, atol=1e-8)
    # no other solution q_dot + z, z in null(J), has a smaller weighted norm
    Z = np.linalg.svd(J)[2][m:].T
    for z in (Z @ rng.normal(size=(n - m, 5))).T:
        assert np.linalg.norm(Wq @ (q_dot + 1e-2 * z)) >= np.linalg.norm(Wq @ q_dot) - 1e-12
    # the null-space map still leaves the task untouched and spans null(J)
    np.testing.assert_allclose(J @ res.B, 0.0, atol=1e-9)
    assert np.linalg.matrix_rank(res.B, tol=1e-8) == n - m


@SETTINGS
@given(mn=dims, seed=seeds)
def test_weighted_rank_deficient_minimises_task_error_then_joint_norm(mn, seed):
    """With J singular, q = argmin ||Wp (J q - p)|| and, among those minimisers, argmin ||Wq q|| (eq. 7)."""
    m, n = mn
    rng = np.random.default_rng(seed)
    r = max(m - 1, 1)
    J = with_rank(rng, m, n, r) if m > 1 else np.zeros((1, n))
    r = r if m > 1 else 0
    Wq, Wp = spd(rng, n), spd(rng, m)
    p = rng.normal(size=m)
    q_dot = Resolver(n, Wp=Wp, Wq=Wq)(J).pinv @ p
    # brute force in two least-squares stages: one minimiser of the weighted task error, then the point of the
    # affine set of minimisers q0 + null(J) with the smallest Wq-norm
    q0 = np.linalg.lstsq(Wp @ J, Wp @ p, rcond=None)[0]
    N = np.linalg.svd(J)[2][r:].T
    z = np.linalg.lstsq(Wq @ N, -Wq @ q0, rcond=None)[0]
    np.testing.assert_allclose(q_dot, q0 + N @ z, atol=1e-8)
    if m > 1:  # the weighting matters: the unweighted pseudo-inverse gives another joint velocity
        assert not np.allclose(q_dot, np.linalg.pinv(J, rtol=1e-6) @ p, atol=1e-6)


@SETTINGS
@given(mn=dims, seed=seeds, rho=st.floats(1e-2, 1.0))
def test_weighted_damped_inverse(mn, seed, rho):
    m, n = mn
    rng = np.random.default_rng(seed)
    J = full_rank(rng, m, n)
    Wq, Wp = spd(rng, n), spd(rng, m)
    Wq_inv = np.linalg.inv(Wq)
    Jb = Wp @ J @ Wq_inv  # eq. (7)
    expected = Wq_inv @ Jb.T @ np.linalg.inv(Jb @ Jb.T + rho**2 * np.eye(m)) @ Wp  # eq. (8) on J_bar
    np.testing.assert_allclose(Resolver(n, damping=rho, Wp=Wp, Wq=Wq)(J).pinv, expected, atol=1e-8)


# ---------------------------------------------------------------------------- independence of the SVD's signs
@SETTINGS
@given(mn=dims, seed=seeds, data=st.data())
def test_null_space_map_does_not_depend_on_singular_vector_signs(mn, seed, data):
    m, n = mn
    r = data.draw(st.integers(1, m), label="rank")
    rng = np.random.default_rng(seed)
    J = full_rank(rng, m, n) if r == m else with_rank(rng, m, n, r)
    reference = Resolver(n)(J)
    signs = rng.choice([-1.0, 1.0], size=min(m, n))
    real_svd = np.linalg.svd
    calls = []

    def flipped_svd(a, *args, **kw):
        calls.append(a.shape)
        U, s, Vt = real_svd(a, *args, **kw)
        return U * signs, s, signs[:, None] * Vt  # U diag(signs) S diag(signs) V^T: the same J

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(svd_module.np.linalg, "svd", flipped_svd)
        flipped = Resolver(n)(J)
    assert calls, "the resolver did not go through numpy.linalg.svd; the sign flip was not applied"
    np.testing.assert_allclose(flipped.B, reference.B, atol=1e-12)
    np.testing.assert_allclose(flipped.pinv, reference.pinv, atol=1e-12)
    # and against the paper's basis built from a sign-flipped (and rotated) V~
    V = real_svd(J)[2].T
    Vn = V[:, r:] * rng.choice([-1.0, 1.0], size=n - r)
    Q, _ = np.linalg.qr(rng.normal(size=(n - r, n - r)))
    for basis in (Vn, Vn @ Q):
        np.testing.assert_allclose(reference.B, basis @ basis.T, atol=1e-10)


# ---------------------------------------------------------------------------- bad input
def test_wrong_jacobian_shape_rejected():
    resolver = Resolver(4)
    with pytest.raises(ValueError, match=r"J must have shape \(m, 4\), got \(2, 3\)"):
        resolver(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"J must have shape \(m, 4\), got \(4,\)"):
        resolver(np.zeros(4))


@pytest.mark.parametrize("rho", [-0.1, float("nan")])
def test_bad_damping_rejected(rho):
    with pytest.raises(ValueError, match="damping must be a non-negative finite number"):
        Resolver(3, damping=rho)


@pytest.mark.parametrize("rcond", [0.0, -1e-6, float("inf")])
def test_bad_rcond_rejected(rcond):
    with pytest.raises(ValueError, match=f"rcond must be a positive finite number, got {rcond}"):
        Resolver(3, rcond=rcond)


def test_bad_weights_rejected():
    with pytest.raises(ValueError, match=r"Wq must have shape \(3, 3\), got shape \(2, 2\)"):
        Resolver(3, Wq=np.eye(2))
    with pytest.raises(ValueError, match="Wq must be invertible"):
        Resolver(3, Wq=np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"Wp must be square, got shape \(2, 3\)"):
        Resolver(3, Wp=np.ones((2, 3)))
    with pytest.raises(ValueError, match="Wq has non-finite entries"):
        Resolver(2, Wq=[[1.0, np.nan], [0.0, 1.0]])


# ---------------------------------------------------------------------------------------------- NullSpace
@pytest.mark.parametrize("m,n", [(1, 4), (2, 6), (3, 7), (4, 7)])
def test_null_space_matches_the_resolver_projector(m, n):
    from smgym.resolution import NullSpace

    rng = np.random.default_rng(m * 10 + n)
    resolver = Resolver(n)
    ns = NullSpace(resolver)
    for k in range(100):
        J = rng.normal(size=(m, n))
        if k % 4 == 0 and m > 1:
            J[-1] = J[0] * (1 + 1e-9)  # rank-deficient to rcond: the SVD must decide the rank
        v = rng.normal(size=n)
        B = resolver(J).B
        ns.update(J)
        np.testing.assert_allclose(ns.apply(v), B @ v, atol=1e-12)
        np.testing.assert_allclose(ns.matrix(), B, atol=1e-12)
        np.testing.assert_allclose(J @ ns.matrix(), 0.0, atol=1e-12)


def test_null_space_of_a_weighted_resolver_is_the_resolvers():
    from smgym.resolution import NullSpace

    rng = np.random.default_rng(1)
    Wq = np.diag(rng.uniform(0.5, 2.0, 5))
    resolver = Resolver(5, Wq=Wq)
    ns = NullSpace(resolver)
    J = rng.normal(size=(2, 5))
    ns.update(J)
    np.testing.assert_allclose(ns.matrix(), resolver(J).B, atol=1e-14)


def test_null_space_follows_a_coarse_rcond():
    from smgym.resolution import NullSpace

    resolver = Resolver(6, rcond=1e-2)  # s_min / s_max = 7e-4 < rcond: rank 1 for the resolver
    J = np.zeros((2, 6))
    J[0, 0], J[1, 0], J[1, 1] = 1.0, 1.0, 1e-3
    ns = NullSpace(resolver)
    ns.update(J)
    assert resolver(J).rank == 1
    np.testing.assert_allclose(ns.matrix(), resolver(J).B, atol=1e-12)
