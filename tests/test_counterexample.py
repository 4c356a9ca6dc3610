"""Counterexample search for a failed edge: real failures, and when no single switching time exists."""

import numpy as np
import torch

from nnltl.controllers import NNController, relu_mlp
from nnltl.counterexample import find_counterexample
from nnltl.regions import make_labeller
from nnltl.results import no_counterexample_reason
from nnltl.sets import Box
from nnltl.systems import single_integrator
from nnltl.verdict import Attempt, Outcome
from nnltl_plugins.dfa.mona import MonaDFABuilder

# goal l1 is a vertical strip at x in [4, 5]; l2 is an obstacle strip at x in [8, 9]
REGIONS = {"l1": {"lo": [4, -10], "hi": [5, 10]}, "l2": {"lo": [8, -10], "hi": [9, 10]}}


def constant_velocity(vx: float) -> NNController:
    """u = (vx, 0) everywhere: a ReLU network with zero weights and a bias."""
    module = relu_mlp([2, 4, 2])
    with torch.no_grad():
        for p in module.parameters():
            p.zero_()
        module[-1].bias.copy_(torch.tensor([vx, 0.0]))
    return NNController("xi1", module)


def search(x0: Box, vx: float, cap: int = 20) -> dict:
    lab = make_labeller(REGIONS, {"lo": [-20, -20], "hi": [20, 20]}, [0, 1], 2)
    dfa = MonaDFABuilder().build("F l1 & (!l2 U l1)", lab.names)
    q0 = dfa.initial
    q1 = dfa.step(q0, frozenset({"l1"}))
    failed = Attempt(q0, q1, "xi1", Outcome.ENTERS_FORBIDDEN, 3, "scripted", 0.0, 0.0, x0, 0)
    return find_counterexample(single_integrator(2, 1.0, 3.0), {"xi1": constant_velocity(vx)}, lab, dfa, x0, [],
                               failed, cap, 500, np.random.default_rng(0))


def test_trajectories_in_lockstep_leave_looseness_as_the_explanation():
    # x0 in [0.1, 0.4]: moving 1 per step, every trajectory enters [4, 5] at step 4
    cex = search(Box([0.1, -1], [0.4, 1]), vx=1.0)
    assert not cex["found"]
    assert cex["goal_steps"] == {"first": 4, "last": 4} and cex["one_switching_time_possible"]
    assert "too loose" in no_counterexample_reason({"outcome": "enters_forbidden", "counterexample": cex})


def test_trajectories_reaching_the_goal_at_different_steps_rule_out_one_switching_time():
    # x0 in [0, 3]: moving 1 per step, entries into [4, 5] spread over steps 1..4; none reaches l2 first
    cex = search(Box([0.0, -1], [3.0, 1]), vx=1.0)
    assert not cex["found"] and cex["enters_forbidden"] == 0 and cex["goal_not_reached"] == 0
    assert cex["goal_steps"]["first"] < cex["goal_steps"]["last"] and not cex["one_switching_time_possible"]
    reason = no_counterexample_reason({"outcome": "enters_forbidden", "counterexample": cex})
    assert "no single switching time" in reason and f"{cex['goal_steps']['first']}..{cex['goal_steps']['last']}" in reason


def test_a_trajectory_that_breaks_the_sub_task_is_a_counterexample():
    # moving 3 per step from [2.2, 2.8]: x jumps over l1 to [5.2, 5.8], then into l2 at [8.2, 8.8]
    cex = search(Box([2.2, -1], [2.8, 1]), vx=3.0)
    assert cex["found"] and cex["kind"] == "enters_forbidden" and cex["symbol"] == ["l2"]
    assert "goal_steps" not in cex


def test_leaving_the_workspace_breaks_the_sub_task():
    # moving -3 per step from [0, 1]: away from both strips, out of the workspace (x >= -20) at step 7
    cex = search(Box([0.0, -1], [1.0, 1]), vx=-3.0)
    assert cex["found"] and cex["kind"] == "enters_forbidden" and cex["outside_workspace"]
    assert cex["left_workspace"] == cex["enters_forbidden"] == cex["samples"] and cex["step"] == 7
