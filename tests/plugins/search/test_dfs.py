import numpy as np

from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.sets import Box
from nnltl_plugins.dfa.mona import MonaDFABuilder
from nnltl_plugins.search.dfs import ReachDFS
from tests.helpers import random_controller

REGIONS = {f"l{k}": {"lo": [2 * k, 0], "hi": [2 * k + 1, 1]} for k in (1, 2, 3)}


class PerController:
    """Backend stub: each controller jumps straight into its region, or into l3 when 'bad'."""

    name = "stub"

    def __init__(self, bad=()):
        self.bad = set(bad)

    def check_input(self, s):
        pass

    def reach(self, system, controller, initial_set, t0=0):
        k = 3 if controller.name in self.bad else int(controller.name[2:])
        while True:
            yield Box([2 * k + 0.4, 0.4], [2 * k + 0.6, 0.6])


def make(formula, bad=(), seed=0):
    lab = make_labeller(REGIONS, None, [0, 1], 2)
    dfa = MonaDFABuilder().build(formula, lab.names)
    pruned = PrunedDFA(dfa, lab.feasible)
    rng = np.random.default_rng(0)
    ctrls = {f"xi{k}": random_controller(rng, 2, 2, name=f"xi{k}") for k in (1, 2, 3)}
    x0 = Box([0, 0], [0.1, 0.1])
    v = EdgeVerifier(
        Problem(single_integrator(2, 1.0, 1.0), ctrls, lab, x0, formula, {}), pruned, PerController(bad), 5
    )
    root = dfa.step(dfa.initial, frozenset())
    return ReachDFS(seed=seed), root, pruned, v


def test_finds_a_strategy_in_either_order():
    search, root, pruned, v = make("F l1 & F l2 & (!l3 U l1) & (!l3 U l2)")
    out = search.search(root, Box([0, 0], [0.1, 0.1]), pruned, v)
    assert out.verified and sorted(a.controller for a in out.strategy) == ["xi1", "xi2"]
    assert pruned.is_accepting(out.strategy[-1].dst)


def test_backtracks_when_one_order_fails():
    # xi2 always lands in l3: neither order verifies, and DFS must try both branches before giving up.
    search, root, pruned, v = make("F l1 & F l2 & (!l3 U l1) & (!l3 U l2)", bad={"xi2"})
    out = search.search(root, Box([0, 0], [0.1, 0.1]), pruned, v)
    assert not out.verified
    tried = {(a.src, a.dst, a.controller) for a in v.attempts}
    assert len([t for t in tried if t[2] == "xi1"]) >= 1 and len([t for t in tried if t[2] == "xi2"]) >= 2


def test_random_choice_is_seeded_and_reproducible():
    orders = set()
    for seed in range(8):
        runs = []
        for _ in range(2):
            search, root, pruned, v = make("F l1 & F l2", seed=seed)
            out = search.search(root, Box([0, 0], [0.1, 0.1]), pruned, v)
            runs.append(tuple(a.controller for a in out.strategy))
        assert runs[0] == runs[1]
        orders.add(runs[0])
    assert orders == {("xi1", "xi2"), ("xi2", "xi1")}  # both branches get chosen across seeds
