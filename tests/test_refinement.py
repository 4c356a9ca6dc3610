"""Refinement on conservatism: a failed edge whose simulated trajectories satisfy the rule is retried tighter."""

from collections.abc import Iterator

import numpy as np

from nnltl.compose.counterexample import SubtaskSimulator
from nnltl.compose.edge_rule import EdgeRule
from nnltl.compose.verdict import Outcome, Refinement
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.network import NNController
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.reach.backend import ReachBackend
from nnltl.sets import Box
from nnltl_plugins.dfa.mona import MonaDFABuilder
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import affine_controller

REGIONS = {"l1": {"lo": [4, 4], "hi": [5, 5]}, "l2": {"lo": [0, 4], "hi": [1, 5]}}
X0 = Box([0.1, 0.1], [0.3, 0.3])
LOOSE = [Box([-0.5, 0.5], [2.5, 4.5])] * 4  # straddles l2 at every step: forbidden, but only by looseness
TIGHT = [Box([0.1 + k, 0.1 + k], [0.3 + k, 0.3 + k]) for k in range(1, 5)]  # the true sets: inside l1 at step 4


class Levels(ReachBackend):
    """Scripted sets per refinement level, loosest first; `refined()` drops the first level."""

    name = "levels"

    def __init__(self, levels: list[list[Box]]):
        self.levels = levels

    def reach(self, system, controller, initial_set, t0=0) -> Iterator[Box]:
        yield from self.levels[0]
        while True:
            yield self.levels[0][-1]

    def refined(self) -> "Levels | None":
        return Levels(self.levels[1:]) if len(self.levels) > 1 else None

    def settings(self) -> dict:
        return {"levels_left": len(self.levels)}


def verifier(backend: ReachBackend, velocity=(1.0, 1.0)) -> tuple[EdgeVerifier, str, str]:
    """Single integrator moving by `velocity` per step (a constant, as an affine network with K = 0)."""
    lab = make_labeller(REGIONS, {"lo": [-1, -1], "hi": [6, 6]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("F l2 & (!l2 U l1)", lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    (W1, b1, _), (W2, _, _) = affine_controller(np.zeros((2, 2)), np.zeros(2)).affine_layers()
    controller = NNController("xi1", [(W1, b1, True), (W2, np.asarray(velocity, float), False)])
    problem = Problem(single_integrator(2, 1.0, 3.0), {"xi1": controller}, lab, X0, "F l2 & (!l2 U l1)", {})
    simulator = SubtaskSimulator(problem, dfa, 500, np.random.default_rng(0), EdgeRule.SETTLE)
    q0 = dfa.initial
    return EdgeVerifier(problem, pruned, backend, 10, EdgeRule.SETTLE, simulator), q0, dfa.step(q0, frozenset({"l1"}))


def test_a_backend_loose_at_first_and_tight_when_refined_verifies_on_the_retry():
    v, q0, q1 = verifier(Levels([LOOSE, TIGHT]))
    a = v.attempt(q0, q1, "xi1", X0)
    assert a.verified and a.horizon == 4 and a.refinement == Refinement(1, {"levels_left": 1})
    first, retry = v.attempts
    assert first.outcome is Outcome.ENTERS_FORBIDDEN and first.counterexample.explanation == "loose_sets"
    assert retry is a and v.reach_calls == 2


def test_a_backend_with_nothing_tighter_stops_with_the_failure():
    v, q0, q1 = verifier(Levels([LOOSE]))
    a = v.attempt(q0, q1, "xi1", X0)
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and len(v.attempts) == 1
    assert "nothing tighter" in a.counterexample.refinement


def test_a_real_failure_is_not_retried():
    v, q0, q1 = verifier(Levels([LOOSE, TIGHT]), velocity=(0.0, 1.0))  # straight up into l2
    a = v.attempt(q0, q1, "xi1", X0)
    assert (
        a.outcome is Outcome.ENTERS_FORBIDDEN
        and len(v.attempts) == 1
        and a.counterexample.explanation == "real_failure"
    )


def test_lp_refines_by_the_factor_up_to_the_maximum_budget():
    lp = LPReach(budget=16, refine_factor=4, refine_max_budget=100)
    budgets = []
    while lp is not None:
        budgets.append(lp.config.budget)
        lp = lp.refined()
    assert budgets == [16, 64, 100]
    assert LPReach(partition="none").refined() is None
