"""Every registered plugin of a stage kind: one per conf/<group>/*.yaml, built from its YAML as a run builds it.

A new plugin joins the conformance suite (tests/contract/) by its YAML alone. One that needs something a run's
config does not give it in a test (a store in the test's temporary folder) adds its overrides to FIXTURES, one line.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hydra.utils import get_object

from nnltl.config.paths import CONF_DIR
from nnltl.config.stages import instantiate_stage
from tests.helpers import cfg_for

# group -> plugin name -> the extra overrides it needs in a test (given the test's temporary folder)
FIXTURES: dict[str, dict[str, Callable[[Path], list[str]]]] = {
    "tracking": {"mlflow": lambda tmp: [f"tracking.uri=sqlite:///{tmp}/mlflow.db", "tracking.worker=false"]},
}


# group -> the plugins whose checks take seconds each (marked slow: `make test` runs them, the fast tier does not)
SLOW: dict[str, set[str]] = {"reach": {"sdp"}, "tracking": {"mlflow"}}


def registered(group: str) -> list[str]:
    """The names of the plugins of a config group: its YAML files."""
    names = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
    assert names, f"conf/{group}/ holds no plugin"
    return names


def params(group: str, slow: set[str] | None = None) -> list[Any]:
    """pytest parameters, one per plugin of the group; those in `slow` (by default the group's SLOW) marked slow."""
    slow = SLOW.get(group, set()) if slow is None else slow
    return [pytest.param(name, id=name, marks=[pytest.mark.slow] if name in slow else []) for name in registered(group)]


def config(group: str, name: str, tmp: Path, *overrides: str):
    """The run config that selects plugin `name` of `group` (the paper example's), with its fixture's overrides."""
    extra = FIXTURES.get(group, {}).get(name, lambda _: [])(tmp)
    return cfg_for("+experiment=paper_example", f"{group}={name}", *extra, *overrides)


def target(group: str, name: str) -> type:
    """The class plugin `name` of `group` names in its `_target_` (its YAML's, or its settings schema's)."""
    return get_object(str(config(group, name, Path(tempfile.gettempdir()))[group]["_target_"]))


def build(group: str, name: str, tmp: Path, *overrides: str) -> Any:
    """Plugin `name` of `group` built from its YAML (and these overrides of the group's keys, `key=value`)."""
    cfg = config(group, name, tmp, *(f"{group}.{o}" for o in overrides))
    return instantiate_stage(cfg[group], group)
