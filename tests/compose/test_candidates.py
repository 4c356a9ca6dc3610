"""The controllers a composition tries for a goal (nnltl.compose.candidates)."""

from nnltl.compose.candidates import candidate_controllers, controller_map, default_controller_name
from tests.helpers import gate_problem


def test_a_goal_whose_regions_all_have_controllers_gets_only_those():
    problem, _, _ = gate_problem()  # controllers xi1, xi2; regions gate (no controller of its own), l1, l2
    assert candidate_controllers(problem, {"l2"}) == ["xi2"]
    assert candidate_controllers(problem, {"l2", "l1"}) == ["xi1", "xi2"]  # config order


def test_a_goal_with_a_region_without_a_controller_gets_every_controller_its_own_first():
    problem, _, _ = gate_problem()
    assert candidate_controllers(problem, {"gate"}) == ["xi1", "xi2"]
    assert candidate_controllers(problem, {"gate", "l2"}) == ["xi2", "xi1"]


def test_a_goal_without_a_region_gets_every_controller():
    problem, _, _ = gate_problem()
    assert candidate_controllers(problem, set()) == ["xi1", "xi2"]


def test_every_asks_for_every_controller_its_own_first():
    problem, _, _ = gate_problem()
    assert candidate_controllers(problem, {"l2"}, every=True) == ["xi2", "xi1"]


def test_a_mapped_region_has_a_controller_of_its_own():
    problem, _, _ = gate_problem(controller_of={"gate": "xi2"})
    assert controller_map(problem)["gate"] == "xi2" and candidate_controllers(problem, {"gate"}) == ["xi2"]
    assert default_controller_name("l7") == "xi7" and default_controller_name("gate") == "xi_gate"
