"""The contract of every registered search strategy (conf/search/*.yaml), on a tiny planar task of two edges
(reach l1, then l2): a well-formed outcome (a chain of verified edges from the root to acceptance, each starting
where and when the last one ended, that passes Monte-Carlo validation), the same outcome twice, an outcome that
survives a pickle (the figure process gets it so), and `max_depth` respected and reported."""

from __future__ import annotations

import pickle
from itertools import pairwise

import numpy as np
import pytest

from nnltl.compose.search import SearchStrategy
from nnltl.compose.validation import validate
from nnltl.compose.verdict import SearchOutcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA, build_dfa
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.sets import Box
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from nnltl_plugins.reach.lp import LPReach
from tests.contract.registry import build, params, target
from tests.helpers import affine_controller

STRATEGIES = params("search")
REGIONS = {"l1": {"lo": [2.0, 0.0], "hi": [3.0, 1.0]}, "l2": {"lo": [5.0, 0.0], "hi": [6.0, 1.0]}}
FORMULA = "F (l1 & F l2)"  # two edges: no strategy of one


def tiny_task() -> tuple[Problem, PrunedDFA, str, EdgeVerifier]:
    """The planar task, its pruned DFA, the search's root and a fresh edge verifier (lp sets, exact for these affine controllers)."""
    lab = make_labeller(REGIONS, {"lo": [-1, -1], "hi": [7, 2]}, [0, 1], 2)
    controllers = {
        f"xi{k}": affine_controller(np.eye(2), np.add(r["lo"], r["hi"]) / 2, name=f"xi{k}")
        for k, r in enumerate(REGIONS.values(), start=1)
    }
    x0 = Box([0.0, 0.3], [0.4, 0.7])
    problem = Problem(single_integrator(2, 0.5, 1.5), controllers, lab, x0, FORMULA, {})
    dfa = build_dfa(ProgressionDFABuilder(), FORMULA, lab.names, lab.label_alphabet)
    pruned = PrunedDFA(dfa, lab.feasible)
    root = dfa.step(dfa.initial, lab.symbol_of_set(x0))
    return problem, pruned, root, EdgeVerifier(problem, pruned, LPReach(partition="none"), 30)


def search(name: str, tmp_path, *overrides: str) -> tuple[SearchOutcome, Problem, PrunedDFA, str]:
    problem, pruned, root, verifier = tiny_task()
    return (
        build("search", name, tmp_path, *overrides).search(root, problem.initial_set, pruned, verifier),
        problem,
        pruned,
        root,
    )


@pytest.mark.parametrize("name", STRATEGIES)
def test_the_target_is_a_search_strategy(name):
    assert issubclass(target("search", name), SearchStrategy)


@pytest.mark.parametrize("name", STRATEGIES)
def test_the_outcome_is_a_chain_of_verified_edges_to_acceptance_that_validates(name, tmp_path):
    outcome, problem, pruned, root = search(name, tmp_path)
    assert outcome.verified and len(outcome.strategy) >= 2, outcome.notes
    first, last = outcome.strategy[0], outcome.strategy[-1]
    assert first.src == root and first.t0 == 0 and first.initial_set is problem.initial_set
    assert pruned.is_accepting(last.dst)
    for before, after in pairwise(outcome.strategy):
        assert (
            after.src == before.dst and after.t0 == before.t0 + before.horizon and after.initial_set is before.final_set
        )
    assert all(a.verified for a in outcome.strategy)
    assert validate(problem, pruned.dfa, outcome.strategy, 2000, np.random.default_rng(0)).clean


@pytest.mark.parametrize("name", STRATEGIES)
def test_the_same_task_gives_the_same_outcome_and_it_survives_a_pickle(name, tmp_path):
    first, _, _, _ = search(name, tmp_path)
    again, _, _, _ = search(name, tmp_path)
    copy = pickle.loads(pickle.dumps(first))
    for other in (again, copy):
        assert other.verified == first.verified and other.notes == first.notes
        assert [a.to_dict() | {"seconds": 0, "reach_seconds": 0} for a in other.strategy] == [
            a.to_dict() | {"seconds": 0, "reach_seconds": 0} for a in first.strategy
        ]
    assert build("search", name, tmp_path).settings() == build("search", name, tmp_path).settings()


@pytest.mark.parametrize("name", STRATEGIES)
def test_max_depth_is_respected_and_reported(name, tmp_path):
    outcome, _, _, _ = search(name, tmp_path, "max_depth=1")
    assert not outcome.verified and outcome.strategy == []
    notes = outcome.notes
    assert "max_depth" in notes.caps_hit, notes
