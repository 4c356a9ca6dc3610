"""docs/own_problem.md's worked example, run from a folder outside the project: its files are the doc's own blocks."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from nnltl.config.paths import PROJECT_ROOT
from nnltl.config.stages import resolve_path

DOC = PROJECT_ROOT / "docs" / "own_problem.md"
FAST = ["tracking=none", "plots.enabled=false", "validation.samples=200", "counterexample.samples=100"]


def doc_files() -> dict[str, str]:
    """Every `path`: block of the doc, as {relative path: text}."""
    blocks = re.findall(r"^`([\w./-]+\.(?:yaml|py))`:\n\n```(?:yaml|python)\n(.*?)^```", DOC.read_text(), re.S | re.M)
    return dict(blocks)


def run(cwd: Path, *args: str) -> tuple[subprocess.CompletedProcess, dict]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [sys.executable, "-m", "nnltl", *args, *FAST, "hydra.run.dir=run"],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
    )
    result = cwd / "run" / "result.json"
    return proc, json.loads(result.read_text()) if result.exists() else {}


def make_project(tmp_path: Path) -> Path:
    """my_project/ with the doc's files and the two example networks in my_conf/nets/."""
    files = doc_files()
    assert {"my_conf/experiment/reach_avoid.yaml", "my_conf/system/planar_point.yaml", "my_systems.py"} <= set(files)
    project = tmp_path / "my_project"
    for name, text in files.items():
        (project / name).parent.mkdir(parents=True, exist_ok=True)
        (project / name).write_text(text)
    (project / "my_conf" / "nets").mkdir()
    for src, dst in (("xi1", "to_l1"), ("xi2", "to_l2")):
        shutil.copy(
            PROJECT_ROOT / "experiments" / "paper_example" / f"{src}.onnx", project / "my_conf" / "nets" / f"{dst}.onnx"
        )
    return project


def test_the_doc_example_runs_with_its_networks_found_in_the_config_folder(tmp_path):
    project = make_project(tmp_path)  # the working directory has no nets/: they are read from my_conf/nets/
    proc, result = run(project, "--config-dir", "my_conf", "+experiment=reach_avoid")
    assert proc.returncode == 0, proc.stderr
    assert result["name"] == "reach_avoid" and result["verdict"] == "verified"


@pytest.mark.slow
def test_the_working_directory_comes_first_and_holds_the_users_code(tmp_path):
    project = make_project(tmp_path)
    (project / "local").mkdir()
    shutil.copy(project / "my_conf" / "nets" / "to_l2.onnx", project / "local" / "mine.onnx")
    (project / "my_conf" / "local").mkdir()
    (project / "my_conf" / "local" / "mine.onnx").write_bytes(
        b"not onnx"
    )  # would fail if read before the working directory
    proc, result = run(
        project,
        "--config-dir",
        str(project / "my_conf"),
        "+experiment=reach_avoid",
        "system=planar_point_code",
        "controllers.xi2=local/mine.onnx",
    )
    assert proc.returncode == 0, proc.stderr
    assert result["verdict"] == "verified"


def test_a_missing_network_is_one_line_naming_the_last_place_tried(tmp_path):
    (tmp_path / "my_conf" / "experiment").mkdir(parents=True)
    (tmp_path / "my_conf" / "experiment" / "x.yaml").write_text("# @package _global_\nname: x\n")
    proc, _ = run(tmp_path, "--config-dir", "my_conf", "+experiment=x", "controllers.xi1=nets/none.onnx")
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [f"error: controller xi1: file not found: {PROJECT_ROOT / 'nets' / 'none.onnx'}"]


def test_outside_hydra_relative_paths_are_the_working_directory_then_the_project(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "here.onnx").write_bytes(b"")
    assert resolve_path("here.onnx") == Path("here.onnx")
    assert (
        resolve_path("experiments/paper_example/xi1.onnx")
        == PROJECT_ROOT / "experiments" / "paper_example" / "xi1.onnx"
    )


