"""Soundness property: on random planar tasks, every verified strategy passes 10,000-sample validation."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nnltl.compose.counterexample import SubtaskSimulator
from nnltl.compose.edge_rule import EdgeRule
from nnltl.compose.validation import validate
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA, build_dfa
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.sets import Box
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.search.dfs import ReachDFS
from tests.helpers import affine_controller

FORMULAS = [
    "F l1",
    "F l1 & (!l3 U l1)",
    "F (l1 & F l2)",
    "F l1 & F l2 & (!l3 U l1) & (!l3 U l2)",
    "F l2 & (!l2 U l1)",
    "F (l1 | l2) & (!l3 U (l1 | l2))",
]
CELLS = [(x, y) for x in (0, 3, 6) for y in (0, 3, 6)]  # region slots on a 3x3 grid, 1.5 wide


@st.composite
def tasks(draw):
    slots = draw(st.permutations(range(len(CELLS))))
    sizes = draw(st.lists(st.floats(0.6, 1.5), min_size=4, max_size=4))
    regions = {
        f"l{k + 1}": {"lo": list(CELLS[slots[k]]), "hi": [CELLS[slots[k]][0] + sizes[k], CELLS[slots[k]][1] + sizes[k]]}
        for k in range(3)
    }
    start = np.array(CELLS[slots[3]]) + sizes[3] / 2
    return dict(
        regions=regions,
        start=start,
        radius=draw(st.floats(0.02, 0.4)),
        formula=draw(st.sampled_from(FORMULAS)),
        gain=draw(st.floats(0.2, 0.9)),
        noise=draw(st.floats(0.0, 0.3)),
        seed=draw(st.integers(0, 2**16)),
        rule=draw(st.sampled_from(list(EdgeRule))),
    )


MIN_VERIFIED = (
    10  # of the 25 drawn tasks (derandomised), at least this many must verify (15 do) for the property to say much
)


@pytest.mark.slow
def test_every_verified_strategy_passes_monte_carlo_validation():
    """Every drawn task's initial set lies in one label cell (X0 sits in its own slot of the grid, away from every
    region); the tasks that do not verify are counted out, and enough of them must verify."""
    verified = []

    @settings(
        max_examples=25, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
    )
    @given(tasks())
    def check(task):
        rng = np.random.default_rng(task["seed"])
        lab = make_labeller(task["regions"], {"lo": [-2, -2], "hi": [10, 10]}, [0, 1], 2)
        x0 = Box(task["start"] - task["radius"], task["start"] + task["radius"])
        first = lab.symbol_of_set(x0)
        system = single_integrator(2, 0.5, 1.5)
        controllers = {
            name: affine_controller(
                task["gain"] * np.eye(2) / 0.5,
                np.array(r["lo"]) + (np.array(r["hi"]) - r["lo"]) / 2,
                name=f"xi{name[1:]}",
                noise=task["noise"],
                rng=rng,
                hidden=6,
            )
            for name, r in task["regions"].items()
        }
        controllers = {c.name: c for c in controllers.values()}
        problem = Problem(system, controllers, lab, x0, task["formula"], {})
        dfa = build_dfa(ProgressionDFABuilder(), task["formula"], lab.names, lab.label_alphabet)
        pruned = PrunedDFA(dfa, lab.feasible)
        simulator = SubtaskSimulator(problem, dfa, 300, rng, task["rule"])
        verifier = EdgeVerifier(problem, pruned, LPReach(budget=4, refine_max_budget=16), 40, task["rule"], simulator)
        outcome = ReachDFS(seed=0).search(dfa.step(dfa.initial, first), x0, pruned, verifier)
        if outcome.verified and outcome.strategy:
            report = validate(problem, dfa, outcome.strategy, 10_000, rng)
            assert report.clean, (task, report)
            verified.append(task)

    check()
    assert len(verified) >= MIN_VERIFIED, f"only {len(verified)} of 25 drawn tasks verified"
