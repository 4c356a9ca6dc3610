"""Multirun sweeps: one parent run with nested child runs, and the summary table + verdict map."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.config.paths import PROJECT_ROOT
from nnltl.run.app import CONF_DIR

# 4 jobs of the paper example: two X0 centres x two horizon caps (only centre 0 with cap 20 verifies).
SWEEP = [
    "+experiment=paper_example",
    "spec.initial_set.center=[0,0],[0.4,0.2]",
    "horizon_cap=2,20",
    "plots.enabled=false",
    "validation.samples=200",
    "counterexample.samples=0",
]


def multirun(sweep_dir: Path, *overrides: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [sys.executable, "-m", "nnltl", "-m", *SWEEP, *overrides, f"hydra.sweep.dir={sweep_dir}"],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env={**os.environ, "HYDRA_FULL_ERROR": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    assert "Callback SweepCallback" not in proc.stderr, proc.stderr  # Hydra turns callback errors into warnings
    return proc


def job_results(sweep_dir: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sweep_dir.glob("*/result.json")}


def check_summary(sweep_dir: Path) -> None:
    results = job_results(sweep_dir)
    assert sorted(results) == ["0", "1", "2", "3"]
    with (sweep_dir / "summary.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [row["job"] for row in table] == ["0", "1", "2", "3"]
    for row in table:
        result = results[row["job"]]
        assert row["verdict"] == result["verdict"]
        assert float(row["total_s"]) == pytest.approx(result["timings"]["total"], abs=1e-3)
    assert {(r["spec.initial_set.center"], r["horizon_cap"], r["verdict"]) for r in table} >= {
        ("[0,0]", "20", "verified"),
        ("[0,0]", "2", "not_verified"),
    }
    md = (sweep_dir / "summary.md").read_text()
    assert md.count("\n| ") == 5 and "4 jobs" in md
    assert (sweep_dir / "verdict_map.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_a_joblib_sweep_has_one_parent_run_with_nested_children_and_a_summary(tmp_path):
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"  # a fresh store: the parent run migrates it before parallel jobs start
    multirun(tmp_path / "sweep", f"tracking.uri={uri}", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    check_summary(tmp_path / "sweep")

    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    assert len(parents) == 1 and len(children) == 4
    parent = parents[0]
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parent.info.run_id}
    # named by their verdict, then what the job sets: the names differ in their first words, not all "paper_example ..."
    # horizon_cap=2: time finds a real failure of its edges, which does not rule out every mode map, and the event
    # search is cut by the cap, so auto's verdict is undecided
    leads = {"verified": "\u2713", "not_verified": "\u2717 undecided"}
    names = {c.info.run_name for c in children}
    assert names == {
        f"{leads[c.data.params['verdict']]} · center={c.data.params['spec.initial_set.center'].replace(' ', '')} · "
        f"horizon_cap={c.data.params['horizon_cap']} · F l2 & (!l2 U l1) · auto · lp · paper_example"
        for c in children
    }
    assert {n.split(" · ", 1)[1].split(" · F")[0] for n in names} == {
        f"center={c} · horizon_cap={h}" for c in ("[0,0]", "[0.4,0.2]") for h in (2, 20)
    }
    verified = sum(c.data.params["verdict"] == "verified" for c in children)
    assert (
        parent.info.run_name
        == f"sweep: {verified}/4 verified · center=[0,0],[0.4,0.2] · horizon_cap=2,20 · paper_example"
    )
    assert all(r.info.status == "FINISHED" for r in runs)
    by_cap = {
        (c.data.params["spec.initial_set.center"], c.data.params["horizon_cap"]): c.data.metrics["verdict"]
        for c in children
    }
    results = job_results(tmp_path / "sweep")
    assert sorted(by_cap.values()) == sorted(1.0 if r["verdict"] == "verified" else 0.0 for r in results.values())
    assert by_cap[("[0, 0]", "20")] == 1.0 and by_cap[("[0, 0]", "2")] == 0.0
    for child in children:
        assert (
            child.data.params["spec.formula"] == "F l2 & (!l2 U l1)"
            and child.data.tags["experiment"] == "paper_example"
        )
        # a verified job computed reach sets; a failed one may have been refuted by simulation alone (counterexample.first)
        assert (
            child.data.metrics["reach_calls"] >= child.data.metrics["verdict"]
            and child.data.metrics["seconds_total"] > 0
        )
    assert parent.data.metrics["jobs"] == 4
    assert parent.data.metrics["jobs_verified"] == sum(r["verdict"] == "verified" for r in results.values())
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} == {
        "summary.md",
        "summary.csv",
        "verdict_map.png",
    }


@pytest.mark.slow  # > 10 s: the full suite (make test) runs it
def test_without_tracking_a_sweep_still_writes_its_summary(tmp_path):
    proc = multirun(tmp_path / "sweep", "tracking=none")
    check_summary(tmp_path / "sweep")
    assert "MLflow" not in proc.stderr + proc.stdout
    # it says what it does before Hydra launches the jobs (opening the parent run can take a while)
    out = proc.stdout + proc.stderr
    assert (
        out.index("sweep: into ") < out.index("sweep: composing and launching the jobs") < out.index("Launching 4 jobs")
    )


@pytest.mark.parametrize("name", ["case1_grid", "case1_formulas"])
def test_ready_sweep_configs_compose_with_case1(name):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["+experiment=case1", f"+sweep={name}", "tracking=none"],
            return_hydra_config=True,
        )
    params = cfg.hydra.sweeper.params
    assert params and cfg.plots.enabled is False
    center = cfg.spec.initial_set.center
    assert len(center) == 6 and list(center[3:]) == [0.0, 0.0, 0.0]


@pytest.mark.slow
def test_failing_jobs_are_failed_runs_and_the_sweep_goes_on(tmp_path):
    """4 jobs: a good one, bad input (unknown atom), a crashing backend, and both; all in the summary."""
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "-m",
            "+experiment=paper_example",
            "plots.enabled=false",
            "validation.samples=200",
            "counterexample.samples=0",
            "reach=interval",
            "cache.enabled=false",
            "reach._target_=nnltl_plugins.reach.interval.IntervalReach,tests.helpers.CrashingReach",
            "spec.formula='F l2 & (!l2 U l1)','F l9'",
            f"tracking.uri={uri}",
            f"hydra.sweep.dir={sweep}",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    results = job_results(sweep)
    assert sorted(results) == ["0", "1", "2", "3"]
    verdicts = sorted(r["verdict"] for r in results.values())
    assert verdicts == ["error", "error", "error", "verified"]
    crashed = [r for r in results.values() if "internal error" in r.get("error", "")]
    assert crashed and all("ZeroDivisionError: a bug in a backend" in r["error"] and r["traceback"] for r in crashed)
    assert len(crashed) + sum("l9" in r.get("error", "") for r in results.values()) == 3

    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    assert sorted(r.info.status for r in children) == ["FAILED", "FAILED", "FAILED", "FINISHED"]
    (parent,) = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    assert parent.info.status == "FINISHED" and parent.data.metrics["jobs_error"] == 3
    with (sweep / "summary.csv").open() as f:
        table = list(csv.DictReader(f))
    assert sorted(row["verdict"] for row in table) == verdicts
    assert any("internal error: ZeroDivisionError" in row["error"] for row in table)


@pytest.mark.slow
def test_a_submitit_sweep_runs_its_jobs_with_the_local_executor(tmp_path):
    """The SLURM launcher's local executor: jobs in their own processes, nested under the parent."""
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "-m",
            "+experiment=paper_example",
            "horizon_cap=2,20",
            "plots.enabled=false",
            "validation.samples=200",
            "counterexample.samples=0",
            "hydra/launcher=submitit_local",
            "hydra.launcher.timeout_min=5",
            f"tracking.uri={uri}",
            f"hydra.sweep.dir={sweep}",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert sorted(r["verdict"] for r in job_results(sweep).values()) == ["not_verified", "verified"]
    assert (sweep / "summary.md").exists() and list(sweep.glob(".submitit/*"))  # submitit's job folders
    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    (parent,) = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert len(children) == 2 and all(r.info.status == "FINISHED" for r in runs)


@pytest.mark.slow
def test_an_interrupted_sweep_closes_its_parent_run_as_killed(tmp_path):
    """A sweep process that stops before the end (here Ctrl-C after the parent run opened) leaves no RUNNING parent."""
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    script = f"""
from hydra import compose, initialize_config_dir
from nnltl.config.settings import register_schemas
from nnltl.run.app import CONF_DIR
from nnltl_plugins.tracking.sweep_callback import SweepCallback
register_schemas()
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    cfg = compose(config_name="config", overrides=["+experiment=paper_example", "tracking.uri={uri}",
                                                   "hydra.sweep.dir={tmp_path}/sweep"], return_hydra_config=True)
callback = SweepCallback()
callback.on_multirun_start(cfg)
print("parent", callback.tracker.run_id, flush=True)
raise KeyboardInterrupt
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=PROJECT_ROOT)
    assert proc.returncode != 0 and "KeyboardInterrupt" in proc.stderr
    run_id = proc.stdout.split("parent ")[1].split()[0]
    assert MlflowClient(uri).get_run(run_id).info.status == "KILLED"
