"""Re-partitioning the tube of a failed mode map when simulation says the failure is the sets' looseness.

The event-triggered search's counterpart of the time-triggered re-partitioning (nnltl.reach.repartition,
docs/semantics.md "Re-partitioning a later reach set"). Sampled initial states are run under the failed mode map by
the supervisor itself (nnltl.compose.supervisor.Supervisor.simulate). The failure is **looseness** when no simulated
run fails: none is rejected, leaves the workspace, is not done by the horizon cap or blows up, and none reaches a state
the map lacks by the failing step (it only ever withholds the refinement). Then, per step t and DFA state q, the box
of the simulated x_t of the runs in q is what the tube's pieces of q at step t are measured against
(nnltl.reach.repartition.box_looseness of the joint box of q's live pieces); the tube is continued, under the same
mode map, from the first step k at which some state's pieces are `repartition_looseness` times wider than its
simulated states: layer k's live pieces are handed to the tighter backend, which cuts each again within its budget,
from absolute time k. Sound: every true trajectory in DFA state q at step k is in one of q's pieces (the tube's
invariant), and the cut pieces cover each piece, so it is in one of them; from there the tube's own induction goes on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nnltl.compose.supervisor import Status, SupervisedRun, Supervisor
from nnltl.compose.tube import FailedRun, Piece
from nnltl.problem.automaton import PrunedDFA, good_prefix_states
from nnltl.problem.problem import Problem
from nnltl.reach.repartition import box_looseness, pieces

FAILING = frozenset({Status.REJECTED, Status.LEFT_WORKSPACE, Status.HORIZON_CAP, Status.INVALID_STATE})
Spread = list[dict[str, np.ndarray]]  # per step t, per DFA state q: the (2, n) box (lo, hi) of the simulated x_t in q


@dataclass(frozen=True)
class Restart:
    """Where a failed run of the tube is continued: its step k, the DFA state whose pieces were loosest there, how
    loose (box_looseness) and how many zonotope pieces layer k's live sets had before the tighter backend cut them."""

    run: FailedRun
    step: int
    state: str
    looseness: float
    pieces: int

    def to_dict(self) -> dict[str, object]:
        return {
            "restart_step": self.step,
            "state": self.state,
            "looseness": round(self.looseness, 3),
            "pieces": self.pieces,
            "mode": dict(self.run.mode),
        }


def simulate(problem: Problem, pruned: PrunedDFA, run: FailedRun, horizon_cap: int, x0: np.ndarray) -> SupervisedRun:
    """The sampled initial states x0 (k, n) under the supervisor of the failed run's mode map."""
    supervisor = Supervisor(pruned.dfa, problem.labeller, problem.controllers, run.mode, problem.system, horizon_cap)
    return supervisor.simulate(x0)


def loose(sim: SupervisedRun, step: int) -> bool:
    """No simulated run shows a failure of the mode map (a failing status at any step, or a state the map lacks
    by the failing `step`)."""
    return not any(
        s in FAILING or (s is Status.NO_MODE and end <= step) for s, end in zip(sim.status, sim.end_step, strict=True)
    )


def spread(sim: SupervisedRun, before: int) -> Spread:
    """Per step t < before (and simulated), per DFA state: the box of the finite simulated states in it."""
    out: Spread = []
    for t in range(min(before, len(sim.states))):
        x, q = sim.states[t], sim.dfa_states[t]
        boxes = {}
        for state in {s for s in q if s is not None}:
            rows = x[(q == state) & np.isfinite(x).all(axis=1)]
            if len(rows):
                boxes[str(state)] = np.stack([rows.min(axis=0), rows.max(axis=0)])
        out.append(boxes)
    return out


def cut_step(
    layers: Sequence[Sequence[Piece]], boxes: Spread, good: frozenset[str], factor: float, before: int
) -> tuple[int, str, float] | None:
    """The first step k (0 < k < before, k kept in `layers` and `boxes`) at which the live pieces of some DFA state
    are more than `factor` times wider than its simulated states (box_looseness of their joint box; a state no run
    is in at k is not measured), with that state and its looseness; None when no step is that loose."""
    for k in range(1, min(before, len(layers), len(boxes))):
        worst: tuple[float, str] | None = None
        for q, box in sorted(boxes[k].items()):
            sets = [p.set.bounds() for p in layers[k] if p.state == q and q not in good]
            if not sets:
                continue
            value = box_looseness(np.min([lo for lo, _ in sets], axis=0), np.max([hi for _, hi in sets], axis=0), box)
            if value > factor and (worst is None or value > worst[0]):
                worst = (value, q)
        if worst is not None:
            return k, worst[1], worst[0]
    return None


def find_restart(
    problem: Problem, pruned: PrunedDFA, runs: Sequence[FailedRun], horizon_cap: int, x0: np.ndarray, factor: float
) -> Restart | None:
    """The first failed run (in search order) that simulation shows is only loose and that has a cut step, and where
    it is continued; None when there is none (factor 0: never)."""
    if factor <= 0 or not len(x0):
        return None
    good = good_prefix_states(pruned)
    for run in runs:
        step = run.failure.step
        sim = simulate(problem, pruned, run, horizon_cap, x0)
        if not loose(sim, step):
            continue
        found = cut_step(run.layers, spread(sim, step), good, factor, step)
        if found is not None:
            k, state, value = found
            count = sum(pieces(p.set) for p in run.layers[k] if p.state not in good)
            return Restart(run, k, state, value, count)
    return None
