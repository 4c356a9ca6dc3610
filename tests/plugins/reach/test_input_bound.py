"""lp's sets never looser than what the input box allows: random loops with wide input boxes and saturating controllers."""

import dataclasses
from itertools import islice

import numpy as np
import pytest

from nnltl.problem.plant import LinearSystem
from nnltl.sets import Box, ConvexSet, Ellipsoid, Polytope, Zonotope
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import published_sdp, random_controller

STEPS = 6
# max_generators "n": the state dimension (every generator boxed into the pad each step)
SETTINGS = [
    dict(partition="none"),
    dict(budget=4),
    dict(budget=4, unroll_steps=2, lower_slope="adaptive"),
    dict(budget=2, time_splits=1),
    dict(budget=2, max_generators="n"),
    dict(budget=2, time_budget=4),
]


def _lp(settings: dict, n: int, x0: ConvexSet) -> LPReach:
    return LPReach(**{k: n if v == "n" else v for k, v in settings.items()})


def _loop(seed: int):
    """A random loop: A, B (time-varying for odd seeds), wide input boxes (one limit infinite for seeds divisible by 3),
    a controller with large weights (the clip active on most of the set), and X0 by seed % 4 a box, a zonotope, an
    ellipsoid or a box cut by a halfspace (a polytope)."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 5)), int(rng.integers(1, 3))
    steps = STEPS if seed % 2 else 1
    A = np.eye(n) + 0.3 * rng.standard_normal((steps, n, n))
    B = rng.standard_normal((steps, n, m))
    c = 0.1 * rng.standard_normal((steps, n))
    u_max = rng.uniform(2.0, 8.0, size=m)
    system = LinearSystem.create(
        A[0] if steps == 1 else A, B[0] if steps == 1 else B, -u_max, u_max, c[0] if steps == 1 else c
    )
    if seed % 3 == 0:  # no lower limit on input 0 (configs refuse it; a system built in memory may have it)
        system = dataclasses.replace(system, u_lo=np.r_[-np.inf, system.u_lo[1:]])
    controller = random_controller(rng, n, m, hidden=(8, 8), scale=3.0)
    centre = rng.standard_normal(n)
    kind = seed % 4
    if kind == 1:
        x0: ConvexSet = Zonotope(centre, 0.3 * rng.standard_normal((n, n + 1)))
    elif kind == 2:
        F = 0.3 * rng.standard_normal((n, n))
        x0 = Ellipsoid(centre, F @ F.T + 0.01 * np.eye(n))
    else:
        x0 = Box.from_center(centre, rng.uniform(0.1, 0.5, size=n))
        if kind == 3:  # the box cut by a halfspace through its centre
            d = rng.standard_normal(n)
            x0 = Polytope(np.vstack([np.eye(n), -np.eye(n), d]), np.r_[x0.hi, -x0.lo, d @ centre])
    return system, controller, x0


def controller_free_box(system: LinearSystem, t: int, s: ConvexSet) -> tuple[np.ndarray, np.ndarray]:
    """The box of A S (+) B U (+) c, by S's support function (infinite limits: unbounded where B uses them)."""
    A, B, c = system.matrices(t)
    eye = np.eye(len(c))
    with np.errstate(invalid="ignore"):
        lo_u, hi_u = B * system.u_lo, B * system.u_hi
    used = B != 0.0
    b_lo = np.where(used, np.minimum(lo_u, hi_u), 0.0).sum(axis=1)
    b_hi = np.where(used, np.maximum(lo_u, hi_u), 0.0).sum(axis=1)
    return -s.support(-eye @ A) + b_lo + c, s.support(eye @ A) + b_hi + c


def _slack(*arrays: np.ndarray) -> np.ndarray:
    """Round-off allowance: well above the 1e-9 pads, far below any looseness that matters."""
    return 1e-6 * (1.0 + sum(np.abs(np.where(np.isfinite(a), a, 0.0)) for a in arrays))


@pytest.mark.parametrize("settings", SETTINGS)
@pytest.mark.parametrize("seed", range(8))
def test_lp_sets_hold_every_simulated_state(seed, settings):
    system, controller, x0 = _loop(seed)
    traj = system.simulate(controller, x0.sample(2000, np.random.default_rng(seed)), STEPS)
    for t, R in enumerate(islice(_lp(settings, system.n_states, x0).reach(system, controller, x0), STEPS), start=1):
        assert R.contains_points(traj[t]).all(), f"step {t}: a simulated state is outside lp's set"


@pytest.mark.parametrize("settings", SETTINGS)
@pytest.mark.parametrize("seed", range(8))
def test_lp_box_never_wider_than_interval_or_the_controller_free_bound(seed, settings):
    system, controller, x0 = _loop(seed)
    lp = islice(_lp(settings, system.n_states, x0).reach(system, controller, x0), STEPS)
    interval = IntervalReach().reach(system, controller, x0.bounding_box())
    previous: ConvexSet = x0
    for t, (R, box) in enumerate(
        zip(lp, interval, strict=False)
    ):  # interval's reach is endless: lp's steps set the length
        lo, hi = R.bounds()
        f_lo, f_hi = controller_free_box(system, t, previous)
        assert np.all(lo >= f_lo - _slack(f_lo)) and np.all(hi <= f_hi + _slack(f_hi)), (
            f"step {t + 1}: lp's box [{lo}, {hi}] sticks out of the controller-free bound's [{f_lo}, {f_hi}]"
        )
        assert np.all(lo >= box.lo - _slack(box.lo)) and np.all(hi <= box.hi + _slack(box.hi)), (
            f"step {t + 1}: lp's box [{lo}, {hi}] sticks out of interval's [{box.lo}, {box.hi}]"
        )
        previous = R


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2, 3])
def test_sdp_box_never_wider_than_interval_or_the_controller_free_bound_and_sound(seed):
    pytest.importorskip("cvxpy")

    system, controller, x0 = _loop(seed)  # a box, an ellipsoid, a polytope
    steps = 3
    traj = system.simulate(controller, x0.sample(1000, np.random.default_rng(seed)), steps)
    sdp = islice(
        published_sdp(output="box", solver="CLARABEL", zonotope_bounds=False).reach(system, controller, x0), steps
    )
    interval = IntervalReach().reach(system, controller, x0.bounding_box())
    previous: ConvexSet = x0
    for t, (R, box) in enumerate(
        zip(sdp, interval, strict=False)
    ):  # interval's reach is endless: sdp's steps set the length
        assert R.contains_points(traj[t + 1]).all(), f"step {t + 1}: a simulated state is outside sdp's set"
        f_lo, f_hi = controller_free_box(system, t, previous)
        assert np.all(R.lo >= f_lo - _slack(f_lo)) and np.all(R.hi <= f_hi + _slack(f_hi)), (
            f"step {t + 1}: sdp sticks out of the controller-free bound"
        )
        assert np.all(R.lo >= box.lo - _slack(box.lo)) and np.all(R.hi <= box.hi + _slack(box.hi)), (
            f"step {t + 1}: sdp sticks out of interval's box"
        )
        previous = R


@pytest.mark.parametrize("seed", range(8))
def test_interval_box_lies_in_the_controller_free_bound_of_its_previous_box(seed):
    system, controller, x0 = _loop(seed)
    previous: ConvexSet = x0.bounding_box()
    for t, box in enumerate(islice(IntervalReach().reach(system, controller, previous), STEPS)):
        f_lo, f_hi = controller_free_box(system, t, previous)
        assert np.all(box.lo >= f_lo - _slack(f_lo)) and np.all(box.hi <= f_hi + _slack(f_hi)), f"step {t + 1}"
        previous = box
