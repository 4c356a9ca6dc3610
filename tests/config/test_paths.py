"""conf/paths/: every output location follows paths.output_dir, by default outputs/ of the folder a run starts in."""

from pathlib import Path

from nnltl.config.paths import PROJECT_ROOT
from tests.helpers import cfg_for


def test_a_run_from_the_checkout_writes_into_the_checkouts_outputs_as_before(monkeypatch):
    monkeypatch.chdir(PROJECT_ROOT)
    cfg = cfg_for("+experiment=case1", "+sweep=case1_grid")
    outputs = PROJECT_ROOT / "outputs"
    assert cfg.tracking.uri == f"sqlite:///{outputs / 'mlflow.db'}"
    assert cfg.cache.dir == str(outputs / "reach_cache")
    assert cfg.paths.runs_dir == str(outputs / "runs") and cfg.paths.sweeps_dir == str(outputs / "sweeps")


def test_everything_follows_paths_output_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert Path(cfg_for("+experiment=paper_example").paths.output_dir) == tmp_path / "outputs"
    cfg = cfg_for("+experiment=case1", "+sweep=case1_grid", f"paths.output_dir={tmp_path / 'elsewhere'}")
    assert cfg.tracking.uri == f"sqlite:///{tmp_path / 'elsewhere' / 'mlflow.db'}"
    assert cfg.cache.dir == str(tmp_path / "elsewhere" / "reach_cache")
