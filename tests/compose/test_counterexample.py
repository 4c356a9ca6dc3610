"""Simulated trajectories of a failed edge, judged by the edge rule: real failure, no common H, or loose sets."""

import numpy as np
import pytest
import torch

from nnltl.compose.counterexample import (
    LOOSE_SETS,
    NO_COMMON_SWITCHING_TIME,
    REAL_FAILURE,
    SubtaskSimulator,
    verified_prefix,
)
from nnltl.compose.edge_rule import EdgeRule
from nnltl.compose.verdict import Attempt, Counterexample, Outcome
from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.run.results import no_counterexample_reason
from nnltl.sets import Box
from nnltl_plugins.dfa.mona import MonaDFABuilder

# goal l1 is a vertical strip at x in [4, 5]; l2 is an obstacle strip at x in [8, 9]
REGIONS = {"l1": {"lo": [4, -10], "hi": [5, 10]}, "l2": {"lo": [8, -10], "hi": [9, 10]}}
REACH_L1_AVOIDING_L2 = "F l1 & (!l2 U l1)"
STAY_IN_L1_UNTIL_L2 = "(!l1 & !l2) U (l1 & (l1 U l2))"  # once in l1, leaving it towards {} is a failure


def constant_velocity(vx: float) -> NNController:
    """u = (vx, 0) everywhere: a ReLU network with zero weights and a bias."""
    module = relu_mlp([2, 4, 2])
    with torch.no_grad():
        for p in module.parameters():
            p.zero_()
        module[-1].bias.copy_(torch.tensor([vx, 0.0]))
    return NNController("xi1", module)


def failed_with(cex: Counterexample) -> Attempt:
    """A failed attempt whose simulation found `cex`."""
    return Attempt("1", "2", "xi1", Outcome.ENTERS_FORBIDDEN, 3, "", 0.0, 0.0, None, 0, counterexample=cex)


def check(
    x0: Box, vx: float, rule: EdgeRule = EdgeRule.SETTLE, formula: str = REACH_L1_AVOIDING_L2, cap: int = 20
) -> Counterexample:
    lab = make_labeller(REGIONS, {"lo": [-20, -20], "hi": [20, 20]}, [0, 1], 2)
    dfa = MonaDFABuilder().build(formula, lab.names)
    q0 = dfa.initial
    q1 = dfa.step(q0, frozenset({"l1"}))
    problem = Problem(single_integrator(2, 1.0, 3.0), {"xi1": constant_velocity(vx)}, lab, x0, formula, {})
    failed = Attempt(q0, q1, "xi1", Outcome.ENTERS_FORBIDDEN, 3, "scripted", 0.0, 0.0, x0, 0)
    return SubtaskSimulator(problem, dfa, 500, np.random.default_rng(0), rule).check(failed, [], cap)


@pytest.mark.parametrize("rule", list(EdgeRule))
def test_trajectories_in_lockstep_leave_looseness_as_the_explanation(rule):
    # x0 in [0.1, 0.4]: moving 1 per step, every trajectory enters [4, 5] at step 4
    cex = check(Box([0.1, -1], [0.4, 1]), vx=1.0, rule=rule)
    assert not cex.found and cex.explanation == LOOSE_SETS
    assert cex.goal_steps == {"first": 4, "last": 4} and cex.one_switching_time_possible
    assert cex.switching_steps["first"] == 4
    assert "too loose" in no_counterexample_reason(failed_with(cex))


def test_spread_arrivals_have_no_common_switching_time_under_strict():
    # x0 in [0, 3]: moving 1 per step, entries into [4, 5] spread over steps 1..4; none reaches l2 first
    cex = check(Box([0.0, -1], [3.0, 1]), vx=1.0, rule=EdgeRule.STRICT)
    assert not cex.found and cex.enters_forbidden == 0 and cex.goal_not_reached == 0
    assert cex.explanation == NO_COMMON_SWITCHING_TIME and not cex.one_switching_time_possible
    assert cex.goal_steps["first"] < cex.goal_steps["last"]
    reason = no_counterexample_reason(failed_with(cex))
    assert "no single switching time" in reason and f"arrives only at step {cex.goal_steps['last']}" in reason


