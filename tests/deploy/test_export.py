"""Export reads a run's result.json: an event-triggered run's, verified or not, and a time-triggered one's."""

import json

import pytest
from omegaconf import OmegaConf

from nnltl.deploy.export import export
from nnltl.errors import ConfigError
from nnltl.run.app import execute
from tests.helpers import EVENT_RUNS, event_run, paper_example_cfg


def with_config(run_dir, *overrides):
    """The run directory as Hydra leaves it: its config in .hydra/config.yaml."""
    (run_dir / ".hydra").mkdir(parents=True)
    OmegaConf.save(paper_example_cfg(*overrides), run_dir / ".hydra" / "config.yaml")
    return run_dir


def test_a_verified_event_run_exports_its_mode_map(tmp_path):
    run = with_config(tmp_path / "run", "composition=event", *EVENT_RUNS["verified"])
    event_run(run, "verified")
    doc = json.loads(export(run, tmp_path / "bundle").read_text())
    assert doc["mode"] == {"1": "xi1", "2": "xi2"}


def test_an_event_run_not_verified_or_a_time_run_has_nothing_to_export(tmp_path):
    run = with_config(tmp_path / "event", "composition=event", *EVENT_RUNS["not_verified"])
    event_run(run, "not_verified")
    with pytest.raises(ConfigError, match="holds no event-triggered strategy \\(verdict 'not_verified'\\)"):
        export(run, tmp_path / "bundle")
    run = with_config(tmp_path / "time")
    assert execute(paper_example_cfg("tracking=none", "plots.enabled=false"), run)[1]["composition"] == "time"
    with pytest.raises(ConfigError, match="holds no event-triggered strategy \\(verdict 'verified'\\)"):
        export(run, tmp_path / "bundle")


def test_a_result_that_is_no_json_object_or_regions_that_are_no_mapping_are_one_line_errors(tmp_path):
    odd = tmp_path / "odd"
    odd.mkdir()
    (odd / "result.json").write_text("[]")
    with pytest.raises(ConfigError, match=r"result\.json cannot be read: it is not a JSON object"):
        export(odd, tmp_path / "bundle")
    run = with_config(tmp_path / "run", "composition=event", *EVENT_RUNS["verified"])
    event_run(run, "verified")
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    cfg.spec.regions = [1, 2]
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    with pytest.raises(ConfigError, match=r"config\.yaml: spec\.regions is not a mapping"):
        export(run, tmp_path / "bundle2")
