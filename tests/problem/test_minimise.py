"""Minimal DFAs over an alphabet, the product equivalence check, and the builder interface shim."""

import pytest

from nnltl.problem.automaton import DFA, DFABuilder, Guard, build_dfa
from nnltl.problem.minimise import distinguishing_word, minimal_dfa, minimise, symbol_order

E, A, B, AB = frozenset(), frozenset({"a"}), frozenset({"b"}), frozenset({"a", "b"})


def dfa(states, accepting, rows, atoms=("a", "b")):
    """rows: state -> [(pattern, dst), ...]."""
    return DFA(
        atoms,
        tuple(states),
        states[0],
        frozenset(accepting),
        {q: [(Guard(p), d) for p, d in r] for q, r in rows.items()},
    )


# "some a, then b" with a redundant copy of the waiting state and a state only {a, b} reaches
REDUNDANT = dfa(
    ["s", "w1", "w2", "x", "ok"],
    ["ok"],
    {
        "s": [("00", "s"), ("01", "s"), ("10", "w1"), ("11", "x")],
        "w1": [("00", "w2"), ("10", "w2"), ("01", "ok"), ("11", "ok")],
        "w2": [("00", "w1"), ("10", "w1"), ("01", "ok"), ("11", "ok")],
        "x": [("XX", "x")],
        "ok": [("XX", "ok")],
    },
)


def test_minimise_merges_equivalent_states_and_drops_unreachable_ones():
    disjoint = [E, A, B]
    m = minimise(REDUNDANT, disjoint)
    assert m.states == ("1", "2", "3") and m.initial == "1"  # s, w1~w2, ok; x needs {a, b}
    assert distinguishing_word(REDUNDANT, m, disjoint) is None
    assert m.step("1", A) == "2" and m.step("2", B) == "3" and m.accepting == {"3"}
    with pytest.raises(ValueError, match="0 successors"):
        m.step("1", AB)  # outside the alphabet: no guard
    full = minimise(REDUNDANT, [E, A, B, AB])
    assert len(full.states) == 4 and full.step("1", AB) != full.step("1", A)


def test_minimal_dfas_of_one_language_are_equal():
    other = dfa(
        ["p", "q", "r"], ["r"], {"p": [("1X", "q"), ("0X", "p")], "q": [("X1", "r"), ("X0", "q")], "r": [("XX", "r")]}
    )
    alphabet = [E, A, B, AB]
    assert minimise(other, alphabet) == minimise(minimise(other, alphabet), alphabet)
    assert minimise(other, [E, A, B]) == minimise(REDUNDANT, [E, A, B])


def test_distinguishing_word_is_a_shortest_witness():
    alphabet = [E, A, B]
    two_bs = dfa(
        ["1", "2", "3"], ["3"], {"1": [("X0", "1"), ("X1", "2")], "2": [("X0", "2"), ("X1", "3")], "3": [("XX", "3")]}
    )
    one_b = dfa(["1", "2"], ["2"], {"1": [("X0", "1"), ("X1", "2")], "2": [("XX", "2")]})
    assert distinguishing_word(two_bs, one_b, alphabet) == [B]
    assert distinguishing_word(two_bs, two_bs, alphabet) is None
    empty_ok = dfa(["1"], ["1"], {"1": [("XX", "1")]})
    nothing = dfa(["1"], [], {"1": [("XX", "1")]})
    assert distinguishing_word(empty_ok, nothing, alphabet) == []  # the empty word is compared too


def test_symbol_order_projects_and_sorts_by_cube():
    assert symbol_order([frozenset({"a", "z"}), A, E, frozenset({"z"})], ("b", "a")) == [E, A]
    assert symbol_order([A, B, E], ("a", "b")) == [E, B, A]  # cubes 00, 01, 10


def test_minimal_dfa_single_target_guard_is_total():
    m = minimal_dfa(("a",), [E, A], 0, [[0, 0]], [True])
    assert m.transitions == {"1": [(Guard("X"), "1")]}


class OldBuilder(DFABuilder):
    def build(self, formula, atoms):
        return DFA((), ("1",), "1", frozenset({"1"}), {"1": [(Guard(""), "1")]})


class NewBuilder(DFABuilder):
    def build(self, formula, atoms, alphabet=None):
        self.seen = alphabet
        return OldBuilder().build(formula, atoms)


def test_build_dfa_passes_the_alphabet_only_to_builders_that_take_it():
    assert build_dfa(OldBuilder(), "true", ["l1"], [E]).states == ("1",)
    new = NewBuilder()
    build_dfa(new, "true", ["l1"], [E, A])
    assert new.seen == [E, A]
