"""Ctrl-C and SIGTERM: the run stops soon, exits 130, keeps its attempts in result.json, and its MLflow run is KILLED."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nnltl.paths import PROJECT_ROOT


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_as_interrupted_with_what_was_done(tmp_path, sig):
    run_dir, db = tmp_path / "run", tmp_path / "mlflow.db"
    # the planar example with a validation of 3 million samples: the signal arrives after the first attempts,
    # during the search or the (long) validation, on a fast machine as on a slow one
    cmd = [sys.executable, "-m", "nnltl", "+experiment=paper_example", "validation.samples=3000000", "plots.enabled=false",
           "cache.enabled=false", f"tracking.uri=sqlite:///{db}", f"hydra.run.dir={run_dir}"]
    # SIGINT's default restored in the child: a suite started in the background (`cmd &` in a script) has SIGINT
    # ignored, the child would inherit that, and Python then installs no KeyboardInterrupt handler
    proc = subprocess.Popen(cmd, cwd=PROJECT_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and "edge " not in _log(run_dir):  # wait until the search has made attempts
        time.sleep(0.5)
    proc.send_signal(sig)
    sent = time.time()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert time.time() - sent < 8  # stops within a few seconds (1.6-3.0 s measured at load 3; the machine is shared)
    assert "Traceback" not in err and "error: interrupted" in err
    result = json.loads((run_dir / "result.json").read_text())
    assert result["verdict"] == "error" and result["reason"] == "interrupted" and result["attempts"]

    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{db}")
    # the tracker's process closes the run on its own after the run's process has exited (nnltl.tracker_worker)
    deadline, runs = time.time() + 60, []
    while time.time() < deadline and [r.info.status for r in runs] != ["KILLED"]:
        time.sleep(0.5)
        experiment = client.get_experiment_by_name("paper_example")
        runs = client.search_runs([experiment.experiment_id]) if experiment is not None else []
    assert [r.info.status for r in runs] == ["KILLED"]


def _log(run_dir: Path) -> str:
    logs = list(run_dir.glob("*.log"))
    return logs[0].read_text() if logs else ""
