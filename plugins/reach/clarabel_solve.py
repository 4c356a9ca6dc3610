"""Clarabel solves of a cvxpy problem that Ctrl-C and SIGTERM stop at the solver's next iteration.

Python runs a signal handler only between bytecodes, and an interior-point solve spends seconds in
native code, so through `problem.solve` an interrupt waits for the whole solve. Here the problem is
compiled by cvxpy as usual, but the Clarabel solver is built here with a termination callback:
while it runs, SIGINT and SIGTERM only mark themselves, the callback (called every iteration)
tells Clarabel to stop, and the signal is then raised again to the handlers that were in place
(KeyboardInterrupt, as before). Without a signal the solve and its unpacking are cvxpy's own.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import clarabel
import cvxpy as cp
import scipy.sparse as sp
from cvxpy import settings as names
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def solve_with_clarabel(problem: cp.Problem, options: dict[str, Any]) -> None:
    """problem.solve(solver=CLARABEL, warm_start=False, **options), but stoppable by a signal mid-solve."""
    data, chain, inverse = problem.get_problem_data(cp.CLARABEL, solver_opts=options)
    c = data[names.C]
    quadratic = data[names.P] if names.P in data else sp.csc_array((c.size, c.size))
    settings = chain.solver.parse_solver_opts(False, options)
    solver = clarabel.DefaultSolver(sp.triu(quadratic).tocsc(), c, data[names.A], data[names.B],
                                    dims_to_solver_cones(data[ConicSolver.DIMS]), settings)
    with _signals_held() as caught:
        solver.set_termination_callback(lambda info: bool(caught))
        solution = solver.solve()
    problem.unpack_results(solution, chain, inverse)


@contextmanager
def _signals_held() -> Iterator[list[int]]:
    """SIGINT and SIGTERM noted in the yielded list instead of handled; on leaving, the first is raised again."""
    caught: list[int] = []
    if threading.current_thread() is not threading.main_thread():  # signal handlers can only be set there
        yield caught
        return
    previous = {sig: signal.getsignal(sig) for sig in HELD_SIGNALS}
    previous = {sig: handler for sig, handler in previous.items() if handler is not None}  # None: set outside Python

    def hold(signum: int, frame: object) -> None:
        caught.append(signum)

    for sig in previous:
        signal.signal(sig, hold)
    try:
        yield caught
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if caught:
            signal.raise_signal(caught[0])
