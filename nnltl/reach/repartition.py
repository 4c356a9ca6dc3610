"""Re-partitioning a later reach set: where a loose attempt is restarted, measured against simulated states.

An attempt whose failure simulation shows is only the sets' looseness (nnltl.compose.counterexample) can be
continued from its own R_k: R_k contains every state reachable at step k, so the reach sets computed from any cover
of R_k (its pieces cut again within a tighter backend's budget) from absolute time t0 + k contain every state
reachable after k (docs/semantics.md, "Re-partitioning a later reach set"). Where to cut is measured: the first step
whose set is wider than the sampled trajectories' box by the backend's `repartition_looseness` factor (geometric
mean over the state dims of the width ratios), before the error of the relaxation has compounded.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from nnltl.reach.trace import SetTrace
from nnltl.sets import ConvexSet, ZonotopeUnion


def looseness(R: ConvexSet, spread: np.ndarray) -> float:
    """How much wider R's bounding box is than the sampled states' box spread (2, n): the geometric mean over the
    dims of the width ratios (a sampled width is floored at 1e-6 of R's, so a dim the samples collapse in counts
    as no more than 1e6)."""
    return box_looseness(*R.bounds(), spread)


def box_looseness(lo: np.ndarray, hi: np.ndarray, spread: np.ndarray) -> float:
    """looseness of the box [lo, hi] (a set's bounds, or the joint bounds of several sets)."""
    width = np.maximum(hi - lo, 1e-12)
    sampled = np.maximum(spread[1] - spread[0], 1e-6 * width)
    return float(np.exp(np.mean(np.log(width / sampled))))


def cut_step(sets: SetTrace, spread: Sequence[np.ndarray], factor: float, before: int, after: int = 0) -> int | None:
    """The step k (after < k < before, R_1..R_k all kept in `sets`, a sampled box known at k) at which to re-partition:
    the first whose set is looser than `factor` (looseness); None when no such step is. `after`: the step an earlier
    re-partitioning of the same attempt cut at (the sets up to it are that attempt's, already cut there)."""
    for expected, (t, R) in enumerate(sets.items(), start=1):
        if t != expected or t >= before or t > len(spread):
            return None
        if t > after and looseness(R, spread[t - 1]) > factor:
            return t
    return None


def pieces(R: ConvexSet) -> int:
    """How many pieces a reach set is the union of (1 for a single set)."""
    return len(R.centers) if isinstance(R, ZonotopeUnion) else 1