def test_preload_imports_the_stages_and_what_they_declare_once():
    import sys

    from nnltl.config.stages import preload_stages
    from nnltl.run.results import STAGE_GROUPS
    from tests.helpers import cfg_for

    cfg = cfg_for("+experiment=paper_example", "tracking=mlflow")
    preload_stages(cfg, STAGE_GROUPS)
    assert (
        "mlflow" in sys.modules and "nnltl_plugins.reach.lp" in sys.modules
    )  # the tracker's preload(), the backend's module
    assert preload_stages(cfg, STAGE_GROUPS) < 0.5  # imported once: a sweep's later jobs pay (almost) nothing


def test_a_constructor_that_fails_outside_nnltl_says_what_failed_in_one_line():
    """A value a constructor cannot convert (a class that is not nnltl's: no settings dataclass checks it) is a
    ConfigError naming the target and the cause."""
    from omegaconf import OmegaConf

    from nnltl.config.stages import instantiate_stage
    from nnltl.errors import ConfigError

    node = OmegaConf.create({"_target_": "fractions.Fraction", "numerator": "abc"})
    with pytest.raises(ConfigError) as info:
        instantiate_stage(node, "reach")
    message = str(info.value)
    assert "\n" not in message and "Fraction" in message and "ValueError: Invalid literal for Fraction" in message


def test_a_users_config_of_one_of_nnltls_names_is_reported_with_the_file_that_is_read(tmp_path):
    project = make_project(tmp_path)
    proc, _ = run(project, "--config-dir", "my_conf", "+experiment=reach_avoid")
    assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr  # names of its own: nothing to report
    (project / "my_conf" / "system" / "integrator2d.yaml").write_text(
        (project / "my_conf" / "system" / "planar_point.yaml").read_text()
    )
    proc, result = run(project, "--config-dir", "my_conf", "+experiment=reach_avoid")
    assert proc.returncode == 0 and result["verdict"] == "verified", proc.stderr
    mine, own = (
        project / "my_conf" / "system" / "integrator2d.yaml",
        PROJECT_ROOT / "conf" / "system" / "integrator2d.yaml",
    )
    assert [line for line in proc.stderr.splitlines() if line.startswith("warning")] == [
        f"warning: config system/integrator2d: yours {mine} is not read, nnltl's own {own} of the same name is "
        "(the first config folder that has it wins); give yours another name"
    ]


@pytest.mark.slow
def test_a_run_from_the_users_folder_tracks_into_that_folders_outputs(tmp_path):
    """The run dir, the MLflow store and the tracking service of a run started in the user's folder are that
    folder's, not the checkout's (whose outputs/ keeps only its own runs)."""
    import sqlite3
    import tempfile

    from mlflow import MlflowClient

    from nnltl.track.service import services, stop

    def runs_in_checkout() -> int:
        db = PROJECT_ROOT / "outputs" / "mlflow.db"
        if not db.exists():
            return 0
        with sqlite3.connect(db) as con:
            return con.execute(
                "SELECT COUNT(*) FROM runs JOIN experiments USING (experiment_id) "
                "WHERE experiments.name = 'reach_avoid'"
            ).fetchone()[0]

    project = make_project(tmp_path)
    before = runs_in_checkout()
    service_dir = Path(tempfile.mkdtemp(prefix="nnltl-test-"))  # a socket's path has at most 107 bytes
    try:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "nnltl",
                "--config-dir",
                "my_conf",
                "+experiment=reach_avoid",
                "plots.enabled=false",
                "validation.samples=200",
                f"tracking.service_dir={service_dir}",
            ],
            cwd=project,
            capture_output=True,
            text=True,
            env=env,
        )
        assert proc.returncode == 0, proc.stderr
        assert [s["cwd"] for s in services() if s["folder"] == str(service_dir)] == [str(project)]
    finally:
        for service in services():
            if service["folder"] == str(service_dir):
                stop(service)
        shutil.rmtree(service_dir)
    assert len(list((project / "outputs" / "runs" / "reach_avoid").glob("*/result.json"))) == 1
    client = MlflowClient(tracking_uri=f"sqlite:///{project / 'outputs' / 'mlflow.db'}")
    (found,) = client.search_runs([client.get_experiment_by_name("reach_avoid").experiment_id])
    assert found.info.status == "FINISHED" and found.data.params["spec.formula"] == "F l2 & (!l2 U l1)"
    assert found.info.artifact_uri.startswith((project / "outputs" / "mlartifacts").as_uri())
    assert runs_in_checkout() == before
