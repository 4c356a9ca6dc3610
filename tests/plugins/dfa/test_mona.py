import itertools
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from ltlf2dfa.parser.ltlf import LTLfParser

from nnltl.errors import ToolMissingError
from nnltl.problem.automaton import PrunedDFA
from nnltl_plugins.dfa.formula import non_cosafe_operators
from nnltl_plugins.dfa.mona import MonaDFABuilder, parse_mona_output
from tests.ltlf_reference import accepts, holds

PAPER_EXAMPLE = "F l2 & (!l2 U l1)"
CASE_I = "F l1 & F l2 & (!(l3 | l4) U l1) & (!(l3 | l4) U l2)"
CASE_II = "F (l1 | l2) & (!(l3 | l4) U (l1 | l2))"
EX1_II = "F l1 & F l2 & F l3 & F l4 & (!l4 U l1)"
DISJOINT = [frozenset()] + [frozenset({a}) for a in ("l1", "l2", "l3", "l4")]


def words(atoms, rng, count=300, max_len=7):
    alphabet = [frozenset(c) for r in range(len(atoms) + 1) for c in itertools.combinations(atoms, r)]
    for _ in range(count):
        n = int(rng.integers(1, max_len + 1))
        yield tuple(alphabet[k] for k in rng.integers(0, len(alphabet), size=n))


def assert_matches_semantics(formula: str, dfa, rng) -> None:
    parsed = LTLfParser()(formula)
    atoms = sorted(set(parsed.find_labels()))
    for w in words(atoms, rng):
        assert accepts(dfa, w) == holds(parsed, w), (formula, [sorted(s) for s in w])


@pytest.fixture(scope="module")
def builder():
    return MonaDFABuilder()


def test_paper_example_states_accepting_and_pruned_edges(builder, rng):
    dfa = builder.build(PAPER_EXAMPLE, ["l1", "l2"])
    assert len(dfa.states) == 4 and len(dfa.accepting) == 1
    assert dfa.initial == "1"
    q0 = dfa.initial
    q1 = dfa.step(q0, frozenset({"l1"}))
    qF = dfa.step(q1, frozenset({"l2"}))
    assert qF in dfa.accepting and q1 not in dfa.accepting
    assert dfa.step(q0, frozenset()) == q0  # Ex. 2: X_{q0->q0} = X \ (l1 u l2)
    assert dfa.step(q0, frozenset({"l1", "l2"})) == qF  # X_{q0->qF} = l1 n l2
    pruned = PrunedDFA(dfa, DISJOINT[:3])
    assert (q0, qF) in pruned.pruned_edges  # needs two regions at once
    assert pruned.target_states(q0) == [q1]  # the l2-first sink is excluded
    assert pruned.guard(q1, q1) == {frozenset(), frozenset({"l1"})}  # Ex. 2: X_{q1->q1} = X \ l2
    assert_matches_semantics(PAPER_EXAMPLE, dfa, rng)


def test_case_formulas_match_ltlf_semantics(builder, rng):
    for formula, atoms in [
        (CASE_I, ["l1", "l2", "l3", "l4"]),
        (CASE_II, ["l1", "l2", "l3", "l4"]),
        (EX1_II, ["l1", "l2", "l3", "l4"]),
    ]:
        dfa = builder.build(formula, atoms)
        assert_matches_semantics(formula, dfa, rng)


def test_case_i_prunes_the_direct_edge_to_acceptance(builder):
    dfa = builder.build(CASE_I, ["l1", "l2", "l3", "l4"])
    pruned = PrunedDFA(dfa, DISJOINT)
    q0 = dfa.initial
    qF = next(iter(dfa.accepting))
    assert (q0, qF) in pruned.pruned_edges  # the paper: q0 -> qF requires l1 and l2 at once
    targets = pruned.target_states(q0)
    assert len(targets) == 2 and qF not in targets  # via l1 first or via l2 first
    for q in targets:
        assert pruned.target_states(q) == [qF]


def test_concurrent_builds_return_the_right_automata(builder):
    formulas = [PAPER_EXAMPLE, CASE_I, CASE_II, EX1_II, "F l1", "l1 U l2", "X l1 & F l3", "!(l3 | l4) U (l1 & X l2)"]

    def build_and_check(k):
        rng = np.random.default_rng(k)
        dfa = builder.build(formulas[k], ["l1", "l2", "l3", "l4"])
        assert_matches_semantics(formulas[k], dfa, rng)
        return len(dfa.states)

    with ThreadPoolExecutor(max_workers=8) as pool:
        sizes = list(pool.map(build_and_check, range(8)))
    assert all(s >= 2 for s in sizes)


def test_missing_mona_binary_says_how_to_install():
    with pytest.raises(ToolMissingError, match=r"apt-get install -y mona.*dfa=progression"):
        MonaDFABuilder(mona_binary="definitely-not-mona").build("F l1", ["l1"])


def test_non_cosafe_operators_are_detected():
    p = LTLfParser()
    assert non_cosafe_operators(p("F l1 & (!l2 U l1)")) == []
    assert non_cosafe_operators(p("G l1")) == ["Always"]
    assert non_cosafe_operators(p("!F l1")) == ["!Eventually"]
    assert non_cosafe_operators(p("!(l3 | l4) U l1")) == []


def test_dummy_state_is_dropped_and_unsatisfiable_formula_handled(builder):
    dfa = builder.build("l1 & !l1", ["l1"])  # MONA merges its dummy state 0 with the only other state
    assert not dfa.accepting and dfa.states == ("1",) and dfa.step("1", frozenset({"l1"})) == "1"
    raw = "DFA for formula with free variables: A\nInitial state: 0\nAccepting states: 2\nTransitions:\nState 0: X -> state 1\nState 1: 0 -> state 1\nState 1: 1 -> state 2\nState 2: X -> state 2\n"
    dfa = parse_mona_output(raw, ("a",))
    assert dfa.states == ("1", "2") and dfa.initial == "1"
    assert accepts(dfa, [frozenset({"a"})]) and not accepts(dfa, [frozenset()])
