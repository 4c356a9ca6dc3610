"""A real `mlflow server` on 127.0.0.1, started by the test, receives a run with its metrics and artifacts."""

import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

from nnltl.run.app import execute
from tests.helpers import paper_example_cfg
from tests.track.test_worker import wait_for


def healthy(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=30) as response:
            return response.status == 200
    except OSError:  # not listening yet (or a request cut short: asked again)
        return False


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mlflow_server(tmp_path: Path):
    port = free_port()
    log = (tmp_path / "server.log").open("w")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mlflow",
            "server",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
            "--backend-store-uri",
            f"sqlite:///{tmp_path}/server.db",
            "--artifacts-destination",
            str(tmp_path / "artifacts"),
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=tmp_path,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        # up when its health endpoint answers: minutes on a loaded machine (about 100 s at load 11), so the bound is
        # only against a hang; a server that exits is a failure at once
        if not wait_for(lambda: healthy(url) or proc.poll() is not None, 1800) or proc.poll() is not None:
            pytest.fail(f"mlflow server did not come up: {(tmp_path / 'server.log').read_text()[-2000:]}")
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.mark.slow
def test_a_tracking_server_receives_the_run(mlflow_server, tmp_path):
    from mlflow import MlflowClient

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    # a request's timeout no loaded machine reaches (the default, 10 s, is for a server that may be down)
    code, summary = execute(
        paper_example_cfg(
            "tracking=mlflow",
            f"tracking.uri={mlflow_server}",
            "tracking.http_timeout=600",
            "plots.max_edges=1",
            "plots.trajectories=2",
        ),
        run_dir,
    )
    assert code == 0 and summary["verdict"] == "verified"
    client = MlflowClient(mlflow_server)
    (run,) = client.search_runs([client.get_experiment_by_name("paper_example").experiment_id])
    assert run.info.status == "FINISHED" and run.data.metrics["verdict"] == 1.0
    assert run.data.params["spec.formula"] == "F l2 & (!l2 U l1)"
    assert {a.path for a in client.list_artifacts(run.info.run_id)} >= {"result.json", "dfa.json", "plots"}
    assert (tmp_path / "artifacts").exists()  # the artifacts went through the server to its store
