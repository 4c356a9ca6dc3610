"""The tracker in a forked process: every call made there in order, the run waits only at finish, a
tracker's warnings come back, a dead child is one warning, and a run that never finishes is closed KILLED."""

import json
import logging
import os
import signal
import time
from pathlib import Path

from nnltl.tracker_worker import TrackerWorker
from nnltl.tracking import Tracker

log = logging.getLogger("nnltl.tracking")


class FileTracker(Tracker):
    """Writes each call (with the pid that made it) as a JSON line to `path`."""

    name = "file"

    def __init__(self, path: Path, slow_start: float = 0.0, die_on: str | None = None) -> None:
        self.path, self.slow_start, self.die_on = path, slow_start, die_on

    def _write(self, *call) -> None:
        if call[0] == self.die_on:
            os._exit(9)
        with self.path.open("a") as f:
            f.write(json.dumps([os.getpid(), *call], default=str) + "\n")

    def start(self, run_name, tags):
        time.sleep(self.slow_start)  # as an import and a store that take seconds
        self._write("start", run_name, dict(tags))

    def log_params(self, params):
        self._write("log_params", dict(params))

    def log_metrics(self, metrics):
        self._write("log_metrics", dict(metrics))
        log.warning("MLflow tracking off: cannot log metrics at nowhere: OSError: full")

    def log_artifact(self, path, folder=None):
        self._write("log_artifact", str(path), folder)

    def finish(self, status):
        self._write("finish", status)


def calls(path: Path) -> list[list]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_every_call_is_made_in_the_child_in_order_and_only_finish_waits(tmp_path, caplog):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record, slow_start=1.0))
    tick = time.perf_counter()
    worker.start("case1", {"experiment": "case1"})
    worker.log_params({"seed": 0})
    worker.log_metrics({"verdict": 1.0})
    worker.log_artifact(tmp_path / "result.json", "plots")
    assert time.perf_counter() - tick < 0.8  # the slow start happens beside the caller
    with caplog.at_level(logging.WARNING, logger="nnltl.tracking"):
        worker.finish("FINISHED")
    made = calls(record)
    assert [c[1] for c in made] == ["start", "log_params", "log_metrics", "log_artifact", "finish"]
    assert {c[0] for c in made} != {os.getpid()} and len({c[0] for c in made}) == 1  # all in one other process
    assert made[0][2:] == ["case1", {"experiment": "case1"}] and made[-1][2] == "FINISHED"
    assert made[3][2:] == [str(tmp_path / "result.json"), "plots"]
    warnings = [r.getMessage() for r in caplog.records if r.name == "nnltl.tracking"]
    assert warnings == ["MLflow tracking off: cannot log metrics at nowhere: OSError: full"]  # logged here, once


def test_a_child_that_dies_is_one_warning_and_the_caller_goes_on(tmp_path, caplog):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record, die_on="log_params"))
    worker.start("r", {})
    worker.log_params({"seed": 0})
    time.sleep(0.5)
    worker.log_metrics({"verdict": 1.0})  # to a dead child: no error
    with caplog.at_level(logging.WARNING, logger="nnltl.tracking"):
        worker.finish("FINISHED")
    assert [c[1] for c in calls(record)] == ["start"]
    (warning,) = [r.getMessage() for r in caplog.records if r.name == "nnltl.tracking"]
    assert "the tracker process died (exit code 9)" in warning


def test_a_run_whose_process_never_finishes_is_closed_killed_and_ctrl_c_is_left_to_the_run(tmp_path):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record))
    worker.start("r", {})
    worker.log_params({"seed": 0})
    deadline = time.time() + 20
    while time.time() < deadline and len(calls(record)) < 2:
        time.sleep(0.05)
    os.kill(worker.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group: the child ignores it
    time.sleep(0.3)
    assert os.waitpid(worker.pid, os.WNOHANG) == (0, 0)  # still running
    worker._conn.close()  # the run's process gone without finish: the pipe closes
    assert os.waitstatus_to_exitcode(os.waitpid(worker.pid, 0)[1]) == 0
    assert [c[1:] for c in calls(record)][-1] == ["finish", "KILLED"]


def test_after_an_interrupt_the_run_does_not_wait_and_the_child_still_closes_the_run_killed(tmp_path):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record, slow_start=2.0))  # a store still opening when Ctrl-C comes
    worker.start("r", {})
    worker.log_params({"seed": 0})
    pid = worker.pid
    tick = time.perf_counter()
    worker.finish("KILLED")
    assert time.perf_counter() - tick < 0.5 and calls(record) == []  # the run's process is free at once
    assert os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) == 0
    assert [c[1:] for c in calls(record)] == [["start", "r", {}], ["log_params", {"seed": 0}], ["finish", "KILLED"]]
