"""reach.solver=LOWRANK: the low-rank interior-point method finds Clarabel's optimum and reports only what it reached."""

from itertools import islice

import cvxpy as cp
import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachFailure
from nnltl.sets import Box, Polytope
from nnltl_plugins.reach.sdp_ipm import LMI
from tests.helpers import published_sdp, random_controller, random_system


def _product(rng: np.random.Generator, D: int) -> np.ndarray:
    a, b = rng.standard_normal(D), rng.standard_normal(D)
    return (np.outer(a, b) + np.outer(b, a)) / 2


def _lambda_max_problem(
    seed: int, D: int = 10, free: int = 6, signed: int = 12
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """min t s.t. C + sum_i y_i G_i + sum_j z_j u_j u_j^T - t I <= 0, z >= 0: free rank-2 products, signed rank-1 forms,
    one with a duplicate (dependent multipliers, a singular Schur complement)."""
    rng = np.random.default_rng(seed)
    C = rng.standard_normal((D, D))
    forms = [_product(rng, D) for _ in range(free)]
    forms += [np.outer(u, u) for u in rng.standard_normal((signed, D))]
    forms += [forms[-1], -np.eye(D)]
    nonneg = np.r_[np.zeros(free, bool), np.ones(signed + 1, bool), False]
    c = np.zeros(len(forms))
    c[-1] = 1.0
    return (C + C.T) / 2, np.array(forms), c, nonneg


def _clarabel(F0: np.ndarray, F: np.ndarray, c: np.ndarray, nonneg: np.ndarray) -> float:
    y = cp.Variable(len(F))
    lmi = F0 + cp.reshape(y @ F.reshape(len(F), -1), F0.shape, order="C")
    problem = cp.Problem(cp.Minimize(c @ y), [(lmi + lmi.T) / 2 << 0, y[np.flatnonzero(nonneg)] >= 0])
    problem.solve(solver=cp.CLARABEL)
    assert problem.status == cp.OPTIMAL
    return float(problem.value)


def test_the_largest_eigenvalue_is_found():
    C = np.diag([3.0, -1.0, 2.0, 0.5])
    result = LMI(-np.eye(4)[None], np.array([False])).solve(C, np.array([1.0]))
    assert result.status == "optimal"
    assert result.primal_objective == pytest.approx(3.0, abs=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_the_optimum_is_clarabels_and_the_multipliers_are_feasible(seed):
    F0, F, c, nonneg = _lambda_max_problem(seed)
    result = LMI(F, nonneg).solve(F0, c)
    assert result.status == "optimal" and result.residual <= 1e-7 and result.gap <= 1e-7
    assert result.primal_objective == pytest.approx(_clarabel(F0, F, c, nonneg), abs=1e-5)
    y = result.y
    assert np.all(y[nonneg] >= -1e-9)
    assert np.linalg.eigvalsh(F0 + np.tensordot(y, F, axes=1))[-1] <= 1e-6


def test_one_preparation_serves_several_objectives():
    F0, F, c, nonneg = _lambda_max_problem(7)
    lmi = LMI(F, nonneg)
    for shift in (0.0, 1.5, -2.0):
        assert lmi.solve(F0 + shift * np.eye(len(F0)), c).primal_objective == pytest.approx(
            _clarabel(F0 + shift * np.eye(len(F0)), F, c, nonneg), abs=1e-5
        )


@pytest.mark.parametrize("seed", range(3))
def test_the_factored_schur_complement_is_the_dense_one(seed):
    """Forms of rank 1, 2 and D (factored by the range sketch and by eigendecomposition; slots padded or not)."""
    _, F, _, nonneg = _lambda_max_problem(seed, D=9, free=5, signed=3)
    lmi = LMI(F, nonneg)
    rng = np.random.default_rng(seed)
    X_half, S_inv_half = rng.standard_normal((9, 9)), rng.standard_normal((9, 9))
    X, S_inv = X_half.T @ X_half, S_inv_half.T @ S_inv_half
    dense = np.einsum("iab,bc,jcd,da->ij", F, X, F, S_inv)
    assert np.allclose(lmi.schur(X_half, S_inv_half), dense, rtol=1e-10, atol=1e-10 * np.abs(dense).max())
    y = rng.standard_normal(len(F))
    assert np.allclose(lmi.adjoint(y), np.tensordot(y, F, axes=1), atol=1e-12 * np.abs(F).max())


@pytest.mark.parametrize("max_iters", [0, 2, 5])
def test_a_solve_short_of_its_tolerances_says_so(max_iters):
    F0, F, c, nonneg = _lambda_max_problem(1)
    result = LMI(F, nonneg).solve(F0, c, max_iters=max_iters)
    assert result.status == "max_iterations" and result.iterations == max_iters
    assert result.gap > 1e-7 or result.residual > 1e-7


# ---- in the backend -------------------------------------------------------------------------------


@pytest.mark.parametrize("output", ["box", "polytope", "parallelotope"])
def test_lowrank_gives_clarabels_sets(output):
    """A random 3-D loop, three steps (polytope inputs from step 2, with many dependent input QCs)."""
    rng = np.random.default_rng({"box": 3, "polytope": 4, "parallelotope": 5}[output])
    system = random_system(rng, 3, 2)
    controller = random_controller(rng, 3, 2, hidden=(6, 6))
    x0set = Box(-0.2 * np.ones(3), 0.2 * np.ones(3))
    traj = system.simulate(controller, x0set.sample(1500, rng), 3)
    retries = {"LOWRANK": [{"step_fraction": 0.7}]}  # conf/reach/sdp.yaml's
    sets = {
        solver: list(
            islice(
                published_sdp(solver=solver, output=output, coupling="none", solver_retries=retries).reach(
                    system, controller, x0set
                ),
                3,
            )
        )
        for solver in ("LOWRANK", "CLARABEL")
    }
    for k, (ours, theirs) in enumerate(zip(*sets.values(), strict=True)):
        assert ours.contains_points(traj[k + 1]).all()
        lo, hi = ours.bounds()
        lo_ref, hi_ref = theirs.bounds()
        assert np.allclose(lo, lo_ref, atol=1e-4 * np.max(hi_ref - lo_ref)) and np.allclose(
            hi, hi_ref, atol=1e-4 * np.max(hi_ref - lo_ref)
        )


def test_a_lowrank_solve_short_of_its_tolerances_fails_the_step(rng):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(6,))
    with pytest.raises(ReachFailure, match="LOWRANK returned status max_iterations after 2 iterations"):
        next(
            published_sdp(solver="LOWRANK", solver_options={"max_iters": 2}).reach(
                system, controller, Box([0, 0], [0.5, 0.5])
            )
        )


@pytest.mark.parametrize(
    "settings",
    [
        {"solver": "LOWRANK", "output": "ellipsoid"},
        {"solver": "LOWRANK", "solver_options": {"LOWRANK": {"kktsolver": "chol"}}},
        {"solver": "LOWRANK", "solver_retries": {"LOWRANK": [{"max_iter": 3}]}},
        {"input_pairs": "some"},
    ],
)
def test_bad_lowrank_and_input_pair_settings_are_config_errors(settings):
    with pytest.raises(ConfigError):
        published_sdp(**settings)


def test_opposite_input_pairs_are_sound_and_never_tighter_than_all_pairs():
    rng = np.random.default_rng(11)
    system = random_system(rng, 3, 2)
    controller = random_controller(rng, 3, 2, hidden=(5, 5))
    H = np.vstack([np.eye(3), -np.eye(3), [[1.0, 1.0, 0.0]], [[-1.0, -1.0, 0.0]]])
    x0set = Polytope(H, np.r_[0.3 * np.ones(6), 0.4, 0.4])
    traj = system.simulate(controller, x0set.sample(1500, rng), 2)
    sets = {
        pairs: list(islice(published_sdp(input_pairs=pairs, output="box").reach(system, controller, x0set), 2))
        for pairs in ("opposite", "all")
    }
    for k, (opposite, every) in enumerate(zip(sets["opposite"], sets["all"], strict=True)):
        assert opposite.contains_points(traj[k + 1]).all()
        assert np.all(opposite.lo <= every.lo + 1e-6) and np.all(opposite.hi >= every.hi - 1e-6)
