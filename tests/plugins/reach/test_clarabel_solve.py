"""Clarabel solves stoppable mid-solve: the same answers as cvxpy's solve, and a signal taken at the next iteration."""

import signal
import threading
import time

import cvxpy as cp
import numpy as np
import pytest

from nnltl_plugins.reach.clarabel_solve import HELD_SIGNALS, solve_with_clarabel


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


@pytest.mark.slow
def test_sigterm_during_a_long_solve_is_taken_at_the_next_iteration():
    problem = _sdp(60)
    problem.get_problem_data(cp.CLARABEL)  # compiled: what follows is mostly the native solve

    def stop(signum, frame):
        raise Stop

    previous = signal.signal(signal.SIGTERM, stop)
    sent: list[float] = []

    def send() -> None:
        sent.append(time.perf_counter())
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)

    timer = threading.Timer(0.5, send)
    try:
        timer.start()
        with pytest.raises(Stop):
            solve_with_clarabel(problem, {})
        latency = time.perf_counter() - sent[0]
    finally:
        timer.cancel()
        signal.signal(signal.SIGTERM, previous)
    assert problem.status is None  # the solve was cut short: nothing unpacked

    start = time.perf_counter()
    solve_with_clarabel(problem, {})
    whole = time.perf_counter() - start
    assert problem.status == cp.OPTIMAL
    assert latency < whole / 3, (latency, whole)  # the stop came well before the solve would have ended