def test_spread_arrivals_that_settle_in_the_target_share_a_switching_time_under_settle():
    # the same spread: once l1 is visited the task is done, so every symbol keeps the target state, until the
    # trajectory from x = 3 leaves the workspace (x <= 20) after step 17
    cex = check(Box([0.0, -1], [3.0, 1]), vx=1.0)
    assert not cex.found and cex.explanation == LOOSE_SETS
    assert cex.switching_steps == {"first": cex.goal_steps["last"], "last": 17}


def test_spread_arrivals_that_leave_the_target_have_no_common_switching_time_under_settle():
    # once in l1 the run must stay in l1; moving 1 per step through a strip 1 wide, each stays about one step
    cex = check(Box([0.0, -1], [3.0, 1]), vx=1.0, formula=STAY_IN_L1_UNTIL_L2)
    assert not cex.found and cex.explanation == NO_COMMON_SWITCHING_TIME
    late, early = cex.latest_arrival, cex.earliest_departure
    assert early["stays_until"] < late["arrives"] and early["arrives"] <= early["stays_until"]


def test_a_trajectory_that_breaks_the_sub_task_is_a_counterexample():
    # moving 3 per step from [2.2, 2.8]: x jumps over l1 to [5.2, 5.8], then into l2 at [8.2, 8.8]
    cex = check(Box([2.2, -1], [2.8, 1]), vx=3.0)
    assert cex.found and cex.explanation == REAL_FAILURE and cex.kind == "enters_forbidden" and cex.symbol == ["l2"]
    assert cex.goal_steps is None


def test_leaving_the_workspace_breaks_the_sub_task():
    # moving -3 per step from [0, 1]: away from both strips, out of the workspace (x >= -20) at step 7
    cex = check(Box([0.0, -1], [1.0, 1]), vx=-3.0)
    assert cex.found and cex.kind == "enters_forbidden" and cex.outside_workspace
    assert cex.left_workspace == cex.enters_forbidden == cex.samples and cex.step == 7


def test_never_arriving_within_the_cap_is_goal_not_reached():
    cex = check(Box([0.0, -1], [1.0, 1]), vx=0.1, cap=5)
    assert cex.found and cex.kind == "goal_not_reached" and cex.goal_not_reached == cex.samples


def test_verified_prefix_follows_stays_cut_short():
    """The exhaustive search keeps the first d sets of a stay; the chain back to X0 must find them."""
    x0, a, b = Box([0, 0], [1, 1]), Box([1, 1], [2, 2]), Box([2, 2], [3, 3])
    stay = Attempt("q", "q", "xi1", Outcome.VERIFIED, 2, "", 0.0, 0.0, x0, 0, [a, b])
    edge = Attempt("q", "r", "xi2", Outcome.ENTERS_FORBIDDEN, 1, "", 0.0, 0.0, a, 1)
    (prefix,) = verified_prefix(edge, [stay, edge], x0)
    assert prefix.horizon == 1 and prefix.sets.items() == [(1, a)] and prefix.controller == "xi1"
    assert (
        verified_prefix(
            Attempt("q", "r", "xi2", Outcome.ENTERS_FORBIDDEN, 1, "", 0.0, 0.0, Box([5, 5], [6, 6]), 0), [stay], x0
        )
        is None
    )


def test_trajectories_that_blow_up_are_counted_never_reported():
    from nnltl.problem.plant import LinearSystem

    # no workspace: the trajectories stay undecided until they overflow (a trajectory that breaks the
    # sub-task at a finite state before it blows up is a real counterexample and is reported)
    lab = make_labeller(REGIONS, None, [0, 1], 2)
    dfa = MonaDFABuilder().build(REACH_L1_AVOIDING_L2, lab.names)
    q0 = dfa.initial
    x0 = Box([0.1, -1], [0.4, 1])
    exploding = LinearSystem.create(1e200 * np.eye(2), np.eye(2), [-1, -1], [1, 1])  # x overflows to inf in two steps
    problem = Problem(exploding, {"xi1": constant_velocity(1.0)}, lab, x0, REACH_L1_AVOIDING_L2, {})
    failed = Attempt(
        q0, dfa.step(q0, frozenset({"l1"})), "xi1", Outcome.ENTERS_FORBIDDEN, 3, "scripted", 0.0, 0.0, x0, 0
    )
    with np.errstate(over="ignore", invalid="ignore"):
        cex = SubtaskSimulator(problem, dfa, 200, np.random.default_rng(0), EdgeRule.SETTLE).check(failed, [], 5)
    assert cex.non_finite == 200 and cex.samples == 0 and not cex.found and cex.x0 is None
