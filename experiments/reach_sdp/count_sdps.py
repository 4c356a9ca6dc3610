"""Run `python -m nnltl ...` and report how many SDPs reach=sdp solved, their sizes and the time in the solver.

    python experiments/reach_sdp/count_sdps.py +experiment=case1 reach=sdp tracking=none plots.enabled=false

Counts every StepSDP solve (one per facet or ellipsoid, retries included) with its LMI size D (= the number of
lifted coordinates), the seconds spent in cvxpy's solve (compilation + solver; wall and CPU time of this process) and, of
those, in the solver itself (cvxpy's solver_stats.solve_time); printed as one line when the process exits.
Only this process's solves are counted: add `reach.workers=1` (the default `auto` solves them in forked workers).
"""

from __future__ import annotations

import atexit
import sys
import time
from collections import Counter

from nnltl.run.app import cli
from nnltl_plugins.reach import sdp_problem

COUNTS: Counter = Counter()
SIZES: Counter = Counter()


def _counting(solve):
    def wrapped(self, *args, **kwargs):
        start, cpu = time.perf_counter(), time.process_time()
        try:
            return solve(self, *args, **kwargs)
        finally:
            COUNTS["sdps"] += 1
            COUNTS["seconds"] += time.perf_counter() - start
            COUNTS["cpu_seconds"] += time.process_time() - cpu
            stats = self.problem.solver_stats
            COUNTS["solver_seconds"] += (stats.solve_time or 0.0) if stats is not None else 0.0
            SIZES[self.net.dim] += 1

    return wrapped


def report() -> None:
    sizes = ", ".join(f"D={d}: {k}" for d, k in sorted(SIZES.items()))
    print(
        f"SDPs solved: {COUNTS['sdps']}, {COUNTS['seconds']:.1f} s in solve() ({COUNTS['cpu_seconds']:.1f} s of CPU; "
        f"{COUNTS['solver_seconds']:.1f} s in the solver); "
        f"sizes {sizes}",
        file=sys.stderr,
    )


if __name__ == "__main__":
    sdp_problem.StepSDP._solve = _counting(sdp_problem.StepSDP._solve)
    atexit.register(report)
    cli()
