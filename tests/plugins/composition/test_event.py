"""Event-triggered search: the gate example (not verifiable time-triggered), backtracking, caps, soundness property."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from nnltl.compose.composition import ModeAttempt
from nnltl.compose.event_validation import validate_strategy
from nnltl.compose.tube import TubeFailure, most_informative
from nnltl.compose.verdict import Outcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA, build_dfa
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.reach.fixed_point import FixedPointSettings, InvariantBox
from nnltl.sets import Box
from nnltl_plugins.composition.event import EventTriggered, candidates
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.search.dfs import ReachDFS
from nnltl_plugins.search.exhaustive import Exhaustive
from tests.helpers import affine_controller, gate_problem


@pytest.mark.slow  # > 10 s: the full suite (make test) runs it
def test_gate_is_verified_event_triggered_after_backtracking_and_validates():
    problem, dfa, pruned = gate_problem()
    out = EventTriggered(horizon_cap=40, max_reach_calls=500).search(problem, pruned, LPReach(budget=8))
    assert out.verified and out.strategy.mode == {"1": "xi2", "2": "xi2"}
    first = out.attempts[0]  # xi1 is tried first in state 1 (no controller targets the gate): it never gets there
    assert (first.state, first.controller, first.outcome) == ("1", "xi1", Outcome.GOAL_NOT_REACHED)
    assert "step 40" in first.detail and "DFA state(s) 1" in first.detail
    steps = out.strategy.to_dict()["steps"]
    assert (
        steps["1"]["first"] == 0 and steps["2"]["first"] <= steps["1"]["last"]
    )  # both modes run at once, per trajectory
    assert out.notes["caps_hit"] == []
    report = validate_strategy(problem, dfa, out.strategy, 10_000, np.random.default_rng(0))
    assert report.clean, report


def test_gate_is_not_verifiable_time_triggered():
    problem, dfa, pruned = gate_problem(controller_of={"gate": "xi2"})  # give the gate edge a candidate at all
    verifier = EdgeVerifier(problem, pruned, LPReach(budget=8), 40)
    root = dfa.step(dfa.initial, problem.labeller.symbol_of_set(problem.initial_set))
    outcome = Exhaustive(max_dwell=40, max_reach_calls=200).search(root, problem.initial_set, pruned, verifier)
    assert not outcome.verified
    gate_edges = [a for a in verifier.attempts if (a.src, a.dst) == (root, "2")]
    assert gate_edges and not any(a.verified for a in gate_edges)


def test_candidates_put_the_controllers_of_needed_regions_first():
    problem, _, pruned = gate_problem()
    assert candidates(problem, pruned, "1") == ["xi1", "xi2"]  # xi_gate is not configured: config order
    assert candidates(problem, pruned, "2") == ["xi2", "xi1"]  # l2's controller first
    problem, _, pruned = gate_problem(controller_of={"gate": "xi2"})
    assert candidates(problem, pruned, "1") == ["xi2", "xi1"]


def test_the_reach_call_cap_stops_the_search_undecided():
    problem, _, pruned = gate_problem()
    out = EventTriggered(horizon_cap=40, max_reach_calls=10).search(problem, pruned, LPReach(budget=8))
    assert not out.verified and out.notes["caps_hit"] == ["max_reach_calls"] and out.notes["reach_calls"] == 10
    assert out.attempts[-1].undecided and "undecided" in out.attempts[-1].detail


@pytest.mark.parametrize("bad", [{"horizon_cap": 0}, {"max_pieces": 0}, {"max_reach_calls": 1.5}, {"refinements": -1}])
def test_settings_are_checked(bad):
    from nnltl.errors import ConfigError

    with pytest.raises(ConfigError, match="integer"):
        EventTriggered(**{"horizon_cap": 10, **bad})


class Loose:
    """Backend stub: every one-step set is `sets[controller]`; refined() is the tighter stub, if any."""

    name = "stub"

    def __init__(self, sets, tighter=None, level=0):
        self.sets, self.tighter, self.level = sets, tighter, level

    def reach(self, system, controller, initial_set, t0=0):
        yield self.sets[controller.name]

    def refined(self):
        return self.tighter

    def settings(self):
        return {"level": self.level}


def test_a_failed_search_is_run_again_with_the_refined_backend():
    problem, _, pruned = gate_problem()  # every stub keeps X0 where it is: the cap is reached in each round
    stay = {"xi1": problem.initial_set, "xi2": problem.initial_set}
    loose = Loose(stay, tighter=Loose(stay, tighter=Loose(stay, tighter=Loose(stay, level=3), level=2), level=1))
    out = EventTriggered(horizon_cap=3).search(problem, pruned, loose)
    levels = [r["backend"] for r in out.notes["rounds"]]
    assert levels == [
        {"level": 0},
        {"level": 1},
        {"level": 2},
    ]  # refined twice by default (the time composition's depth)
    assert not out.verified and out.notes["refinements"] == 2
    assert all(r["failure"]["outcome"] == "goal_not_reached" and r["failure"]["step"] == 3 for r in out.notes["rounds"])
    out = EventTriggered(horizon_cap=3, refinements=0).search(problem, pruned, loose)
    assert len(out.notes["rounds"]) == 1


def test_the_most_informative_failure_stands_not_the_last_one_tried():
    """xi1 (tried first) leaves the workspace; xi2 (tried last) only keeps X0 where it is until the cap."""
    problem, _, pruned = gate_problem()
    stub = Loose({"xi1": Box([10.0, 10.0], [11.0, 11.0]), "xi2": problem.initial_set})
    out = EventTriggered(horizon_cap=3, refinements=0).search(problem, pruned, stub)
    tried = [(a.controller, a.outcome, a.step) for a in out.attempts]
    assert tried == [("xi1", Outcome.ENTERS_FORBIDDEN, 1), ("xi2", Outcome.GOAL_NOT_REACHED, 3)]
    failure = out.notes["failure"]
    assert (failure["controller"], failure["outcome"], failure["step"]) == ("xi1", "enters_forbidden", 1)
    assert "leaves the workspace" in failure["detail"] and out.notes["rounds"][0]["failure"] == failure


def test_a_stuck_tube_ends_its_alternative_early_with_the_proof_on_record():
    """F l2: xi2 (l2's own controller, tried first) settles beside l2, xi1 flies into it. With fixed-point checks
    xi2's alternative stops long before the cap, the box on record in its attempt (as result.json reads it back);
    the verdict and the strategy stay those of the search without the checks."""
    lab = make_labeller({"l2": {"lo": [3.0, 2.0], "hi": [4.0, 4.0]}}, {"lo": [-2, -2], "hi": [7, 7]}, [0, 1], 2)
    controllers = {
        "xi1": affine_controller(0.8 * np.eye(2), [3.5, 3.0], name="xi1"),
        "xi2": affine_controller(0.8 * np.eye(2), [1.5, 3.0], name="xi2"),
    }
    problem = Problem(single_integrator(2, 1.0, 1.0), controllers, lab, Box([-0.4, 2.6], [0.4, 3.4]), "F l2", {})
    dfa = build_dfa(ProgressionDFABuilder(), "F l2", lab.names, lab.label_alphabet)
    pruned = PrunedDFA(dfa, lab.feasible)
    runs = {
        every: EventTriggered(horizon_cap=200, refinements=0).search(
            problem, pruned, LPReach(budget=4), FixedPointSettings(every=every)
        )
        for every in (5, 0)
    }
    on, off = runs[5], runs[0]
    stuck = on.attempts[0]
    assert (stuck.controller, stuck.outcome) == ("xi2", Outcome.GOAL_NOT_REACHED)
    assert stuck.invariant is not None and stuck.step == stuck.invariant.step < 200
    assert ModeAttempt.from_dict(stuck.to_dict()).to_dict() == stuck.to_dict()
    assert on.notes["fixed_point_checks"] >= 1 and off.notes["fixed_point_checks"] == 0
    assert off.attempts[0].step == 200 and off.attempts[0].invariant is None
    assert on.verified and off.verified and on.strategy.mode == off.strategy.mode
    assert on.notes["reach_calls"] < off.notes["reach_calls"]


def test_failures_rank_by_what_they_say_then_by_how_far_the_tube_got():
    def failure(outcome, step, **kw):
        return TubeFailure(outcome, step, "1", "xi1", None, f"{outcome.value} {step}", **kw)

    at_cap, solver = failure(Outcome.GOAL_NOT_REACHED, 40), failure(Outcome.SOLVER_FAILED, 2)
    stuck = failure(Outcome.GOAL_NOT_REACHED, 5, invariant=InvariantBox(5, Box([0, 0], [1, 1])))
    forbidden, later = failure(Outcome.ENTERS_FORBIDDEN, 1), failure(Outcome.ENTERS_FORBIDDEN, 7)
    assert most_informative([at_cap, solver, stuck, forbidden]) is forbidden
    assert most_informative([at_cap, solver, stuck]) is stuck
    assert most_informative([at_cap, solver]) is solver
    assert most_informative([forbidden, later, failure(Outcome.ENTERS_FORBIDDEN, 7)]) is later  # furthest, then first
    assert most_informative([at_cap, failure(Outcome.GOAL_NOT_REACHED, 40)]) is at_cap


def test_the_time_composition_attempts_the_gate_edge_with_every_controller():
    """No controller targets the gate: its edge is tried with each configured one, not skipped (it still fails:
    the gate is thinner than the set)."""
    problem, dfa, pruned = gate_problem()
    verifier = EdgeVerifier(problem, pruned, LPReach(budget=4), 40)
    root = dfa.step(dfa.initial, problem.labeller.symbol_of_set(problem.initial_set))
    assert verifier.candidates(root, "2") == ["xi1", "xi2"]
    outcome = ReachDFS().search(root, problem.initial_set, pruned, verifier)
    assert not outcome.verified and outcome.notes.skipped_edges == []
    assert {a.controller for a in verifier.attempts if (a.src, a.dst) == (root, "2")} == {"xi1", "xi2"}


FORMULAS = [
    "F l1",
    "F l1 & (!l3 U l1)",
    "F (l1 & F l2)",
    "F l1 & F l2 & (!l3 U l1) & (!l3 U l2)",
    "F l2 & (!l2 U l1)",
    "F (l1 | l2) & (!l3 U (l1 | l2))",
]
CELLS = [(x, y) for x in (0, 3, 6) for y in (0, 3, 6)]


@st.composite
def tasks(draw):
    slots = draw(st.permutations(range(len(CELLS))))
    sizes = draw(st.lists(st.floats(0.6, 1.5), min_size=4, max_size=4))
    regions = {
        f"l{k + 1}": {"lo": list(CELLS[slots[k]]), "hi": [CELLS[slots[k]][0] + sizes[k], CELLS[slots[k]][1] + sizes[k]]}
        for k in range(3)
    }
    return dict(
        regions=regions,
        start=np.array(CELLS[slots[3]]) + sizes[3] / 2,
        radius=draw(st.floats(0.02, 0.6)),
        formula=draw(st.sampled_from(FORMULAS)),
        gain=draw(st.floats(0.2, 0.9)),
        noise=draw(st.floats(0.0, 0.3)),
        seed=draw(st.integers(0, 2**16)),
        max_pieces=draw(st.sampled_from([1, 4, 8])),
        output=draw(st.sampled_from(["zonotope", "zonotope", "box"])),
    )


@pytest.mark.slow
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(tasks())
def test_every_event_verified_strategy_passes_monte_carlo_validation(task):
    """X0 may straddle region boundaries here: the tube splits it from the initial state."""
    rng = np.random.default_rng(task["seed"])
    lab = make_labeller(task["regions"], {"lo": [-2, -2], "hi": [10, 10]}, [0, 1], 2)
    x0 = Box(task["start"] - task["radius"], task["start"] + task["radius"])
    controllers = {
        f"xi{name[1:]}": affine_controller(
            task["gain"] * np.eye(2) / 0.5,
            np.add(r["lo"], r["hi"]) / 2,
            name=f"xi{name[1:]}",
            noise=task["noise"],
            rng=rng,
            hidden=6,
        )
        for name, r in task["regions"].items()
    }
    problem = Problem(single_integrator(2, 0.5, 1.5), controllers, lab, x0, task["formula"], {})
    dfa = build_dfa(ProgressionDFABuilder(), task["formula"], lab.names, lab.label_alphabet)
    pruned = PrunedDFA(dfa, lab.feasible)
    search = EventTriggered(horizon_cap=30, max_pieces=task["max_pieces"], max_union_pieces=16, max_reach_calls=300)
    out = search.search(problem, pruned, LPReach(budget=4, output=task["output"]))
    assume(out.verified)
    report = validate_strategy(problem, dfa, out.strategy, 10_000, rng)
    assert report.clean, (task, report)
