"""Where a Reach-SDP solve's time goes on case I's X0 under xi2, and Clarabel against CVXOPT (experiments/README.md, "Reach-SDP").

    python experiments/reach_sdp/solvers.py sdp 1 2 3 4 6    # the first SDP of step k from the recorded box R_k: CPU s per solver and coupling
    python experiments/reach_sdp/solvers.py timers 6         # Clarabel's own timers for that SDP (coupling none)
    python experiments/reach_sdp/solvers.py step 6           # one whole step from R_k: CPU s and widths per coupling and solver

R_k: the boxes of `case1_xi2_sdp_parallelotope.json` (the bench's record of the parallelotope run).
Each step starts from a box, so these are the SDPs of a run that re-boxes at step k, not of the run itself.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from hydra.utils import instantiate
from omegaconf import OmegaConf

import nnltl_plugins.reach.sdp_problem as sdp_problem
from nnltl.config.paths import PROJECT_ROOT
from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.sets import Box
from nnltl_plugins.reach import sdp_solvers

HERE = Path(__file__).resolve().parent
SYSTEM = quadrotor(0.1)
CONTROLLER = NNController.load("xi2", PROJECT_ROOT / "experiments/uav/controllers/xi2.onnx")
BOXES = json.loads((HERE / "case1_xi2_sdp_parallelotope.json").read_text())["steps"]
CONFIG = OmegaConf.load(PROJECT_ROOT / "conf/reach/sdp.yaml")
SOLVES = {
    "CLARABEL": (sdp_solvers.solve_with_clarabel, dict(CONFIG.solver_options.CLARABEL)),
    "CVXOPT": (sdp_solvers.solve_with_cvxopt, dict(CONFIG.solver_options.CVXOPT)),
}


class FirstSDP(Exception):
    """Raised by the stand-in solve to stop the step after its first SDP, carrying the problem."""


def _first_sdp(k: int, coupling: str) -> cp.Problem:
    def capture(problem: cp.Problem, options: dict) -> None:
        raise FirstSDP(problem)

    original = sdp_problem.solve_with_clarabel
    sdp_problem.solve_with_clarabel = capture
    try:
        _step(k, coupling=coupling)
    except FirstSDP as found:
        return found.args[0]
    finally:
        sdp_problem.solve_with_clarabel = original
    raise RuntimeError("the step solved no SDP")


def _step(k: int, **settings) -> Box:
    box = BOXES[k - 1]["reach"]
    backend = instantiate(CONFIG, **settings)
    return next(backend.reach(SYSTEM, CONTROLLER, Box(box["lo"], box["hi"]))).bounding_box()


def sdp(steps: list[int]) -> None:
    for k in steps:
        for coupling in ("none", "all"):
            problem = _first_sdp(k, coupling)
            data, _, _ = problem.get_problem_data(cp.CLARABEL)
            times = []
            for name, (solve, options) in SOLVES.items():
                cpu = time.process_time()
                solve(problem, options)
                times.append(f"{name} {time.process_time() - cpu:.2f} s ({problem.status}, {problem.value:.6f})")
            print(
                f"step {k}, coupling {coupling}: D = {data['dims'].psd[0]}, {data['c'].size} variables; "
                + "; ".join(times),
                flush=True,
            )


def timers(k: int) -> None:
    problem = _first_sdp(k, "none")
    data, chain, _ = problem.get_problem_data(cp.CLARABEL)
    c = data["c"]
    solver = clarabel.DefaultSolver(
        sp.csc_array((c.size, c.size)),
        c,
        data["A"],
        data["b"],
        dims_to_solver_cones(data["dims"]),
        chain.solver.parse_solver_opts(False, SOLVES["CLARABEL"][1]),
    )
    solver.solve()
    solver.print_timers()


def step(k: int) -> None:
    for coupling, solver in (
        ("all", "CLARABEL"),
        ("all", "CVXOPT"),
        ("layer", "CVXOPT"),
        ("none", "CLARABEL"),
        ("none", "CVXOPT"),
    ):
        cpu = time.process_time()
        box = _step(k, coupling=coupling, solver=solver)
        print(
            f"coupling {coupling}, {solver}: {time.process_time() - cpu:.1f} s of CPU, widths {np.round(box.hi - box.lo, 5).tolist()}",
            flush=True,
        )


if __name__ == "__main__":
    mode, args = sys.argv[1], [int(a) for a in sys.argv[2:]]
    {"sdp": lambda: sdp(args), "timers": lambda: timers(args[0]), "step": lambda: step(args[0])}[mode]()
