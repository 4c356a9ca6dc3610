"""docs/extending.md's worked examples, written outside the project: a reach backend (sound, usable by the engine) and a
composition (run by the engine, its verdicts validated)."""

import re
import sys
from itertools import islice

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import open_dict

from nnltl.config.paths import PROJECT_ROOT
from nnltl.run.app import CONF_DIR, execute
from tests.helpers import random_controller, random_system

sys.path.insert(0, str(PROJECT_ROOT / "docs" / "examples"))
from first_edge_search import FirstEdgeSearch
from input_box_reach import InputBoxReach, InputBoxSettings
from one_controller import OneController

RECIPE = (PROJECT_ROOT / "docs" / "extending.md").read_text()


def recipe_yaml() -> str:
    """The YAML docs/extending.md gives for conf/reach/input_box.yaml."""
    return re.search(r"`conf/reach/input_box.yaml` in your config folder:\n\n```yaml\n(.*?)```", RECIPE, re.S).group(1)


def recipe_cfg(tmp_path, *overrides: str):
    (tmp_path / "reach").mkdir(parents=True, exist_ok=True)
    (tmp_path / "reach" / "input_box.yaml").write_text(recipe_yaml())
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "tracking=none",
                "plots.enabled=false",
                "counterexample.samples=100",
                "horizon_cap=10",
                "reach=input_box",
                "composition=time",  # the recipe's checks read time-composition attempts
                f"hydra.searchpath=[file://{tmp_path}]",
                *overrides,
            ],
        )


def test_the_example_backend_contains_every_simulated_state(rng):
    from nnltl.sets import Box

    system, controller = random_system(rng, 3, 2), random_controller(rng, 3, 2, scale=3.0)
    x0 = Box([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5])
    traj = system.simulate(controller, x0.sample(2000, rng), 8)
    for k, R in enumerate(islice(InputBoxReach().reach(system, controller, x0), 8), start=1):
        assert R.contains_points(traj[k]).all()


def test_the_example_declares_its_settings_once():
    assert InputBoxReach().settings() == {"round_off": 1e-9}
    assert InputBoxReach(round_off=1e-6).config == InputBoxSettings(round_off=1e-6)
    with pytest.raises(Exception, match=r"^reach.round_off must be a number >= 0, got -1.0$"):
        InputBoxReach(round_off=-1)


def test_the_engine_runs_with_the_example_backend_and_its_schema(tmp_path):
    cfg = recipe_cfg(tmp_path / "conf")
    assert cfg.reach == {"round_off": 1e-9, "_target_": "input_box_reach.InputBoxReach"}
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] in ("verified", "not_verified") and summary["attempts"]
    assert all(np.isfinite(a["reach_seconds"]) for a in summary["attempts"])
    with pytest.raises(
        ConfigCompositionException, match=re.escape("reach.round_off=abc")
    ):  # the schema checks the type
        recipe_cfg(tmp_path / "conf", "reach.round_off=abc")


def test_the_engine_runs_with_the_example_backend_without_a_schema(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "tracking=none",
                "plots.enabled=false",
                "counterexample.samples=100",
                "horizon_cap=10",
                "composition=time",  # its checks read time-composition attempts
            ],
        )
    with open_dict(cfg):
        cfg.reach = {"_target_": "input_box_reach.InputBoxReach", "round_off": 1e-9}
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] in ("verified", "not_verified") and summary["attempts"]
    assert all(np.isfinite(a["reach_seconds"]) for a in summary["attempts"])


def one_controller_run(tmp_path, *overrides: str) -> tuple[int, dict]:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "tracking=none",
                "plots.enabled=false",
                "validation.samples=2000",
                *overrides,
            ],
        )
    with open_dict(cfg):
        cfg.composition = {"_target_": "one_controller.OneController", "controller": "xi1"}
    return execute(cfg, tmp_path)


def test_the_example_composition_verifies_a_task_its_controller_can_do(tmp_path):
    code, summary = one_controller_run(tmp_path, 'spec.formula="F l1"')
    assert code == 0 and summary["verdict"] == "verified" and summary["composition"] == OneController.kind
    assert [s["controller"] for s in summary["strategy"]] == ["xi1"] and summary["search"]["controller"] == "xi1"
    v = summary["validation"]
    assert v["samples"] == 2000 and v["rejected_words"] == v["outside_reach_sets"] == v["left_workspace"] == 0


def test_the_example_composition_fails_where_one_controller_is_not_enough(tmp_path):
    code, summary = one_controller_run(tmp_path)  # F l2 & (!l2 U l1): xi1 reaches l1, then cannot reach l2
    assert code == 0 and summary["verdict"] == "not_verified" and summary["strategy"] == []
    assert {a["controller"] for a in summary["attempts"]} == {"xi1"}
    assert any(a["outcome"] == "verified" for a in summary["attempts"])  # the first edge, into l1
    assert any(a["outcome"] != "verified" for a in summary["attempts"])


def first_edge_run(tmp_path, max_depth: int = 10) -> tuple[int, dict]:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "composition=time",  # a search is the time composition's stage
                "tracking=none",
                "plots.enabled=false",
                "validation.samples=2000",
            ],
        )
    with open_dict(cfg):
        cfg.search = {"_target_": "first_edge_search.FirstEdgeSearch", "max_depth": max_depth}
    return execute(cfg, tmp_path)


def test_the_example_search_verifies_the_paper_example_and_validation_agrees(tmp_path):
    code, summary = first_edge_run(tmp_path)
    assert code == 0 and summary["verdict"] == "verified" and summary["search"]["max_depth"] == 10
    assert summary["composition"] == "time" and len(summary["strategy"]) >= 2
    v = summary["validation"]
    assert v["samples"] == 2000 and v["rejected_words"] == v["outside_reach_sets"] == v["left_workspace"] == 0


def test_the_example_search_declares_its_settings_and_reports_its_cap(tmp_path):
    code, summary = first_edge_run(tmp_path, max_depth=1)  # the paper task needs two edges
    assert code == 0 and summary["verdict"] == "not_verified" and summary["search"]["caps_hit"] == ["max_depth"]
    assert FirstEdgeSearch().settings() == {"max_depth": 10}
    with pytest.raises(Exception, match=r"^search.max_depth must be a positive integer, got 0$"):
        FirstEdgeSearch(max_depth=0)
