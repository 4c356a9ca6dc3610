"""The MLflow tracker: what a run logs, read back from a temporary SQLite store; failures stay one line."""

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from nnltl.config.paths import PROJECT_ROOT
from nnltl.run.app import execute
from tests.helpers import paper_example_cfg


def test_a_run_logs_params_metrics_tags_and_artifacts(tmp_path):
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    cfg = paper_example_cfg("tracking=mlflow", f"tracking.uri={uri}", "plots.max_edges=1", "plots.trajectories=2")
    code, summary = execute(cfg, run_dir)
    assert code == 0 and summary["verdict"] == "verified"

    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name("paper_example")
    assert experiment.artifact_location == (tmp_path / "mlartifacts").as_uri()
    (run,) = client.search_runs([experiment.experiment_id])
    assert run.info.status == "FINISHED"
    params, metrics, tags = run.data.params, run.data.metrics, run.data.tags
    assert params["spec.formula"] == "F l2 & (!l2 U l1)" and params["horizon_cap"] == "20"
    assert json.loads(params["spec.initial_set.center"]) == [0.0, 0.0]
    assert metrics["verdict"] == 1.0 and metrics["reach_calls"] == 2
    assert metrics["dfa_states"] == len(summary["dfa"]["states"]) and metrics["dfa_edges"] == len(
        summary["dfa"]["edges"]
    )
    assert metrics["seconds_total"] == summary["timings"]["total"] and "seconds_search" in metrics
    assert tags["experiment"] == "paper_example" and tags["backend.reach"] == cfg.reach._target_
    assert tags["verdict"] == "verified" and metrics["verdict"] == 1.0  # a tag the runs table can filter on
    assert tags["backend.dfa"].endswith("MonaDFABuilder") and tags["backend.search"].endswith("ReachDFS")
    head = subprocess.run(
        ["git", "-C", str(PROJECT_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    assert tags["git_commit"] == head and "mlflow.parentRunId" not in tags
    artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"result.json", "dfa.json", "plots"} <= artifacts
    plots = {a.path for a in client.list_artifacts(run.info.run_id, "plots")}
    assert plots == {f"plots/{Path(p).name}" for p in summary["plots"]} and "plots/dfa.png" in plots
    logged = json.loads(Path(client.download_artifacts(run.info.run_id, "result.json", str(tmp_path))).read_text())
    assert logged["verdict"] == "verified"


def test_a_run_with_a_parent_id_is_nested_and_a_failure_is_logged_failed(tmp_path):
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = MlflowClient(uri)
    experiment = client.create_experiment(
        "parent", artifact_location=(tmp_path / "mlartifacts").as_uri()
    )  # not ./mlruns
    parent = client.create_run(experiment, run_name="p").info.run_id
    cfg = paper_example_cfg(
        "tracking=mlflow",
        f"tracking.uri={uri}",
        f"tracking.parent_run_id={parent}",
        "tracking.experiment=parent",
        "plots.enabled=false",
        "spec.formula='F l9'",
    )
    code, _summary = execute(cfg, tmp_path)
    assert code == 2
    (child,) = [
        r
        for r in client.search_runs([client.get_experiment_by_name("parent").experiment_id])
        if r.info.run_id != parent
    ]
    assert child.data.tags["mlflow.parentRunId"] == parent
    assert child.info.status == "FAILED" and child.data.metrics["verdict"] == 0.0


def test_an_unreachable_tracking_server_is_one_warning_and_the_run_goes_on(tmp_path, caplog):
    cfg = paper_example_cfg(
        "tracking=mlflow", "tracking.uri=http://127.0.0.1:9", "tracking.http_timeout=2", "plots.enabled=false"
    )
    environment = dict(os.environ)
    with caplog.at_level(logging.WARNING, logger="nnltl.track.tracker"):
        code, summary = execute(cfg, tmp_path)
    assert dict(os.environ) == environment  # the HTTP settings were scoped to the tracker's calls
    assert code == 0 and summary["verdict"] == "verified"
    assert json.loads((tmp_path / "result.json").read_text())["verdict"] == "verified"
    warnings = [r.getMessage() for r in caplog.records if r.name == "nnltl.track.tracker"]
    assert len(warnings) == 1 and "MLflow tracking off" in warnings[0] and "127.0.0.1:9" in warnings[0]
    assert "\n" not in warnings[0]


def libraries_after_a_command_line_run(*args: str) -> list[str]:
    """Run `python -m nnltl +experiment=paper_example ARGS` in a fresh interpreter; which of mlflow and
    matplotlib its process imported (the Hydra callbacks are imported, as in every run)."""
    script = (
        "import json, runpy, sys\n"
        f"sys.argv = ['nnltl', '+experiment=paper_example', *{list(args)!r}]\n"
        "runpy.run_module('nnltl', run_name='__main__')\n"
        "assert 'nnltl_plugins.tracking.sweep_callback' in sys.modules\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & {'mlflow', 'matplotlib'})))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env={**os.environ, "HYDRA_FULL_ERROR": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_run_without_tracking_never_imports_mlflow(tmp_path):
    assert (
        libraries_after_a_command_line_run(
            "tracking=none", "plots.enabled=false", "validation.samples=100", f"hydra.run.dir={tmp_path}"
        )
        == []
    )
    assert json.loads((tmp_path / "result.json").read_text())["verdict"] == "verified"


def test_the_http_settings_hold_during_a_tracking_call_and_are_put_back_after(monkeypatch):
    from nnltl_plugins.tracking.mlflow_tracker import MLflowTracker

    monkeypatch.setenv("MLFLOW_HTTP_REQUEST_TIMEOUT", "120")
    monkeypatch.delenv("MLFLOW_HTTP_REQUEST_MAX_RETRIES", raising=False)
    tracker = MLflowTracker(uri="http://127.0.0.1:9", http_timeout=3, http_retries=1)
    tracker._client = object()  # as after a successful start
    seen = []
    tracker._call(
        "look",
        lambda client: seen.append(
            (os.environ["MLFLOW_HTTP_REQUEST_TIMEOUT"], os.environ["MLFLOW_HTTP_REQUEST_MAX_RETRIES"])
        ),
    )
    assert seen == [("3", "1")]
    assert os.environ["MLFLOW_HTTP_REQUEST_TIMEOUT"] == "120" and "MLFLOW_HTTP_REQUEST_MAX_RETRIES" not in os.environ


def test_a_single_run_tracks_in_a_worker_and_never_imports_mlflow_or_matplotlib_itself(tmp_path):
    """The default command line: the tracker's process opens the run and logs it all (params, metrics,
    artifacts, FINISHED); the figures are drawn in theirs; neither library is imported by the run's process."""
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    assert (
        libraries_after_a_command_line_run(
            f"tracking.uri={uri}", "plots.trajectories=3", "validation.samples=200", f"hydra.run.dir={tmp_path / 'run'}"
        )
        == []
    )
    summary = json.loads((tmp_path / "run" / "result.json").read_text())
    client = MlflowClient(uri)
    (run,) = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    assert run.info.status == "FINISHED" and run.data.tags["verdict"] == "verified"
    assert (
        run.data.params["spec.formula"] == "F l2 & (!l2 U l1)"
        and run.data.metrics["seconds_total"] == summary["timings"]["total"]
    )
    # what the runs table shows without a choice of columns: the name, with the verdict and the formula first
    assert run.info.run_name == "\u2713 · F l2 & (!l2 U l1) · auto · lp · paper_example"
    assert run.data.params["verdict"] == "verified" and run.data.params["why"] == "verified"
    assert run.data.tags["mlflow.note.content"].startswith("**\u2713** (verified)\n\n```\nverdict: VERIFIED")
    tags = client.get_experiment_by_name("paper_example").tags
    assert tags["mlflow.experimentKind"] == "custom_model_development"
    assert "params.`verdict`" in json.loads(tags["mlflow.sharedViewState.nnltl"])["selectedColumns"]
    assert {a.path for a in client.list_artifacts(run.info.run_id)} == {"result.json", "dfa.json", "plots"}
    assert {a.path for a in client.list_artifacts(run.info.run_id, "plots")} == set(summary["plots"])


@pytest.fixture
def service_folder():
    """A tracking.service_dir with a short path (a Unix socket's path has at most 107 bytes); its services are
    stopped (`python -m nnltl.track.service stop`) and it is removed at the end."""
    from nnltl.track.service import services, stop

    folder = Path(tempfile.mkdtemp(prefix="nnltl-test-"))
    yield folder
    for service in services():
        if service["folder"] == str(folder):
            stop(service)
    shutil.rmtree(folder)


def test_later_command_line_runs_track_through_the_service_the_first_one_started(tmp_path, service_folder):
    """Two runs with one service folder: one service (one start in its log) logs both runs in full;
    with service_idle_s=0 a run forks its own tracker and starts none."""
    from mlflow import MlflowClient

    uri, service = f"sqlite:///{tmp_path}/mlflow.db", service_folder
    for k in range(2):  # the service's idle time (the suite's, tests/conftest.py) is never reached between them
        assert (
            libraries_after_a_command_line_run(
                f"tracking.uri={uri}",
                f"tracking.service_dir={service}",
                "plots.enabled=false",
                "validation.samples=200",
                f"hydra.run.dir={tmp_path / f'run{k}'}",
            )
            == []
        )
    (log,) = service.glob("tracker-*.log")
    assert log.read_text().count("listening at") == 1
    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    assert [r.info.status for r in runs] == ["FINISHED"] * 2 and all("seconds_total" in r.data.metrics for r in runs)
    assert {a.path for r in runs for a in client.list_artifacts(r.info.run_id)} == {"result.json", "dfa.json"}
    alone = tmp_path / "alone"
    libraries_after_a_command_line_run(
        f"tracking.uri={uri}",
        f"tracking.service_dir={alone}",
        "tracking.service_idle_s=0",
        "plots.enabled=false",
        "validation.samples=200",
        f"hydra.run.dir={tmp_path / 'run2'}",
    )
    assert not alone.exists() and len(client.search_runs([runs[0].info.experiment_id])) == 3


@pytest.mark.slow
def test_a_run_whose_tracking_service_is_killed_mid_run_still_closes_its_mlflow_run_with_its_verdict(
    tmp_path, service_folder
):
    """SIGKILL of the service while a run it serves is working (the run held by SIGSTOP meanwhile): the run exits 0
    with its verdict in result.json, and its MLflow run, which the service opened, is completed and closed FINISHED
    by the run itself."""
    from mlflow import MlflowClient

    from nnltl.track.service import services
    from tests.track.test_worker import alive, wait_for

    uri, folder = f"sqlite:///{tmp_path}/mlflow.db", service_folder
    common = [f"tracking.uri={uri}", f"tracking.service_dir={folder}", "plots.enabled=false", "cache.enabled=false"]
    client = MlflowClient(uri)  # the store made here first: its migrations must not race the service's
    experiment = client.create_experiment("paper_example", artifact_location=(tmp_path / "mlartifacts").as_uri())
    run_dir = tmp_path / "run"  # the planar example with 3 million validation samples: seconds of work after its start
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            *common,
            "validation.samples=3000000",
            f"hydra.run.dir={run_dir}",
        ],
        cwd=PROJECT_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert wait_for(
            lambda: (
                len(client.search_runs([experiment], "attributes.status = 'RUNNING'")) == 1 or proc.poll() is not None
            )
        )  # the service opened the run
        proc.send_signal(signal.SIGSTOP)  # held mid-run while its service is killed
        assert not (run_dir / "result.json").exists()
        (service,) = [s for s in services() if s["folder"] == str(folder)]
        os.kill(service["pid"], signal.SIGKILL)
        assert wait_for(lambda: not alive(service["pid"]))
        proc.send_signal(signal.SIGCONT)
        out, err = proc.communicate()
    finally:
        if proc.poll() is None:  # a failed check above: the run must not stay stopped
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert json.loads((run_dir / "result.json").read_text())["verdict"] == "verified"
    (run,) = client.search_runs([experiment])  # the one the service opened, no new one
    assert (
        run.info.status == "FINISHED" and run.data.tags["verdict"] == "verified" and "seconds_total" in run.data.metrics
    )
    (log,) = run_dir.glob("*.log")
    assert "the tracking service ended before this run did" in log.read_text(), (out, err)
    assert {a.path for a in client.list_artifacts(run.info.run_id)} == {"result.json", "dfa.json"}


def test_a_service_idle_time_below_zero_is_a_one_line_error(tmp_path):
    cfg = paper_example_cfg(
        "tracking=mlflow",
        f"tracking.uri=sqlite:///{tmp_path}/mlflow.db",
        "tracking.service_idle_s=-1",
        "plots.enabled=false",
    )
    code, summary = execute(cfg, tmp_path)
    assert code == 2 and summary["error"] == "tracking.service_idle_s must be a number of seconds >= 0, got -1.0"


@pytest.mark.parametrize("override", ["tracking.service_idle_s=soon", "tracking.worker=sometimes"])
def test_a_tracking_setting_of_the_wrong_type_is_refused_by_the_schema(tmp_path, override):
    from hydra.errors import ConfigCompositionException

    from nnltl.errors import config_error_line

    with pytest.raises(ConfigCompositionException) as info:
        paper_example_cfg(
            "tracking=mlflow", f"tracking.uri=sqlite:///{tmp_path}/mlflow.db", override, "plots.enabled=false"
        )
    assert config_error_line(info.value).startswith(f"cannot apply the override {override!r}: Value ")


def test_the_git_tags_are_read_at_every_start(monkeypatch):
    """A process that outlives a commit (the tracking service) tags each run with the commit of its start."""
    from nnltl_plugins.tracking import mlflow_tracker

    commits = iter(["a" * 40, "", "b" * 40, " M x.py"])

    def fake_git(args, **kwargs):
        return subprocess.CompletedProcess(args, 0, stdout=next(commits))

    monkeypatch.setattr(mlflow_tracker.subprocess, "run", fake_git)
    assert mlflow_tracker._git_tags()["git_commit"] == "a" * 40
    assert mlflow_tracker._git_tags() == {
        "git_commit": "b" * 40,
        "git_dirty": "true",
        "mlflow.source.git.commit": "b" * 40,
    }


@pytest.mark.slow
def test_a_sweep_tracks_through_the_tracking_service_and_never_imports_mlflow(tmp_path):
    """A sweep on Hydra's basic launcher (its jobs in one process): the parent run and the jobs' runs are opened
    and logged by the tracking service, and the service draws the verdict map, so the sweep's process never
    imports mlflow (3-5 s of CPU) nor matplotlib; the records are those of in-process tracking: jobs nested under
    the parent, params, metrics, artifacts, FINISHED."""
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    assert (
        libraries_after_a_command_line_run(
            "horizon_cap=2,20",
            f"tracking.uri={uri}",
            "plots.enabled=false",
            "validation.samples=100",
            "counterexample.samples=0",
            f"hydra.sweep.dir={tmp_path / 'sweep'}",
            "-m",
        )
        == []
    )
    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    (parent,) = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert len(runs) == 3 and all(r.info.status == "FINISHED" for r in runs)
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} == {
        "summary.md",
        "summary.csv",
        "verdict_map.png",
    }
    assert parent.data.metrics["jobs"] == 2.0
    for child in children:
        assert child.data.tags["verdict"] in ("verified", "not_verified") and "verdict" in child.data.metrics
        assert {a.path for a in client.list_artifacts(child.info.run_id)} == {"result.json", "dfa.json"}
    assert sorted(r.data.params["horizon_cap"] for r in children) == ["2", "20"]
