"""The tracker in a forked process: every call made there in order, the run waits only at finish, a
tracker's warnings come back, a dead child is one warning, and a run that never finishes is closed KILLED.
No wall-clock thresholds: a tracker that must be slow waits for a gate file the test creates, and waits end
on their condition (bounded only against a hang)."""

import json
import logging
import os
import signal
import time
from pathlib import Path

from nnltl.track.tracker import Tracker
from nnltl.track.worker import TrackerWorker

log = logging.getLogger("nnltl.track.tracker")
WAIT_S = 600.0  # a bound against a hang, not a deadline: the conditions waited for hold within seconds


def wait_for(predicate, seconds: float = WAIT_S) -> bool:
    """True once predicate() is; False only if it is not after `seconds`."""
    deadline = time.monotonic() + seconds
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def alive(pid: int) -> bool:
    """True while the process `pid` runs (a zombie, ended but not waited for, is not)."""
    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().rpartition(")")[2].split()[0] != "Z"
    except FileNotFoundError:
        return False


class FileTracker(Tracker):
    """Writes each call (with the pid that made it) as a JSON line to `path`."""

    name = "file"

    def __init__(self, path: Path, gate: Path | None = None, die_on: str | None = None) -> None:
        self.path, self.gate, self.die_on = path, gate, die_on

    def _write(self, *call) -> None:
        if call[0] == self.die_on:
            os._exit(9)
        with self.path.open("a") as f:
            f.write(json.dumps([os.getpid(), *call], default=str) + "\n")

    def start(self, run_name, tags):
        if self.gate is not None:  # as an import and a store that take seconds: until the test opens the gate
            wait_for(self.gate.exists)
        self.run_id = f"run-{os.getpid()}"
        self._write("start", run_name, dict(tags))

    def resume(self, run_id):
        self.run_id = run_id
        self._write("resume", run_id)

    def log_params(self, params):
        self._write("log_params", dict(params))

    def log_metrics(self, metrics):
        self._write("log_metrics", dict(metrics))
        log.warning("MLflow tracking off: cannot log metrics at nowhere: OSError: full")

    def set_tags(self, tags):
        self._write("set_tags", dict(tags))

    def log_artifact(self, path, folder=None):
        self._write("log_artifact", str(path), folder)

    def log_dict(self, data, name):
        pass  # not written: the tests follow the other calls

    def finish(self, status):
        self._write("finish", status)


def calls(path: Path) -> list[list]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_every_call_is_made_in_the_child_in_order_and_only_finish_waits(tmp_path, caplog):
    record, gate = tmp_path / "calls.jsonl", tmp_path / "gate"
    worker = TrackerWorker(FileTracker(record, gate))
    worker.start("case1", {"experiment": "case1"})
    worker.log_params({"seed": 0})
    worker.log_metrics({"verdict": 1.0})
    worker.log_artifact(tmp_path / "result.json", "plots")
    assert calls(record) == []  # the calls returned while the tracker is still starting, beside the caller
    gate.touch()
    with caplog.at_level(logging.WARNING, logger="nnltl.track.tracker"):
        worker.finish("FINISHED")
    made = calls(record)
    assert [c[1] for c in made] == ["start", "log_params", "log_metrics", "log_artifact", "finish"]
    assert {c[0] for c in made} != {os.getpid()} and len({c[0] for c in made}) == 1  # all in one other process
    assert made[0][2:] == ["case1", {"experiment": "case1"}] and made[-1][2] == "FINISHED"
    assert made[3][2:] == [str(tmp_path / "result.json"), "plots"]
    warnings = [r.getMessage() for r in caplog.records if r.name == "nnltl.track.tracker"]
    assert warnings == ["MLflow tracking off: cannot log metrics at nowhere: OSError: full"]  # logged here, once


def test_a_child_that_dies_is_one_warning_and_the_caller_goes_on(tmp_path, caplog):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record, die_on="log_params"))
    worker.start("r", {})
    worker.log_params({"seed": 0})
    time.sleep(0.5)
    worker.log_metrics({"verdict": 1.0})  # to a dead child: no error
    with caplog.at_level(logging.WARNING, logger="nnltl.track.tracker"):
        worker.finish("FINISHED")
    assert [c[1] for c in calls(record)] == ["start"]
    (warning,) = [r.getMessage() for r in caplog.records if r.name == "nnltl.track.tracker"]
    assert "the tracker process died (exit code 9)" in warning


def test_a_run_whose_process_never_finishes_is_closed_killed_and_ctrl_c_is_left_to_the_run(tmp_path):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record))
    worker.start("r", {})
    worker.log_params({"seed": 0})
    assert wait_for(lambda: len(calls(record)) == 2)
    os.kill(worker.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group: the child ignores it
    worker.set_tags({"after": "ctrl-c"})  # made only by a child that lived through the signal
    assert wait_for(lambda: len(calls(record)) == 3 or not alive(worker.pid))
    assert alive(worker.pid) and calls(record)[-1][1:] == ["set_tags", {"after": "ctrl-c"}]
    worker._conn.close()  # the run's process gone without finish: the pipe closes
    assert os.waitstatus_to_exitcode(os.waitpid(worker.pid, 0)[1]) == 0
    assert [c[1:] for c in calls(record)][-1] == ["finish", "KILLED"]


def test_after_an_interrupt_the_run_does_not_wait_and_the_child_still_closes_the_run_killed(tmp_path):
    record, gate = tmp_path / "calls.jsonl", tmp_path / "gate"
    worker = TrackerWorker(FileTracker(record, gate))  # a store still opening when Ctrl-C comes
    worker.start("r", {})
    worker.log_params({"seed": 0})
    pid = worker.pid
    worker.finish("KILLED")  # returns though the child is still starting: the run's process is free at once
    assert calls(record) == []
    gate.touch()
    assert os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) == 0
    assert [c[1:] for c in calls(record)] == [["start", "r", {}], ["log_params", {"seed": 0}], ["finish", "KILLED"]]


def test_without_fork_and_without_a_service_every_call_is_made_in_this_process(tmp_path, caplog):
    """fork=False (a sweep's jobs and parent run, which share one process): no child is forked; the calls,
    the opened run's id and the tracker's warnings are this process's."""
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record), fork=False)
    worker.start("r", {"experiment": "e"})
    assert worker.run_id == f"run-{os.getpid()}" and worker.pid is None
    worker.log_params({"seed": 0})
    with caplog.at_level(logging.WARNING, logger="nnltl.track.tracker"):
        worker.log_metrics({"verdict": 1.0})
        worker.finish("FINISHED")
    made = calls(record)
    assert [c[1] for c in made] == ["start", "log_params", "log_metrics", "finish"]
    assert {c[0] for c in made} == {os.getpid()}
    assert [r.getMessage() for r in caplog.records if r.name == "nnltl.track.tracker"] == [
        "MLflow tracking off: cannot log metrics at nowhere: OSError: full"
    ]
