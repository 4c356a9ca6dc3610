"""Early stop of the tube by an invariant box (nnltl.compose.tube with nnltl.reach.fixed_point), checked by sampling."""

import numpy as np
import pytest

import nnltl.compose.tube as tube_module
from nnltl.compose.tube import EventStrategy, TubeFailure, TubeVerifier
from nnltl.compose.verdict import Outcome
from nnltl.problem.automaton import PrunedDFA, build_dfa
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.reach.fixed_point import FixedPointCheck, FixedPointSettings
from nnltl.sets import Box
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import affine_controller

L2 = {"lo": [3.0, 2.0], "hi": [4.0, 4.0]}
X0 = Box([-0.4, 2.6], [0.4, 3.4])
CAP = 200


def settle(target, formula="F l2"):
    """The single integrator under one controller that steers every point to `target` (l2 is the goal of F l2)."""
    lab = make_labeller({"l2": L2}, {"lo": [-2, -2], "hi": [7, 7]}, [0, 1], 2)
    xi = affine_controller(0.8 * np.eye(2), np.asarray(target, float), name="xi1")
    problem = Problem(single_integrator(2, 1.0, 1.0), {"xi1": xi}, lab, X0, formula, {})
    dfa = build_dfa(ProgressionDFABuilder(), formula, lab.names, lab.label_alphabet)
    return problem, dfa, PrunedDFA(dfa, lab.feasible)


def run(problem, pruned, every=5):
    verifier = TubeVerifier(problem, pruned, LPReach(budget=4), CAP, fixed_point=FixedPointSettings(every=every))
    result = verifier.run(dict.fromkeys(pruned.dfa.states, "xi1"))
    return result, verifier, getattr(result, "state", None)


def broken_claims(problem, dfa, q, box, rng):
    """What sampling says against a proof: points of the box the closed loop maps out of it, and points of the box
    (or of their images) whose label moves the DFA out of q."""
    xi = problem.controllers["xi1"]
    points = np.vstack([box.sample(20_000, rng), box.lo, box.hi])
    after = problem.system.step(points, xi(points), 0)
    labels = problem.labeller.labels(np.vstack([points, after]))
    return int((~box.contains_points(after)).sum()), sum(dfa.step(q, s) != q for s in labels)


def test_a_tube_that_settles_away_from_the_goal_stops_early_with_a_proof_that_sampling_confirms():
    problem, dfa, pruned = settle([1.5, 3.0])
    result, verifier, q = run(problem, pruned)
    assert isinstance(result, TubeFailure) and result.outcome is Outcome.GOAL_NOT_REACHED
    assert result.invariant is not None and result.step == result.invariant.step < CAP
    assert "can never reach a good prefix" in result.detail and result.to_dict()["invariant"]["step"] == result.step
    assert verifier.fixed_point_checks >= 1
    box = result.invariant.box
    assert broken_claims(problem, dfa, q, box, np.random.default_rng(0)) == (0, 0)
    x = X0.sample(2000, np.random.default_rng(1))  # true runs from X0: inside the box from the proof's step on
    for t in range(CAP):
        if t >= result.step:
            assert box.contains_points(x).all(), t
        x = problem.system.step(x, problem.controllers["xi1"](x), t)


def test_without_the_check_the_same_tube_runs_to_the_horizon_cap():
    problem, _, pruned = settle([1.5, 3.0])
    result, verifier, _ = run(problem, pruned, every=0)
    assert isinstance(result, TubeFailure) and result.step == CAP and result.invariant is None
    assert verifier.fixed_point_checks == 0


def test_a_box_that_may_read_a_moving_symbol_proves_nothing():
    """The runs settle just short of l2's facet (x < 3 for ever): the box about them reaches into l2, so it is no
    proof, although no run ever reaches l2."""
    problem, _, pruned = settle([3.0 - 1e-4, 3.0])
    result, _, _ = run(problem, pruned)
    assert isinstance(result, TubeFailure) and result.invariant is None and result.step == CAP


def test_a_tube_that_reaches_the_goal_is_verified_with_the_check_on():
    problem, _, pruned = settle([3.5, 3.0])
    result, _, _ = run(problem, pruned, every=1)
    assert isinstance(result, EventStrategy)


def test_sampling_catches_a_proof_that_ignores_the_moving_symbols(monkeypatch):
    """A deliberate breakage: the check is told that no symbol moves the DFA on. It then 'proves' the runs that
    settle at l2's facet stuck, with a box that reaches into l2, and the sampled claims find it out."""

    class IgnoresMovingSymbols(FixedPointCheck):
        def __init__(self, settings, backend, system, controller, labeller, goal, t0):
            super().__init__(settings, backend, system, controller, labeller, frozenset(), t0)

    monkeypatch.setattr(tube_module, "FixedPointCheck", IgnoresMovingSymbols)
    problem, dfa, pruned = settle([3.0 - 1e-4, 3.0])
    result, _, q = run(problem, pruned)
    assert result.invariant is not None
    _, moving = broken_claims(problem, dfa, q, result.invariant.box, np.random.default_rng(0))
    assert moving > 0


@pytest.mark.parametrize("target", [[1.5, 3.0], [0.0, 0.0], [5.5, 5.5]])
def test_every_proof_holds_by_sampling(target):
    problem, dfa, pruned = settle(target)
    result, _, q = run(problem, pruned)
    assert isinstance(result, TubeFailure) and result.invariant is not None
    assert broken_claims(problem, dfa, q, result.invariant.box, np.random.default_rng(2)) == (0, 0)
