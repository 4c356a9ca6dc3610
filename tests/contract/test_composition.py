"""The contract of every registered composition (conf/composition/*.yaml), with every registered reach backend: the
paper example runs to a verified verdict whose Monte-Carlo validation found nothing wrong (the backend accepts every
set the composition hands it), and the composition's settings are deterministic."""

from __future__ import annotations

import json

import pytest

from nnltl.compose.composition import Composition
from nnltl.run.app import execute
from tests.contract.registry import SLOW, build, config, params, registered, target

COMPOSITIONS = params("composition")
RUNS = [
    pytest.param(c, r, id=f"{c}-{r}", marks=[pytest.mark.slow] if r in SLOW["reach"] else [])
    for c in registered("composition")
    for r in registered("reach")
]


@pytest.mark.parametrize("name", COMPOSITIONS)
def test_the_target_is_a_composition_with_deterministic_settings(name, tmp_path):
    assert issubclass(target("composition", name), Composition)
    settings = build("composition", name, tmp_path).settings()
    assert settings == build("composition", name, tmp_path).settings()
    json.dumps(settings)  # recorded in result.json


@pytest.mark.parametrize("composition, reach", RUNS)
def test_the_paper_example_verifies_and_validates_with_every_backend(composition, reach, tmp_path):
    cfg = config("composition", composition, tmp_path, f"reach={reach}", "tracking=none", "plots.enabled=false")
    code, summary = execute(cfg, tmp_path)
    assert (code, summary["verdict"]) == (0, "verified"), summary.get("error") or summary.get("attempts")
    validation = summary["validation"]
    assert validation["samples"] >= 10_000 and validation.get("done", validation["samples"]) == validation["samples"]
    failures = {k: v for k, v in validation.items() if k not in ("samples", "done") and isinstance(v, int) and v}
    assert not failures, validation
