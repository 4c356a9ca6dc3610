"""counterexample.first: an edge is simulated before its reach sets, and a trajectory that breaks the rule fails it."""

import numpy as np
import pytest

from nnltl.compose.counterexample import SubtaskSimulator
from nnltl.compose.edge_rule import EdgeRule
from nnltl.compose.verdict import Attempt, Outcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.network import NNController
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.run.app import execute
from nnltl.sets import Box
from nnltl_plugins.dfa.mona import MonaDFABuilder
from tests.helpers import affine_controller, cfg_for
from tests.test_refinement import TIGHT, X0, Levels, verifier

UP = [
    Box([0.1, 0.1 + k], [0.3, 0.3 + k]) for k in range(1, 5)
]  # the true sets under velocity (0, 1): inside l2 at step 4


def with_refuter(backend, velocity, samples=50):
    v, q0, q1 = verifier(backend, velocity)
    v.refuter = SubtaskSimulator(v.problem, v.pruned.dfa, samples, np.random.default_rng(1), EdgeRule.SETTLE)
    return v, q0, q1


def test_an_edge_a_simulated_trajectory_breaks_fails_without_reachability():
    # straight up from X0: every trajectory enters the obstacle l2 at step 4, before the goal l1
    v, q0, q1 = with_refuter(Levels([UP]), velocity=(0.0, 1.0))
    a = v.attempt(q0, q1, "xi1", X0)
    assert v.reach_calls == 0 and len(a.sets) == 0 and a.reach_seconds == 0.0
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 4 and "refuted by simulation" in a.detail
    cex = a.counterexample.to_dict()
    assert cex["found"] and cex["before_reach"] and cex["kind"] == "enters_forbidden" and cex["symbol"] == ["l2"]
    assert cex["enters_forbidden"] == cex["samples"] == 50 and v.attempts == [a]


def test_without_a_refuter_the_same_edge_is_decided_by_its_reach_sets():
    v, q0, q1 = verifier(Levels([UP]), (0.0, 1.0))
    a = v.attempt(q0, q1, "xi1", X0)
    assert v.reach_calls == 1 and a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 4 and len(a.sets) == 4
    assert a.counterexample.found and a.counterexample.before_reach is None


def test_an_edge_every_sample_keeps_is_left_to_reachability():
    v, q0, q1 = with_refuter(Levels([TIGHT]), velocity=(1.0, 1.0))
    a = v.attempt(q0, q1, "xi1", X0)
    assert a.verified and a.horizon == 4 and v.reach_calls == 1 and a.counterexample is None


@pytest.mark.parametrize("value", ["-1", "many", "2.5"])
def test_a_bad_refuter_sample_count_is_a_one_line_error(tmp_path, value):
    code, summary = execute(
        cfg_for("+experiment=paper_example", "tracking=none", "plots.enabled=false", f"counterexample.first={value}"),
        tmp_path,
    )
    shown = {"-1": "-1", "many": "'many'", "2.5": "2.5"}[value]
    assert code == 2 and summary["error"] == f"counterexample.first must be an integer >= 0, got {shown}"
    assert not summary.get("attempts")


def test_the_refuter_stops_simulating_once_every_trajectory_has_arrived(monkeypatch):
    v, q0, q1 = verifier(
        Levels([TIGHT]), (1.0, 1.0)
    )  # every trajectory arrives in l1 at step 4 (and passes through it)
    attempt = Attempt(q0, q1, "xi1", Outcome.ENTERS_FORBIDDEN, 1, "", 0.0, 0.0, X0, 0)
    steps, step = [], type(v.problem.system).step
    monkeypatch.setattr(type(v.problem.system), "step", lambda self, x, u, t: (steps.append(t), step(self, x, u, t))[1])
    simulator = SubtaskSimulator(v.problem, v.pruned.dfa, 20, np.random.default_rng(0), EdgeRule.SETTLE)
    assert not simulator.check(attempt, [], 10, arrivals_only=True).found and len(steps) == 4
    steps.clear()
    assert (
        not simulator.check(attempt, [], 10).found and len(steps) == 6
    )  # until every window closes (all leave l1 by step 6)


def no_self_loop_verifier(velocity, refuter: bool):
    """`X l1 & G !l3` from X0 (symbol {}): the state it starts in has no self-loop, so R_1 must be inside l1.

    Under velocity (1, 0) X0 lands half in the obstacle l3 and half in free space at step 1; under (0, 1) in free space."""
    lab = make_labeller(
        {"l1": {"lo": [4, 4], "hi": [5, 5]}, "l3": {"lo": [1.2, 0], "hi": [2, 1]}},
        {"lo": [-1, -1], "hi": [6, 6]},
        [0, 1],
        2,
    )
    dfa = MonaDFABuilder().build("X l1 & G !l3", lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    (W1, b1, _), (W2, _, _) = affine_controller(np.zeros((2, 2)), np.zeros(2)).affine_layers()
    controller = NNController("xi1", [(W1, b1, True), (W2, np.asarray(velocity, float), False)])
    problem = Problem(single_integrator(2, 1.0, 3.0), {"xi1": controller}, lab, X0, "X l1 & G !l3", {})
    simulator = SubtaskSimulator(problem, dfa, 50, np.random.default_rng(1), EdgeRule.SETTLE)
    true_R1 = X0.lo + velocity, X0.hi + velocity
    v = EdgeVerifier(
        problem,
        pruned,
        Levels([[Box(*true_R1)]]),
        10,
        EdgeRule.SETTLE,
        simulator,
        refuter=simulator if refuter else None,
    )
    q = dfa.step(dfa.initial, frozenset())
    assert not pruned.has_self_loop(q)
    return v, q, pruned.target_states(q)[0]


def test_without_a_self_loop_a_refuting_trajectory_in_an_obstacle_enters_forbidden():
    v, q, qF = no_self_loop_verifier((1.0, 0.0), refuter=True)
    a = v.attempt(q, qF, "xi1", X0)
    assert v.reach_calls == 0 and a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 1
    cex = a.counterexample.to_dict()
    assert (
        cex["before_reach"] and cex["kind"] == "enters_forbidden" and cex["symbol"] == ["l3"] and cex["dfa_state"] != q
    )
    assert "reads {l3}" in a.detail and 0 < cex["enters_forbidden"] < cex["samples"]  # the others only miss l1
    assert cex["goal_not_reached"] == cex["samples"] - cex["enters_forbidden"]


@pytest.mark.parametrize("refuter", [True, False])
def test_without_a_self_loop_a_trajectory_that_only_misses_the_goal_is_goal_not_reached(refuter):
    v, q, qF = no_self_loop_verifier((0.0, 1.0), refuter)
    a = v.attempt(q, qF, "xi1", X0)
    assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step == 1 and v.reach_calls == (0 if refuter else 1)
    cex = a.counterexample.to_dict()
    assert cex["kind"] == "goal_not_reached" and cex["step"] == 1 and cex["enters_forbidden"] == 0
    assert cex["goal_not_reached"] == cex["samples"]
    assert (
        Box(X0.lo + np.array([0, 1]), X0.hi + np.array([0, 1])).contains_points(np.array([cex["state"]])).all()
    )  # its state at step 1
