"""The SDP solves of reach=sdp: Clarabel stoppable mid-solve, and CVXOPT on cvxpy's compiled problem.

Both start from the problem as cvxpy compiles it for Clarabel (A x + s = b, s in zero, nonnegative
and PSD-triangle cones) and hand the solution back through cvxpy's own unpacking, so the problem's
variables and status read as after `problem.solve`.

Clarabel: Python runs a signal handler only between bytecodes, and an interior-point solve spends
seconds in native code, so through `problem.solve` an interrupt waits for the whole solve. Here the
solver is built with a termination callback: while it runs, SIGINT and SIGTERM only mark
themselves, the callback (called every iteration) stops Clarabel, and the signal is then raised
again to the handlers that were in place (KeyboardInterrupt, as before).

CVXOPT (conelp): a Schur-complement interior-point method, whose work per iteration grows with the
number of multipliers and the LMI's size rather than with the square of its packed size, as
Clarabel's KKT system does; faster on LMIs with few multipliers (reach.coupling none or layer).
Its loop is Python, so signals stop it between iterations anyway. Its KKT solver is an option:
conelp's default for PSD cones, `qr`, is robust but 3x slower here than `chol`. cvxpy's own CVXOPT interface is
not used: on these problems it reported `unbounded` where Clarabel and this path find the optimum.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy import settings as names
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# CVXOPT's statuses as Clarabel's, for cvxpy's unpacking ("unknown", stopped short of its tolerances, is an error)
CVXOPT_STATUS = {"optimal": "Solved", "primal infeasible": "PrimalInfeasible", "dual infeasible": "DualInfeasible"}


def solve_with_clarabel(problem: cp.Problem, options: dict[str, Any]) -> None:
    """problem.solve(solver=CLARABEL, warm_start=False, **options), but stoppable by a signal mid-solve."""
    data, chain, inverse = problem.get_problem_data(cp.CLARABEL, solver_opts=options)
    c = data[names.C]
    quadratic = data[names.P] if names.P in data else sp.csc_array((c.size, c.size))
    settings = chain.solver.parse_solver_opts(False, options)
    solver = clarabel.DefaultSolver(
        sp.triu(quadratic).tocsc(),
        c,
        data[names.A],
        data[names.B],
        dims_to_solver_cones(data[ConicSolver.DIMS]),
        settings,
    )
    with _signals_held() as caught:
        solver.set_termination_callback(lambda info: bool(caught))
        solution = solver.solve()
    problem.unpack_results(solution, chain, inverse)


def solve_with_cvxopt(problem: cp.Problem, options: dict[str, Any]) -> None:
    """The problem solved by CVXOPT's conelp with `options` (kktsolver, abstol, reltol, feastol, maxiters, refinement)."""
    from cvxopt import matrix, solvers, spmatrix

    data, chain, inverse = problem.get_problem_data(cp.CLARABEL, solver_opts={})
    dims = data[ConicSolver.DIMS]
    if names.P in data or dims.soc or dims.exp or dims.p3d:
        raise ValueError("the CVXOPT path takes linear objectives over zero, nonnegative and PSD cones only")
    A, b = sp.csr_matrix(data[names.A]), np.asarray(data[names.B], dtype=float)
    zero, nonneg = dims.zero, dims.nonneg
    G_psd, h_psd = _full_psd_rows(A[zero + nonneg :], b[zero + nonneg :], list(dims.psd))
    G, h = sp.vstack([A[zero : zero + nonneg], G_psd]).tocoo(), np.r_[b[zero : zero + nonneg], h_psd]

    def sparse(M: sp.coo_matrix) -> spmatrix:
        return spmatrix(M.data.tolist(), M.row.tolist(), M.col.tolist(), size=M.shape)

    equalities = dict(A=sparse(A[:zero].tocoo()), b=matrix(b[:zero])) if zero else {}
    options = dict(options)
    kktsolver = options.pop("kktsolver", None)  # conelp's argument, not one of its options
    start = time.perf_counter()
    try:
        result = solvers.conelp(
            matrix(np.asarray(data[names.C], dtype=float)),
            sparse(G),
            matrix(h),
            dims={"l": nonneg, "q": [], "s": list(dims.psd)},
            kktsolver=kktsolver,
            options={"show_progress": False, **options},
            **equalities,
        )
    except (ValueError, ArithmeticError) as exc:  # a rank-deficient or singular KKT system (kktsolver chol)
        raise cp.error.SolverError(f"CVXOPT: {exc}") from exc
    if result["status"] not in CVXOPT_STATUS or result["status"] == "unknown":
        raise cp.error.SolverError(
            f"CVXOPT stopped short of its tolerances (status {result['status']}) "
            f"after {result['iterations']} iterations"
        )
    x = None if result["x"] is None else np.asarray(result["x"]).ravel()
    solution = SimpleNamespace(
        status=CVXOPT_STATUS[result["status"]],
        x=x,
        z=None,
        obj_val=result["primal objective"],
        iterations=result["iterations"],
        solve_time=time.perf_counter() - start,
    )
    problem.unpack_results(solution, chain, inverse)


def _full_psd_rows(A: sp.csr_matrix, b: np.ndarray, sizes: list[int]) -> tuple[sp.coo_matrix, np.ndarray]:
    """Rows of PSD-triangle cones (upper triangle by columns, off-diagonals times sqrt 2) as CVXOPT's full n x n blocks."""
    packed_rows, scales, offset = [], [], 0
    for n in sizes:
        j, i = np.divmod(np.arange(n * n), n)  # CVXOPT's block: column-major, entry (i, j) at j * n + i
        upper, lower = np.minimum(i, j), np.maximum(i, j)
        packed_rows.append(offset + lower * (lower + 1) // 2 + upper)  # that entry's row in the packed triangle
        scales.append(np.where(i == j, 1.0, 1.0 / np.sqrt(2.0)))
        offset += n * (n + 1) // 2
    packed, scale = np.concatenate(packed_rows), np.concatenate(scales)
    return sp.diags(scale) @ A[packed], scale * b[packed]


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
