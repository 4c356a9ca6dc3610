"""experiments/event: the simulation oracle on the planar waypoint task, and the suite's task list and verdict logic."""

import sys

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.config.stages import instantiate_stage
from nnltl.run.orchestrator import build_problem, task_automaton

sys.path.insert(0, str(PROJECT_ROOT / "experiments" / "event"))
import suite
from sim_oracle import simulation_oracle


def waypoint_oracle(formula: str, samples: int = 300):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+experiment=waypoint", f"spec.formula='{formula}'"])
    problem = build_problem(cfg)
    automaton = task_automaton(
        instantiate_stage(cfg.dfa, "dfa"), problem, instantiate_stage(cfg.composition, "composition")
    )
    x0 = problem.initial_set.sample(samples, np.random.default_rng(0))
    return simulation_oracle(problem, automaton.dfa, int(cfg.horizon_cap), x0)


def test_the_oracle_finds_the_one_good_mode_map_of_the_waypoint_task():
    result = waypoint_oracle("F (w & F l2)")
    assert result.states == ["1", "2"]  # w not yet passed, w passed; the good prefix state 3 needs no controller
    assert len(result.maps) == 4 and result.feasible
    assert result.good_maps == [{"1": "xi2", "2": "xi2"}]  # the map composition=event verifies (experiments/README)
    assert {"horizon_cap": 300} in [m.status for m in result.maps]  # xi1 never passes w
    assert all(sum(m.status.values()) == 300 for m in result.maps)


def test_a_task_every_map_fails_in_simulation_is_infeasible():
    result = waypoint_oracle("!w U l2")  # xi2 crosses w on its way to l2, xi1 never reaches l2
    assert not result.feasible and result.good_maps == []
    assert sorted(tuple(m.status) for m in result.maps) == [("horizon_cap",), ("rejected",)]


def test_the_suite_has_twenty_tasks_or_more_and_counts_false_verified_verdicts():
    names = [t["name"] for t in suite.tasks()]
    assert len(names) >= 20 and len(set(names)) == len(names) and set(suite.QUICK) <= set(names)
    radii = {t["radius"] for t in suite.tasks()}
    assert min(radii) == 0.05 and max(radii) == 0.5
    clean_event = {"verdict": "verified", "validation": {"samples": 10, "done": 10, "outside_tube": 0}}
    dirty_event = {"verdict": "verified", "validation": {"samples": 10, "done": 9, "outside_tube": 0}}
    clean_time = {
        "verdict": "verified",
        "validation": {"rejected_words": 0, "outside_reach_sets": 0, "left_workspace": 0},
    }
    feasible, infeasible = {"feasible": True}, {"feasible": False}
    assert not suite.false_verified({"event": clean_event, "oracle": feasible}, "event")
    assert suite.false_verified({"event": clean_event, "oracle": infeasible}, "event")
    assert suite.false_verified({"event": dirty_event, "oracle": feasible}, "event")
    assert suite.false_verified({"event": {"verdict": "error"}, "oracle": feasible}, "event")
    assert not suite.false_verified({"event": {"verdict": "not_verified"}, "oracle": infeasible}, "event")
    assert not suite.false_verified({"time": clean_time, "oracle": feasible}, "time")


@pytest.mark.parametrize("task", suite.tasks()[:1])
def test_a_task_overrides_the_formula_and_the_initial_ellipsoid(task):
    cfg = suite.config(task)
    assert cfg.spec.formula == task["formula"]
    r = task["radius"]
    assert list(cfg.spec.initial_set.shape) == pytest.approx([r**2] * 3 + [(r / 10) ** 2] * 3)
    assert list(cfg.spec.initial_set.center)[:3] == suite.STARTS[task["start"]]
