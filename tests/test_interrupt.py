"""Ctrl-C and SIGTERM: the run stops soon, exits 130, keeps its attempts in result.json, and its MLflow run is KILLED."""

import json
import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import pytest

from nnltl.config.paths import PROJECT_ROOT


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_as_interrupted_with_what_was_done(tmp_path, sig):
    run_dir, db = tmp_path / "run", tmp_path / "mlflow.db"
    # the planar example with a validation of 3 million samples: the signal arrives after the first attempts,
    # during the search or the (long) validation, on a fast machine as on a slow one
    cmd = [
        sys.executable,
        "-m",
        "nnltl",
        "+experiment=paper_example",
        "validation.samples=3000000",
        "plots.enabled=false",
        "cache.enabled=false",
        f"tracking.uri=sqlite:///{db}",
        f"hydra.run.dir={run_dir}",
    ]
    # SIGINT's default restored in the child: a suite started in the background (`cmd &` in a script) has SIGINT
    # ignored, the child would inherit that, and Python then installs no KeyboardInterrupt handler
    proc = subprocess.Popen(
        cmd,
        cwd=PROJECT_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # the bounds are against a hang, not deadlines: how soon the run stops is measured, not tested
    # (1.6-3.0 s at load 3, docs/tracking.md)
    deadline = time.monotonic() + 1800
    while time.monotonic() < deadline and "edge " not in _log(run_dir) and proc.poll() is None:
        time.sleep(0.5)  # until the search has made attempts
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=1800)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "error: interrupted" in err
    result = json.loads((run_dir / "result.json").read_text())
    assert result["verdict"] == "error" and result["reason"] == "interrupted" and result["attempts"]

    # The tracker's process closes the run on its own after the run's process has exited (nnltl.track.worker),
    # and may still be creating the store: read it without opening it through mlflow, whose first open of a
    # store runs the schema's migrations, which would race the tracker's own.
    deadline, statuses = time.monotonic() + 1800, []
    while time.monotonic() < deadline and statuses != ["KILLED"]:
        time.sleep(0.5)
        statuses = _run_statuses(db)
    assert statuses == ["KILLED"]


def _run_statuses(db: Path) -> list[str]:
    """The status of every run in an MLflow SQLite store ([] while it is not created yet)."""
    if not db.exists():
        return []
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)) as store:
            return [status for (status,) in store.execute("SELECT status FROM runs")]
    except sqlite3.OperationalError:  # the tables are not there yet
        return []


def _log(run_dir: Path) -> str:
    logs = list(run_dir.glob("*.log"))
    return logs[0].read_text() if logs else ""


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_whole_sweep_with_its_summary_and_its_parent_run_killed(tmp_path, sig):
    sweep, db = tmp_path / "sweep", tmp_path / "mlflow.db"
    cmd = [
        sys.executable,
        "-m",
        "nnltl",
        "-m",
        "+experiment=paper_example",
        "seed=0,1,2",
        "validation.samples=3000000",
        "plots.enabled=false",
        "cache.enabled=false",
        f"tracking.uri=sqlite:///{db}",
        f"hydra.sweep.dir={sweep}",
    ]
    proc = subprocess.Popen(
        cmd,
        cwd=PROJECT_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while time.time() < deadline and "edge " not in _log(sweep / "0"):  # the first job's search has made attempts
        time.sleep(0.5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "error: interrupted"
    assert not (sweep / "1").exists()  # no job after the stopped one
    result = json.loads((sweep / "0" / "result.json").read_text())
    assert result["reason"] == "interrupted" and result["attempts"]
    assert "# Sweep summary: 1 jobs, 1 error" in (sweep / "summary.md").read_text()
    assert sorted(_run_statuses(db)) == ["KILLED", "KILLED"]  # the parent run and the stopped job's
