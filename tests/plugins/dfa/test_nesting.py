"""Deep formulas: over the nesting limit a one-line SpecError from both builders, never a RecursionError;
at the limit both builders still build."""

import logging

import pytest

from nnltl.errors import SpecError
from nnltl_plugins.dfa.formula import MAX_NESTING
from nnltl_plugins.dfa.mona import MonaDFABuilder
from nnltl_plugins.dfa.progression import ProgressionDFABuilder

ATOMS = ["l1", "l2"]
BUILDERS = [MonaDFABuilder, ProgressionDFABuilder]


def chain(op: str, k: int) -> str:
    """l1 op l2 op l1 ... with k operands."""
    return f" {op} ".join((ATOMS * k)[:k])


TOO_DEEP = {
    "F F ... l1": ("F " * 600 + "l1", 600),
    "X X ... l1": ("X " * 500 + "l1", 500),
    "((( l1 )))": ("(" * 600 + "l1" + ")" * 600, 600),
    "U chain of 1000": (chain("U", 1000), 999),
    "-> chain": (chain("->", 300), 299),
    "one level over": ("!" * (MAX_NESTING + 1) + "l1", MAX_NESTING + 1),
}


@pytest.fixture(autouse=True)
def _quiet(caplog):
    caplog.set_level(logging.ERROR, logger="nnltl_plugins.dfa.formula")  # co-safe warnings of R chains


@pytest.mark.parametrize("builder", BUILDERS, ids=lambda b: b.name)
@pytest.mark.parametrize("name", TOO_DEEP)
def test_too_deep_is_a_one_line_spec_error(builder, name):
    formula, levels = TOO_DEEP[name]
    with pytest.raises(SpecError) as info:
        builder().build(formula, ATOMS)
    message = str(info.value)
    assert message.startswith(f"formula too deeply nested ({levels} levels, limit {MAX_NESTING})")
    assert "\n" not in message


AT_LIMIT = {
    "parentheses": "(" * MAX_NESTING + "l1" + ")" * MAX_NESTING,
    "-> chain": chain("->", MAX_NESTING + 1),
    "<-> chain": chain("<->", MAX_NESTING + 1),
    "F X U mixed": "(F (X (l1 U " * (MAX_NESTING // 6) + "l2" + ")))" * (MAX_NESTING // 6),
    "! ... l1": "!" * MAX_NESTING + "l1",
}


@pytest.mark.parametrize("builder", BUILDERS, ids=lambda b: b.name)
@pytest.mark.parametrize("name", AT_LIMIT)
def test_at_the_limit_both_builders_build(builder, name):
    assert builder().build(AT_LIMIT[name], ATOMS).states


@pytest.mark.parametrize(
    "formula",
    ["F " * MAX_NESTING + "l1", "X " * MAX_NESTING + "l1", chain("U", MAX_NESTING + 1), chain("R", MAX_NESTING + 1)],
)
def test_at_the_limit_progression_builds_unary_and_until_chains(formula):
    assert ProgressionDFABuilder().build(formula, ATOMS).states  # MONA takes seconds on these: covered by the mixed one


def test_a_long_conjunction_is_one_level():
    formula = " & ".join(f"F {a}" for a in ATOMS * 1000)  # 2000 conjuncts
    dfa = ProgressionDFABuilder().build(formula, ATOMS)
    assert len(dfa.states) == 4  # nothing seen, l1 seen, l2 seen, both seen
