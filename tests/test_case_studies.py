"""UAV case studies I-III (issue 4) in-process with the shipped controllers and the default backend."""

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from nnltl.app import CONF_DIR, execute
from nnltl.orchestrator import build_problem


def case(name: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[f"+experiment={name}", "plots.enabled=false", "tracking=none",
                                                        "counterexample.samples=500", *overrides])


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = {}
    for name in ("case1", "case2", "case3"):
        code, summary = execute(case(name), tmp_path_factory.mktemp(name))
        assert code == 0
        out[name] = summary
    return out


def test_case_iii_enters_l2_before_l1_with_a_real_counterexample(results):
    s = results["case3"]
    assert s["verdict"] == "not_verified"
    first = s["attempts"][0]
    assert first["controller"] == "xi1" and first["outcome"] == "enters_forbidden" and "l2" in first["detail"]
    cex = first["counterexample"]
    assert cex["found"] and cex["kind"] == "enters_forbidden" and cex["symbol"] == ["l2"]


def test_case_ii_tries_the_poor_xi1_first_and_it_really_fails(results):
    s = results["case2"]
    first = s["attempts"][0]
    assert first["controller"] == "xi1" and first["outcome"] != "verified"
    cex = first["counterexample"]  # it flies down through the workspace's floor (z = -1) without reaching l1
    assert cex["found"] and cex["kind"] == "enters_forbidden" and cex["outside_workspace"] and cex["left_workspace"] == cex["samples"]
    assert [a["controller"] for a in s["attempts"]] == ["xi1", "xi2"]


def test_case_i_visiting_l1_first_really_crosses_l2(results):
    s = results["case1"]
    via_l1 = [a for a in s["attempts"] if a["controller"] == "xi1" and a["from"] == s["dfa"]["search_root"]]
    assert via_l1 and via_l1[0]["outcome"] == "enters_forbidden" and via_l1[0]["counterexample"]["found"]


@pytest.mark.parametrize("name, controller, goal", [("case1", "xi2", "l2"), ("case2", "xi2", "l2")])
def test_true_trajectories_enter_the_goal_at_different_steps(results, name, controller, goal):
    """Why cases I and II are not verified: with one common switching time (DESIGN.md section 1) the
    edge needs every R_t, t < H, outside the goal and R_H inside it; simulated trajectories enter
    the goal over several steps, so no sound backend can verify the edge for this X0."""
    problem = build_problem(case(name))
    x0 = problem.initial_set.sample(2000, np.random.default_rng(0))
    traj = problem.system.simulate(problem.controllers[controller], x0, 60)
    region = problem.labeller.region(goal)
    inside = np.array([region.contains_points(traj[t]).mean() for t in range(61)])
    partial = np.flatnonzero((inside > 0) & (inside < 1))
    assert len(partial) >= 3  # several steps with some, but not all, trajectories inside the goal
    edge = [a for a in results[name]["attempts"] if a["controller"] == controller][0]
    assert results[name]["verdict"] == "not_verified" and edge["outcome"] == "enters_forbidden"
    assert "only partly inside the goal" in edge["detail"]
    cex = edge["counterexample"]  # the run itself says so: no violation, but no common switching step
    assert not cex["found"] and not cex["one_switching_time_possible"] and cex["goal_steps"]["last"] - cex["goal_steps"]["first"] >= 3


class GivesUpReach:
    """A backend whose solver fails at step 2 (what Reach-SDP reports when a solve is not OPTIMAL)."""

    name = "gives_up"

    def __init__(self, **_):
        from nnltl_plugins.reach.lp import LPReach

        self.inner = LPReach()

    def settings(self) -> dict:
        return {}

    def check_input(self, initial_set) -> None:
        self.inner.check_input(initial_set)

    def reach(self, system, controller, initial_set, t0=0):
        from nnltl.reach import ReachFailure

        yield next(iter(self.inner.reach(system, controller, initial_set, t0)))
        raise ReachFailure("solver status optimal_inaccurate")


def test_a_solver_failure_is_still_searched_for_a_counterexample(tmp_path):
    code, s = execute(case("case3", "cache.enabled=false", "reach._target_=tests.test_case_studies.GivesUpReach"), tmp_path)
    assert code == 0 and s["verdict"] == "not_verified"
    (attempt,) = s["attempts"]
    assert attempt["outcome"] == "solver_failed" and attempt["step"] == 2 and "optimal_inaccurate" in attempt["detail"]
    assert attempt["counterexample"]["found"] and attempt["counterexample"]["kind"] == "enters_forbidden"  # xi1 really hits l2
