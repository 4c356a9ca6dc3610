"""The time-triggered composition as a plugin: its search stage built with it (and only with it), its edge rule checked,
and the first symbol each composition declares."""

import re

import pytest

from nnltl.compose.edge_rule import EdgeRule
from nnltl.config.stages import instantiate_stage
from nnltl.errors import ConfigError, SpecError
from nnltl.run.orchestrator import build_problem
from nnltl_plugins.composition.event import EventTriggered
from nnltl_plugins.composition.time import TimeTriggered
from nnltl_plugins.search.bfs import BreadthFirst
from tests.helpers import cfg_for

BROKEN_SEARCH = "search._target_=no.such.Search"


def test_the_time_composition_builds_the_configured_search_and_rule():
    composition = instantiate_stage(
        cfg_for("composition=time", "search=bfs", "search.max_depth=7", "verify.rule=strict").composition, "composition"
    )
    assert isinstance(composition, TimeTriggered) and isinstance(composition.search, BreadthFirst)
    assert composition.search.config.max_depth == 7 and composition.rule is EdgeRule.STRICT


def test_a_broken_search_stage_is_an_error_of_the_time_composition_only():
    with pytest.raises(ConfigError, match="cannot build the search stage"):
        instantiate_stage(cfg_for(BROKEN_SEARCH).composition, "composition")
    assert isinstance(
        instantiate_stage(cfg_for(BROKEN_SEARCH, "composition=event").composition, "composition"), EventTriggered
    )


def test_an_unknown_edge_rule_is_one_line():
    with pytest.raises(ConfigError, match=re.escape("verify.rule must be one of settle, strict, got 'loose'")):
        instantiate_stage(cfg_for("verify.rule=loose").composition, "composition")


def test_each_composition_declares_its_first_symbol():
    """X0 across two label cells: the time composition refuses it (one line), the event one starts before any symbol."""
    problem = build_problem(cfg_for("+experiment=paper_example", "spec.initial_set.center=[2.4,2.4]"))
    with pytest.raises(SpecError, match="not inside one label cell"):
        TimeTriggered(BreadthFirst()).first_symbol(problem)
    assert EventTriggered(horizon_cap=5).first_symbol(problem) is None
    inside = build_problem(cfg_for("+experiment=paper_example"))
    assert EventTriggered(horizon_cap=5).first_symbol(inside) == TimeTriggered(BreadthFirst()).first_symbol(inside)


def test_the_core_dispatches_on_no_composition_kind():
    """No comparison in nnltl/ against a built-in composition's kind, nor on any `.kind` of a composition: each
    composition owns what depends on it (a strategy type may still write its own kind into its record)."""
    import ast
    from pathlib import Path

    import nnltl

    kinds = {TimeTriggered.kind, EventTriggered.kind}
    found = []
    for path in Path(nnltl.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare):
                operands = [node.left, *node.comparators]
                if any(isinstance(o, ast.Constant) and o.value in kinds for o in operands) or any(
                    isinstance(o, ast.Attribute) and o.attr == "kind" and "composition" in ast.unparse(o)
                    for o in operands
                ):
                    found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    assert found == []
