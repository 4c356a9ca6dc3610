"""counterexample.first: an edge is simulated before its reach sets, and a trajectory that breaks the rule fails it."""

import numpy as np
import pytest

from nnltl.app import execute
from nnltl.counterexample import SubtaskSimulator
from nnltl.edge_rule import EdgeRule
from nnltl.sets import Box
from nnltl.verdict import Attempt, Outcome
from tests.helpers import cfg_for
from tests.test_refinement import TIGHT, X0, Levels, verifier

UP = [Box([0.1, 0.1 + k], [0.3, 0.3 + k]) for k in range(1, 5)]  # the true sets under velocity (0, 1): inside l2 at step 4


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
    cex = a.counterexample
    assert cex["found"] and cex["before_reach"] and cex["kind"] == "enters_forbidden" and cex["symbol"] == ["l2"]
    assert cex["enters_forbidden"] == cex["samples"] == 50 and v.attempts == [a]


def test_without_a_refuter_the_same_edge_is_decided_by_its_reach_sets():
    v, q0, q1 = verifier(Levels([UP]), (0.0, 1.0))
    a = v.attempt(q0, q1, "xi1", X0)
    assert v.reach_calls == 1 and a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 4 and len(a.sets) == 4
    assert a.counterexample["found"] and "before_reach" not in a.counterexample


def test_an_edge_every_sample_keeps_is_left_to_reachability():
    v, q0, q1 = with_refuter(Levels([TIGHT]), velocity=(1.0, 1.0))
    a = v.attempt(q0, q1, "xi1", X0)
    assert a.verified and a.horizon == 4 and v.reach_calls == 1 and a.counterexample is None


@pytest.mark.parametrize("value", ["-1", "many", "2.5"])
def test_a_bad_refuter_sample_count_is_a_one_line_error(tmp_path, value):
    code, summary = execute(cfg_for("+experiment=paper_example", "tracking=none", "plots.enabled=false",
                                    f"counterexample.first={value}"), tmp_path)
    shown = {"-1": "-1", "many": "'many'", "2.5": "2.5"}[value]
    assert code == 2 and summary["error"] == f"counterexample.first must be an integer >= 0, got {shown}"
    assert not summary.get("attempts")


def test_the_refuter_stops_simulating_once_every_trajectory_has_arrived(monkeypatch):
    v, q0, q1 = verifier(Levels([TIGHT]), (1.0, 1.0))  # every trajectory arrives in l1 at step 4 (and passes through it)
    attempt = Attempt(q0, q1, "xi1", Outcome.ENTERS_FORBIDDEN, 1, "", 0.0, 0.0, X0, 0)
    steps, step = [], type(v.problem.system).step
    monkeypatch.setattr(type(v.problem.system), "step", lambda self, x, u, t: (steps.append(t), step(self, x, u, t))[1])
    simulator = SubtaskSimulator(v.problem, v.pruned.dfa, 20, np.random.default_rng(0), EdgeRule.SETTLE)
    assert not simulator.check(attempt, [], 10, arrivals_only=True)["found"] and len(steps) == 4
    steps.clear()
    assert not simulator.check(attempt, [], 10)["found"] and len(steps) == 6  # until every window closes (all leave l1 by step 6)
