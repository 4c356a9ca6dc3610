"""The contract of every registered DFA builder (conf/dfa/*.yaml): its DFA of a random LTLf formula accepts exactly
the words the reference evaluator says satisfy it (tests/ltlf_reference.py), every two builders build the same
language over any alphabet, and a formula that is malformed or names no region is a one-line SpecError."""

from __future__ import annotations

import itertools
import logging

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nnltl.errors import SpecError
from nnltl.problem.automaton import DFABuilder, build_dfa
from nnltl.problem.minimise import distinguishing_word
from nnltl_plugins.dfa.formula import parse_formula
from tests.contract.registry import build, params, registered, target
from tests.ltlf_reference import FULL, REGIONS, accepts, alphabets, formulas, holds

BUILDERS = params("dfa")
SLOW = {"mona"}  # a MONA process per formula: ~8 s for the 150 formulas of the reference check
PAIRS = [pytest.param(a, b, id=f"{a}-{b}") for a, b in itertools.combinations(registered("dfa"), 2)]
SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
BAD = [
    ("F l2 & (!l2 U ", "column 15: unexpected end"),
    ("F l1 ) ", "column 6"),
    ("F l7", "l7 name no region"),
    ("F (l1 & ", "unexpected end"),
]


@pytest.fixture(autouse=True)
def _quiet(caplog):
    caplog.set_level(logging.ERROR, logger="nnltl_plugins.dfa.formula")  # co-safe warnings of random formulas


@pytest.mark.parametrize("name", BUILDERS)
def test_the_target_is_a_dfa_builder(name):
    assert issubclass(target("dfa", name), DFABuilder)


@pytest.mark.parametrize("name", params("dfa", SLOW))
def test_random_formulas_agree_with_the_reference_evaluator(name, tmp_path):
    builder = build("dfa", name, tmp_path)

    @settings(max_examples=150, **SETTINGS)
    @given(formulas, st.lists(st.lists(st.sampled_from(FULL), min_size=1, max_size=6), min_size=5, max_size=5))
    def check(formula, words):
        dfa = build_dfa(builder, formula, REGIONS, FULL)
        parsed = parse_formula(formula)
        for w in words:
            assert accepts(dfa, w) == holds(parsed, tuple(w)), (formula, [sorted(s) for s in w])

    check()


@pytest.mark.slow  # > 10 s: 400 formulas, each built by both
@pytest.mark.parametrize("first, second", PAIRS)
def test_every_two_builders_build_the_same_language_over_any_alphabet(first, second, tmp_path):
    one, other = build("dfa", first, tmp_path), build("dfa", second, tmp_path)

    @settings(max_examples=400, **SETTINGS)
    @given(formulas, alphabets)
    def check(formula, alphabet):
        a, b = (build_dfa(builder, formula, REGIONS, alphabet) for builder in (one, other))
        for dfa in (a, b):  # total and deterministic on the alphabet (step raises otherwise)
            for q in dfa.states:
                for sym in alphabet:
                    dfa.step(q, sym)
        witness = distinguishing_word(a, b, alphabet)
        assert witness is None, f"{formula!r}: {first} and {second} disagree on {[sorted(s) for s in witness]}"

    check()


@pytest.mark.parametrize("formula, match", BAD, ids=[f for f, _ in BAD])
@pytest.mark.parametrize("name", BUILDERS)
def test_a_bad_formula_is_a_one_line_spec_error(name, formula, match, tmp_path):
    with pytest.raises(SpecError, match=match) as error:
        build_dfa(
            build("dfa", name, tmp_path), formula, ["l1", "l2"], [frozenset(), frozenset({"l1"}), frozenset({"l2"})]
        )
    assert "\n" not in str(error.value)
