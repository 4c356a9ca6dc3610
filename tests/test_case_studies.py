"""UAV case studies I-III in-process with the shipped controllers and the default backend and edge rule."""

import itertools

import pytest
from hydra import compose, initialize_config_dir

from nnltl.reach.backend import ReachBackend
from nnltl.run.app import CONF_DIR, execute

pytestmark = pytest.mark.slow  # each case runs the whole engine on the 6-D quadrotor (with 10,000-sample validation)


def case(name: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(
            config_name="config",
            overrides=[
                f"+experiment={name}",
                "composition=time",  # the paper's case studies, time-triggered (auto verifies them by time too)
                "plots.enabled=false",
                "tracking=none",
                "counterexample.samples=500",
                *overrides,
            ],
        )


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = {}
    for name in ("case1", "case2", "case3"):
        code, summary = execute(case(name), tmp_path_factory.mktemp(name))
        assert code == 0
        out[name] = summary
    return out


def clean(validation: dict) -> bool:
    return (
        validation["samples"] == 10_000
        and validation["rejected_words"] == validation["outside_reach_sets"] == validation["left_workspace"] == 0
    )


def test_case_i_is_verified_with_xi2_then_xi1_and_validated(results):
    s = results["case1"]
    assert s["verdict"] == "verified" and s["edge_rule"] == "settle"
    assert [step["controller"] for step in s["strategy"]] == ["xi2", "xi1"]
    assert all(step["horizon"] >= 1 for step in s["strategy"]) and s["total_horizon"] == sum(
        step["horizon"] for step in s["strategy"]
    )
    assert clean(s["validation"])


def test_case_i_visiting_l1_first_really_crosses_l2(results):
    s = results["case1"]
    via_l1 = [a for a in s["attempts"] if a["controller"] == "xi1" and a["from"] == s["dfa"]["search_root"]]
    assert via_l1 and via_l1[0]["outcome"] == "enters_forbidden" and via_l1[0]["counterexample"]["found"]


def test_case_ii_tries_the_poor_xi1_first_then_verifies_with_xi2(results):
    s = results["case2"]
    first = s["attempts"][0]
    assert first["controller"] == "xi1" and first["outcome"] != "verified"
    cex = first["counterexample"]  # it flies down through the workspace's floor (z = -1) without reaching l1
    assert (
        cex["found"]
        and cex["kind"] == "enters_forbidden"
        and cex["outside_workspace"]
        and cex["left_workspace"] == cex["samples"]
    )
    assert s["verdict"] == "verified" and [step["controller"] for step in s["strategy"]] == ["xi2"]
    assert clean(s["validation"])


def test_case_ii_retries_xi2_with_more_pieces_after_simulation_shows_the_sets_are_loose(tmp_path):
    """With 4 pieces of X0 (the default 16 verify it at once) xi2's sets are too loose, which simulation tells."""
    code, s = execute(case("case2", "reach.budget=4"), tmp_path)
    assert code == 0 and s["verdict"] == "verified"
    xi2 = [a for a in s["attempts"] if a["controller"] == "xi2"]
    assert xi2[0]["outcome"] != "verified" and xi2[0]["counterexample"]["explanation"] == "loose_sets"
    assert xi2[-1]["outcome"] == "verified" and xi2[-1]["refinement"]["settings"]["budget"] > 4
    levels = [a["refinement"]["level"] for a in xi2[1:]]
    assert levels[0] == 1 and levels == sorted(levels) and all(levels.count(k) <= 2 for k in levels)
    for a, b in itertools.pairwise(xi2[1:]):  # a level tried twice: its continuation from a re-cut R_k, then from X0
        if a["refinement"]["level"] == b["refinement"]["level"]:
            assert "restart_step" in a["refinement"] and "restart_step" not in b["refinement"]


def test_case_iii_enters_l2_before_l1_with_a_real_counterexample(results):
    s = results["case3"]
    assert s["verdict"] == "not_verified"
    first = s["attempts"][0]
    assert first["controller"] == "xi1" and first["outcome"] == "enters_forbidden" and "l2" in first["detail"]
    cex = first["counterexample"]
    assert (
        cex["found"]
        and cex["kind"] == "enters_forbidden"
        and cex["symbol"] == ["l2"]
        and cex["explanation"] == "real_failure"
    )


def test_case_i_under_the_strict_rule_has_no_common_switching_time(tmp_path):
    """The paper's rule needs every trajectory to enter l2 at one step; from case I's X0 they enter over several."""
    code, s = execute(case("case1", "verify.rule=strict"), tmp_path)
    assert code == 0 and s["verdict"] == "not_verified" and s["edge_rule"] == "strict"
    edge = next(a for a in s["attempts"] if a["controller"] == "xi2")
    assert edge["outcome"] == "enters_forbidden" and "only partly inside the goal" in edge["detail"]
    cex = edge["counterexample"]
    assert not cex["found"] and cex["explanation"] == "no_common_switching_time"
    assert cex["goal_steps"]["last"] - cex["goal_steps"]["first"] >= 3


class GivesUpReach(ReachBackend):
    """A backend whose solver fails at step 2 (what Reach-SDP reports when a solve is not OPTIMAL)."""

    name = "gives_up"

    def __init__(self, **_):
        from nnltl_plugins.reach.lp import LPReach

        self.inner = LPReach()
        self.input_types = self.inner.input_types

    def settings(self) -> dict:
        return {}

    def refined(self):
        return None

    def check_input(self, initial_set) -> None:
        self.inner.check_input(initial_set)

    def reach(self, system, controller, initial_set, t0=0):
        from nnltl.reach.backend import ReachFailure

        yield next(iter(self.inner.reach(system, controller, initial_set, t0)))
        raise ReachFailure("solver status optimal_inaccurate")


def test_a_solver_failure_is_still_searched_for_a_counterexample(tmp_path):
    code, s = execute(
        case(
            "case3",
            "cache.enabled=false",
            "counterexample.first=0",  # else simulation refutes the edge first
            "reach._target_=tests.test_case_studies.GivesUpReach",
        ),
        tmp_path,
    )
    assert code == 0 and s["verdict"] == "not_verified"
    (attempt,) = s["attempts"]
    assert attempt["outcome"] == "solver_failed" and attempt["step"] == 2 and "optimal_inaccurate" in attempt["detail"]
    assert (
        attempt["counterexample"]["found"] and attempt["counterexample"]["kind"] == "enters_forbidden"
    )  # xi1 really hits l2
