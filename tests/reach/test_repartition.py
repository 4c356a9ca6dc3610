"""Re-partitioning a later reach set: the continuation from a cover of R_k contains every sampled state after k, and
the two ways to get it wrong (a piece of the cover dropped, the continuation started at the wrong time) are caught."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from nnltl.problem.plant import LinearSystem
from nnltl.reach.repartition import cut_step, looseness, pieces
from nnltl.reach.trace import SetTrace
from nnltl.sets import Box, ConvexSet, ZonotopeUnion
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import random_controller, random_system

K, AFTER = 3, 4  # re-partition R_3, check the 4 steps after it


def time_varying(rng: np.random.Generator, n: int, steps: int) -> LinearSystem:
    """A system whose dynamics differ strongly from step to step (a rotation of a different angle each step)."""
    angles = rng.uniform(-1.5, 1.5, size=steps)
    A = np.stack([np.eye(n) for _ in angles])
    for t, a in enumerate(angles):
        A[t, :2, :2] = 0.95 * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return LinearSystem.create(A, 0.5 * rng.standard_normal((n, 1)), [-1.0], [1.0], 0.1 * rng.standard_normal(n))


def continuation(backend, system, controller, x0: ConvexSet, cover=lambda R: R, start=K) -> list[ConvexSet]:
    """R_{K+1} .. R_{K+AFTER}: the backend's sets from cover(R_K), started at absolute time `start`."""
    R_k = next(itertools.islice(backend.reach(system, controller, x0), K - 1, None))
    tighter = backend.refined()
    return list(itertools.islice(tighter.reach(system, controller, cover(R_k), start), AFTER))


def escapes(sets: list[ConvexSet], system, controller, x0: ConvexSet, rng: np.random.Generator) -> int:
    """Sampled states at steps K+1 .. K+AFTER outside the set of that step."""
    traj = system.simulate(controller, x0.sample(3000, rng), K + AFTER)
    return sum(int((~R.contains_points(traj[K + j + 1])).sum()) for j, R in enumerate(sets))


def backend(name: str):
    if name == "lp":
        return LPReach(partition="uniform", budget=4)
    return IntervalReach(partition="uniform", budget=4)


@pytest.mark.parametrize("name", ["lp", "interval"])
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("varying", [False, True])
def test_the_continuation_from_a_cover_of_r_k_contains_every_sampled_state(name, seed, varying):
    rng = np.random.default_rng(seed)
    n = 3
    system = time_varying(rng, n, K + AFTER) if varying else random_system(rng, n, 1)
    controller = random_controller(rng, n, 1, hidden=(8, 8))
    x0 = Box.from_center(rng.standard_normal(n), rng.uniform(0.2, 0.5, size=n))
    sets = continuation(backend(name), system, controller, x0)
    assert escapes(sets, system, controller, x0, rng) == 0


def drop_piece(R: ConvexSet) -> ConvexSet:
    """R_k without its first piece: no longer a cover of the reachable set."""
    assert isinstance(R, ZonotopeUnion) and pieces(R) > 1
    return ZonotopeUnion(R.centers[1:], R.generator_batch[1:])


@pytest.mark.parametrize("seed", range(4))
def test_a_cover_missing_a_piece_is_caught(seed):
    rng = np.random.default_rng(seed)
    system, controller = random_system(rng, 3, 1), random_controller(rng, 3, 1, hidden=(8, 8))
    x0 = Box.from_center(rng.standard_normal(3), np.full(3, 0.5))
    sets = continuation(backend("lp"), system, controller, x0, cover=drop_piece)
    assert escapes(sets, system, controller, x0, rng) > 0


@pytest.mark.parametrize("seed", range(4))
def test_a_continuation_started_at_the_wrong_time_is_caught(seed):
    rng = np.random.default_rng(seed)
    system = time_varying(rng, 3, K + AFTER)
    controller = random_controller(rng, 3, 1, hidden=(8, 8))
    x0 = Box.from_center(rng.standard_normal(3), np.full(3, 0.3))
    sets = continuation(backend("lp"), system, controller, x0, start=0)  # the dynamics of steps 0.. instead of K..
    assert escapes(sets, system, controller, x0, rng) > 0


def test_looseness_is_the_geometric_mean_of_the_width_ratios():
    R = Box(np.zeros(2), np.array([4.0, 1.0]))
    assert looseness(R, np.array([[0.0, 0.0], [1.0, 1.0]])) == pytest.approx(2.0)  # ratios 4 and 1
    assert looseness(R, np.array([[0.0, 0.0], [4.0, 1.0]])) == pytest.approx(1.0)


def test_cut_step_is_the_first_loose_step_before_the_failure_and_after_an_earlier_cut():
    spread = [np.array([[0.0], [1.0]])] * 6
    sets = SetTrace(Box(np.zeros(1), np.array([w])) for w in (1.0, 1.5, 3.0, 2.0, 5.0, 9.0))
    assert cut_step(sets, spread, 2.0, before=6) == 3
    assert cut_step(sets, spread, 2.0, before=6, after=3) == 5
    assert cut_step(sets, spread, 2.0, before=3) is None  # none as loose before the failing step
    assert cut_step(sets, spread[:2], 2.0, before=6) is None  # no sampled box at step 3
    thinned = SetTrace((Box(np.zeros(1), np.array([w])) for w in (1.0, 1.5, 3.0, 2.0, 5.0)), limit=2)
    assert cut_step(thinned, spread, 2.0, before=6) is None  # R_1.. not all kept: nothing to replay
