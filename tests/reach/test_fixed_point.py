"""Early stop by an invariant box, and the memory bound of long attempts (nnltl.reach.fixed_point, nnltl.reach.trace)."""

import numpy as np
import pytest

from nnltl.compose.validation import validate
from nnltl.compose.verdict import Outcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.errors import ConfigError
from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.plant import LinearSystem, single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.reach.fixed_point import FixedPointSettings
from nnltl.sets import Box
from nnltl_plugins.dfa.mona import MonaDFABuilder
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import affine_controller

REGIONS = {"l1": {"lo": [2.4, 2.4], "hi": [3.6, 3.6]}, "l2": {"lo": [4.3, 0.2], "hi": [5.9, 1.8]}}
X0 = Box([-0.2, -0.2], [0.2, 0.2])


def setup(target, system=None, cap=400, **kw):
    """F l2 with one controller that steers the single integrator to `target` (l2 is reached iff target is in it)."""
    lab = make_labeller(REGIONS, {"lo": [-1, -1], "hi": [7, 7]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("F l2", lab.names)
    controller = affine_controller(0.5 * np.eye(2), np.asarray(target, float), name="xi2")
    system = system or single_integrator(2, 1.0, 1.0)
    problem = Problem(system, {"xi2": controller}, lab, X0, "F l2", {})
    verifier = EdgeVerifier(problem, PrunedDFA(dfa, lab.feasible), LPReach(budget=1), cap, **kw)
    return verifier, problem, dfa, dfa.initial, dfa.step(dfa.initial, frozenset({"l2"}))


def test_a_closed_loop_that_settles_away_from_the_goal_stops_early_with_an_invariant_box():
    v, problem, _, q0, q1 = setup([3.0, 3.0], fixed_point=FixedPointSettings(every=10))
    a = v.attempt(q0, q1, "xi2", X0)
    assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step < 400 and a.invariant.step == a.step
    box = a.invariant.box
    lo, hi = a.final_set.bounds()
    assert np.all(lo >= box.lo) and np.all(hi <= box.hi)  # R_step lies in the box
    points = box.sample(20_000, np.random.default_rng(0))  # and the true closed loop maps the box into itself
    after = problem.system.step(points, problem.controllers["xi2"](points), 0)
    assert box.contains_points(after).all()
    assert not box.is_disjoint_from_box(np.array([2.4, 2.4]), np.array([3.6, 3.6]))  # it holds l1 ...
    assert box.is_disjoint_from_box(np.array([4.3, 0.2]), np.array([5.9, 1.8]))  # ... and misses the goal l2


def test_without_fixed_point_checks_the_attempt_runs_to_the_cap():
    v, *_, q0, q1 = setup([3.0, 3.0], cap=150, fixed_point=FixedPointSettings(every=0))
    a = v.attempt(q0, q1, "xi2", X0)
    assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step == 150 and a.invariant is None


def test_a_reachable_goal_is_verified_as_before():
    v, *_, q0, q1 = setup([5.1, 1.0], fixed_point=FixedPointSettings(every=2))
    a = v.attempt(q0, q1, "xi2", X0)
    assert a.verified and a.invariant is None


def test_a_time_varying_system_is_never_stopped_by_a_box():
    A = np.stack([np.eye(2)] * 200)
    B = np.stack([np.eye(2)] * 200)
    system = LinearSystem.create(A, B, [-1, -1], [1, 1])
    v, *_, q0, q1 = setup([3.0, 3.0], system=system, cap=100, fixed_point=FixedPointSettings(every=5))
    a = v.attempt(q0, q1, "xi2", X0)
    assert a.step == 100 and a.invariant is None


def test_a_long_attempt_keeps_at_most_keep_sets_sets():
    v, *_, q0, q1 = setup([3.0, 3.0], cap=300, keep_sets=16, fixed_point=FixedPointSettings(every=0))
    a = v.attempt(q0, q1, "xi2", X0)
    assert len(a.sets) == 300 and len(a.sets.items()) <= 16 and a.sets.items()[-1][0] == 300


def test_validation_checks_the_kept_steps_and_counts_the_others():
    v, problem, dfa, q0, q1 = setup([5.1, 1.0], keep_sets=3)
    a = v.attempt(q0, q1, "xi2", X0)
    assert a.verified and a.horizon > 3 and not a.sets.complete
    report = validate(problem, dfa, [a], 2000, np.random.default_rng(0))
    assert report.clean and report.unchecked_steps == a.horizon - len(a.sets.items())  # steps, not samples


@pytest.mark.parametrize("bad", [dict(every=-1), dict(margin=-0.1), dict(floor=0.0)])
def test_bad_fixed_point_settings_are_refused(bad):
    with pytest.raises(ConfigError):
        FixedPointSettings(**bad)
