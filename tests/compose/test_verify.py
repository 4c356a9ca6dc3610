"""The edge verifier's rules (settle, strict), with a scripted backend."""

from collections.abc import Iterator

import numpy as np
import pytest

from nnltl.compose.edge_rule import EdgeRule
from nnltl.compose.verdict import Outcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.sets import Box
from nnltl_plugins.dfa.mona import MonaDFABuilder
from tests.helpers import random_controller

REGIONS = {"l1": {"lo": [4, 4], "hi": [5, 5]}, "l2": {"lo": [0, 4], "hi": [1, 5]}}


class Scripted(ReachBackend):
    """Yields the given boxes, then raises ReachFailure if asked to."""

    name = "scripted"

    def __init__(self, boxes, fail_after=False):
        self.boxes, self.fail_after = boxes, fail_after

    def reach(self, system, controller, initial_set, t0=0) -> Iterator[Box]:
        yield from self.boxes
        if self.fail_after:
            raise ReachFailure("solver status infeasible_inaccurate")
        while True:
            yield self.boxes[-1]


def box(x, y, r=0.2):
    return Box([x - r, y - r], [x + r, y + r])


@pytest.fixture(scope="module")
def setup():
    lab = make_labeller(REGIONS, {"lo": [-1, -1], "hi": [6, 6]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("F l2 & (!l2 U l1)", lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    q0 = dfa.initial
    q1 = dfa.step(q0, frozenset({"l1"}))
    return lab, pruned, q0, q1


def problem(lab, controllers=None) -> Problem:
    rng = np.random.default_rng(0)
    controllers = controllers or {
        "xi1": random_controller(rng, 2, 2, name="xi1"),
        "xi2": random_controller(rng, 2, 2, name="xi2"),
    }
    return Problem(single_integrator(2, 1.0, 1.0), controllers, lab, box(0, 0), "unused", {})


def verifier(setup, boxes, cap=10, rule=EdgeRule.SETTLE, **kw):
    lab, pruned, *_ = setup
    return EdgeVerifier(problem(lab), pruned, Scripted(boxes, **kw), cap, rule)


def test_candidates_are_the_controllers_of_the_goal_regions(setup):
    _lab, pruned, q0, q1 = setup
    v = verifier(setup, [box(0, 0)])
    assert v.candidates(q0, q1) == ["xi1"]
    qF = pruned.target_states(q1)[0]
    assert v.candidates(q1, qF) == ["xi2"]


def test_verified_with_the_first_goal_step_as_horizon(setup):
    _, _, q0, q1 = setup
    a = verifier(setup, [box(2, 2), box(3, 3), box(4.5, 4.5), box(0.5, 4.5)]).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.VERIFIED and a.horizon == 3 and len(a.sets) == 3


def test_enters_forbidden_names_the_region(setup):
    _, _, q0, q1 = setup
    a = verifier(setup, [box(1, 3), box(0.5, 4.5)]).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 2
    assert "l2 (inside)" in a.detail


def test_straddling_the_goal_is_forbidden_under_strict(setup):
    _, _, q0, q1 = setup
    a = verifier(setup, [box(4, 4, 0.5)], rule=EdgeRule.STRICT).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 1 and "only partly inside the goal" in a.detail


def test_early_entry_that_settles_is_verified_under_settle_only(setup):
    _, _, q0, q1 = setup
    sets = [box(2, 2), box(4, 4, 0.5), box(4.3, 4.3, 0.4), box(4.5, 4.5)]  # straddles l1 at steps 2 and 3, inside at 4
    a = verifier(setup, sets).attempt(q0, q1, "xi1", box(0, 0))
    assert a.verified and a.horizon == 4 and "R_2 first may enter it" in a.detail
    strict = verifier(setup, sets, rule=EdgeRule.STRICT).attempt(q0, q1, "xi1", box(0, 0))
    assert strict.outcome is Outcome.ENTERS_FORBIDDEN and strict.step == 2


def test_strict_and_settle_agree_when_the_set_crosses_at_one_step(setup):
    _, _, q0, q1 = setup
    sets = [box(2, 2), box(3, 3), box(4.5, 4.5)]
    for rule in EdgeRule:
        a = verifier(setup, sets, rule=rule).attempt(q0, q1, "xi1", box(0, 0))
        assert a.verified and a.horizon == 3


def test_settle_still_forbids_a_symbol_that_leaves_the_source(setup):
    _, _, q0, q1 = setup
    sets = [box(4, 4, 0.5), box(0.5, 4.5)]  # enters l1 partly, then may touch l2 (neither stay, goal nor keep of q0)
    a = verifier(setup, sets).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 2
    sink = setup[1].dfa.step(q0, frozenset({"l2"}))  # l2 before l1: the task is lost, and the reason says so
    assert f"may read {{l2}}, which moves the DFA out of {q0} (start) into {sink} (rejecting sink)" in a.detail
    assert "l2 (inside)" in a.detail


def test_overshooting_the_goal_after_entry_never_settles(setup):
    _, _, q0, q1 = setup
    sets = [box(4, 4, 0.5), box(5.5, 5.5, 0.3)]  # partly into l1, then out of it beyond (symbol {} keeps q1)
    a = verifier(setup, sets, cap=6).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step == 6


def test_after_an_early_entry_a_symbol_outside_the_keep_set_is_forbidden():
    """(!l1 & !l2) U (l1 & (l1 U l2)): once in l1 the run must stay in l1 until l2, so K = {l1}."""
    lab = make_labeller(REGIONS, {"lo": [-1, -1], "hi": [6, 6]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("(!l1 & !l2) U (l1 & (l1 U l2))", lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    q0 = dfa.initial
    q1 = dfa.step(q0, frozenset({"l1"}))
    assert pruned.guard(q1, q1) == {frozenset({"l1"})}
    v = EdgeVerifier(problem(lab), pruned, Scripted([box(4, 4, 0.5), box(4.2, 4.2, 0.4), box(4.5, 4.5)]), 10)
    a = v.attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 2
    sink = dfa.step(q1, frozenset())
    assert (
        f"may read {{}} after an early entry into {q1} (after l1), which moves the DFA out of it into {sink} (rejecting sink)"
        in a.detail
    )


def test_leaving_the_workspace_is_forbidden(setup):
    _, _, q0, q1 = setup
    a = verifier(setup, [box(-1, 2)]).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and "leaves the workspace" in a.detail


def test_goal_not_reached_within_the_cap(setup):
    _, _, q0, q1 = setup
    a = verifier(setup, [box(2, 2)], cap=7).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step == 7 and len(a.sets) == 7


def test_solver_failure_is_an_outcome(setup):
    _, _, q0, q1 = setup
    a = verifier(setup, [box(2, 2)], fail_after=True).attempt(q0, q1, "xi1", box(0, 0))
    assert a.outcome is Outcome.SOLVER_FAILED and a.step == 2 and "infeasible_inaccurate" in a.detail


def test_without_a_self_loop_the_horizon_is_one():
    lab = make_labeller(REGIONS, None, [0, 1], 2)
    dfa = MonaDFABuilder().build("X l1", lab.names)  # from the start: any symbol, then l1 at once
    pruned = PrunedDFA(dfa, lab.feasible)
    q = dfa.step(dfa.initial, frozenset())
    assert not pruned.has_self_loop(q)
    rng = np.random.default_rng(0)
    ctrl = {"xi1": random_controller(rng, 2, 2)}
    qF = next(d for d in pruned.target_states(q) if pruned.is_accepting(d))
    late = EdgeVerifier(problem(lab, ctrl), pruned, Scripted([box(2, 2), box(4.5, 4.5)]), 10)
    a = late.attempt(q, qF, "xi1", box(0, 0))
    assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step == 1 and "no self-loop" in a.detail
    now = EdgeVerifier(problem(lab, ctrl), pruned, Scripted([box(4.5, 4.5)]), 10)
    assert now.attempt(q, qF, "xi1", box(0, 0)).verified


def test_attempts_log_their_progress_and_outcome(setup, caplog):
    _, _, q0, q1 = setup
    v = verifier(setup, [box(2, 2), box(3, 3), box(4.5, 4.5)])
    v.progress_s = 0.0  # report every step
    with caplog.at_level("INFO", logger="nnltl.compose.verify"):
        v.attempt(q0, q1, "xi1", box(0, 0))
    lines = [r.getMessage() for r in caplog.records]
    edge = f"{q0} start -> {q1} after l1"  # the states with their meanings
    assert [m for m in lines if "R_" in m] == [
        f"edge {edge} with xi1: R_{t} of at most 10 after 0 s (scripted)" for t in (1, 2, 3)
    ]
    assert lines[-1].startswith(f"edge {edge} with xi1: verified at step 3 (")
    caplog.clear()
    v.progress_s = 3600.0  # a fast attempt logs only its outcome
    with caplog.at_level("INFO", logger="nnltl.compose.verify"):
        v.attempt(q0, q1, "xi1", box(0, 0))
    assert len(caplog.records) == 1


OBSTACLE = {"l1": {"lo": [4, 4], "hi": [5, 5]}, "l3": {"lo": [2, 0], "hi": [3, 1]}}


@pytest.mark.parametrize("formula", ["!l3 & X(!l3 & X(!l3))", "X l1 & G !l3"])
def test_without_a_self_loop_meeting_an_obstacle_enters_forbidden(formula):
    """R_1 must lie inside the goal; one that meets l3, which every goal symbol excludes, enters a forbidden region."""
    lab = make_labeller(OBSTACLE, {"lo": [-1, -1], "hi": [6, 6]}, [0, 1], 2)
    dfa = MonaDFABuilder().build(formula, lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    q = dfa.step(dfa.initial, frozenset())
    assert not pruned.has_self_loop(q)
    qF = pruned.target_states(q)[0]
    for R1 in (box(2.5, 0.5), box(2, 1.5, 0.6)):  # inside l3; partly in l3, partly in free space
        a = EdgeVerifier(problem(lab), pruned, Scripted([R1]), 10).attempt(q, qF, "xi1", box(0, 0))
        assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 1
        sink = dfa.step(q, frozenset({"l3"}))
        assert (
            f"R_1 may read {{l3}}, which moves the DFA out of {q} (after anything but l3) into {sink} (rejecting sink): "
            "touches l3"
        ) in a.detail


def test_without_a_self_loop_missing_the_goal_region_is_goal_not_reached():
    lab = make_labeller(OBSTACLE, {"lo": [-1, -1], "hi": [6, 6]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("X l1 & G !l3", lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    q = dfa.step(dfa.initial, frozenset())
    qF = pruned.target_states(q)[0]
    for R1 in (box(2, 2), box(4, 4, 0.5)):  # in free space; partly in l1
        a = EdgeVerifier(problem(lab), pruned, Scripted([R1]), 10).attempt(q, qF, "xi1", box(0, 0))
        assert a.outcome is Outcome.GOAL_NOT_REACHED and a.step == 1
        reason = a.detail.split("; ", 1)[
            1
        ]  # after "no self-loop at <q> (<its meaning>): R_1 must lie inside the goal ..."
        assert "may read {}, which lacks a region the goal needs" in reason and "l3" not in reason


def test_without_a_self_loop_leaving_the_workspace_enters_forbidden():
    lab = make_labeller(OBSTACLE, {"lo": [-1, -1], "hi": [6, 6]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("X l1 & G !l3", lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    q = dfa.step(dfa.initial, frozenset())
    a = EdgeVerifier(problem(lab), pruned, Scripted([box(-1, 2)]), 10).attempt(
        q, pruned.target_states(q)[0], "xi1", box(0, 0)
    )
    assert a.outcome is Outcome.ENTERS_FORBIDDEN and a.step == 1 and "R_1 leaves the workspace" in a.detail


@pytest.mark.slow
def test_a_loose_continuation_is_followed_by_the_same_backend_from_the_initial_set(monkeypatch, tmp_path):
    """`F l1` from case I's X0: every refinement level whose continuation from a re-cut R_k fails on loose sets is
    followed by the same backend from X0 (a refinement never verifies less than without re-partitioning). The
    continuations are made to fail here, so the sequence of retries is the whole refinement ladder."""
    from nnltl.compose.verdict import Outcome
    from nnltl.run.app import execute
    from tests.helpers import cfg_for

    calls: list[tuple[int, int | None]] = []
    original = EdgeVerifier._check

    def spy(self, backend, src, dst, controller, initial_set, t0, resume=None):
        attempt = original(self, backend, src, dst, controller, initial_set, t0, resume)
        calls.append((backend.settings()["budget"], None if resume is None else resume.step))
        if resume is not None:  # a continuation that fails at its last set: loose, by the simulation
            attempt.outcome, attempt.step = Outcome.GOAL_NOT_REACHED, self.cap(src)
        return attempt

    monkeypatch.setattr(EdgeVerifier, "_check", spy)
    cfg = cfg_for(
        "+experiment=case1", 'spec.formula="F l1"', "composition=time", "tracking=none", "plots.enabled=false"
    )
    execute(cfg, tmp_path)
    budgets = [b for b, _ in calls]
    assert budgets == [16, 64, 64, 256, 256], calls
    assert [k is None for _, k in calls] == [True, False, True, False, True], calls
