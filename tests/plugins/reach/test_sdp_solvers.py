"""The SDP solves of reach=sdp: the same answers as cvxpy's Clarabel solve; Clarabel stops at the next iteration on a signal."""

import re
import signal
import threading
from types import SimpleNamespace
from typing import ClassVar

import clarabel
import cvxpy as cp
import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl_plugins.reach import sdp_solvers
from nnltl_plugins.reach.sdp_solvers import HELD_SIGNALS, solve_with_clarabel, solve_with_cvxopt
from tests.helpers import published_sdp


class Stop(Exception):
    pass


def _sdp(n: int, seed: int = 0) -> cp.Problem:
    """min <C, X> over PSD X with trace 1 and diagonal at most 2/n (an SDP whose solve time grows fast with n)."""
    C = np.random.default_rng(seed).standard_normal((n, n))
    X = cp.Variable((n, n), PSD=True)
    return cp.Problem(cp.Minimize(cp.trace((C + C.T) @ X)), [cp.trace(X) == 1] + [X[i, i] <= 2 / n for i in range(n)])


def test_the_solution_is_cvxpys_and_the_signal_handlers_are_restored():
    before = {sig: signal.getsignal(sig) for sig in HELD_SIGNALS}
    reference, problem = _sdp(8), _sdp(8)
    reference.solve(solver=cp.CLARABEL)
    solve_with_clarabel(problem, {"static_regularization_constant": 1e-7})
    assert problem.status == reference.status == cp.OPTIMAL
    assert problem.value == pytest.approx(reference.value, abs=1e-7)
    assert problem.solver_stats.num_iters > 0
    assert {sig: signal.getsignal(sig) for sig in HELD_SIGNALS} == before


def _mixed(seed: int) -> tuple[cp.Problem, cp.Variable]:
    """Two PSD blocks, nonnegative variables, equalities and inequalities: every cone the CVXOPT path converts."""
    rng = np.random.default_rng(seed)
    C = rng.standard_normal((6, 6))
    X, Y, y = cp.Variable((6, 6), PSD=True), cp.Variable((2, 2), PSD=True), cp.Variable(3)
    constraints = [cp.trace(X) == 1, X[0, 4] >= -0.05, y >= 0, cp.trace(Y) + cp.sum(y) <= 2, Y[0, 1] == 0.3]
    return cp.Problem(cp.Minimize(cp.trace((C + C.T) @ X) - Y[0, 0] + y[0] - 0.5 * y[2]), constraints), X


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cvxopt_finds_clarabels_optimum_and_variables(seed):
    reference, X_ref = _mixed(seed)
    reference.solve(solver=cp.CLARABEL)
    problem, X = _mixed(seed)
    solve_with_cvxopt(problem, {})
    assert problem.status == cp.OPTIMAL
    assert problem.value == pytest.approx(reference.value, abs=1e-5)
    assert np.abs(X.value - X_ref.value).max() < 1e-3
    assert problem.solver_stats.num_iters > 0


def test_cvxopt_short_of_its_tolerances_is_not_optimal():
    problem, _ = _mixed(0)
    with pytest.raises(cp.error.SolverError, match="CVXOPT stopped short of its tolerances"):
        solve_with_cvxopt(problem, {"maxiters": 1})
    assert problem.status is None  # nothing unpacked


@pytest.mark.parametrize("kktsolver", ["chol", "ldl", "qr"])
def test_a_rank_deficient_problem_is_a_solver_error_for_every_kkt_solver(kktsolver):
    X, y = cp.Variable((3, 3), PSD=True), cp.Variable(2)  # y enters only as y0 + y1: the KKT system is singular
    problem = cp.Problem(cp.Minimize(cp.trace(X) + cp.sum(y)), [X[0, 0] >= cp.sum(y), cp.sum(y) >= 1, X[1, 1] >= 0.5])
    with pytest.raises(cp.error.SolverError, match="CVXOPT"):
        solve_with_cvxopt(problem, {"kktsolver": kktsolver})


def test_cvxopt_refuses_the_log_det_output():
    with pytest.raises(ConfigError, match=re.escape("CVXOPT cannot solve reach.output=ellipsoid")):
        published_sdp(solver="CVXOPT", output="ellipsoid")


@pytest.mark.slow
class _CountingSolver:
    """clarabel.DefaultSolver, its termination callback's iterations counted; SIGTERM sent at iteration `signal_at`
    (from that callback, on the main thread, as a signal arriving mid-solve)."""

    iterations: ClassVar[list[int]] = []  # shared by the instances a solve creates
    signal_at: ClassVar[int | None] = None

    def __init__(self, *args) -> None:
        self.solver = clarabel.DefaultSolver(*args)

    def set_termination_callback(self, callback) -> None:
        def counted(info) -> bool:
            _CountingSolver.iterations.append(info.iterations)
            if info.iterations == _CountingSolver.signal_at:
                signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
            return callback(info)

        self.solver.set_termination_callback(counted)

    def solve(self):
        return self.solver.solve()


def test_sigterm_during_a_long_solve_is_taken_at_the_next_iteration(monkeypatch):
    """Counted in the solver's iterations, not timed: a signal at iteration 2 ends the solve there, long before the
    iterations a whole solve takes."""
    problem = _sdp(60)
    problem.get_problem_data(cp.CLARABEL)  # compiled: what follows is mostly the native solve
    monkeypatch.setattr(sdp_solvers, "clarabel", SimpleNamespace(DefaultSolver=_CountingSolver))

    def stop(signum, frame):
        raise Stop

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        _CountingSolver.iterations, _CountingSolver.signal_at = [], 2
        with pytest.raises(Stop):
            solve_with_clarabel(problem, {})
        stopped_at = _CountingSolver.iterations[-1]
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert problem.status is None  # the solve was cut short: nothing unpacked

    _CountingSolver.iterations, _CountingSolver.signal_at = [], None
    solve_with_clarabel(problem, {})
    assert problem.status == cp.OPTIMAL
    assert stopped_at <= 3 < _CountingSolver.iterations[-1], (stopped_at, _CountingSolver.iterations[-1])


@pytest.mark.parametrize(
    "settings",
    [{"solver_options": {"CVXOPT": {"kktsolver": "foo"}}}, {"solver_retries": {"CVXOPT": [{"kktsolver": "cholesky"}]}}],
)
def test_an_unknown_cvxopt_kkt_solver_is_a_config_error_not_a_silent_retry(settings):
    with pytest.raises(ConfigError, match="CVXOPT's kktsolver must be one of chol"):
        published_sdp(solver="CVXOPT", **settings)
