"""The tracking service: later runs reuse it (one process, calls in order), it ends when idle, a run that
vanishes is closed KILLED, an interrupted run does not wait, a stale socket is replaced, and its key
separates runs that must not share one."""

import logging
import os
import shutil
import signal
import socket
import stat
import tempfile
import time
from pathlib import Path

import pytest

from nnltl.tracker_service import private_dir, service_key
from nnltl.tracker_worker import TrackerWorker
from nnltl.tracking import Tracker
from tests.test_tracker_worker import FileTracker, calls

IDLE_S = 2.0


@pytest.fixture
def short_dir():
    """A service folder with a short path (tmp_path's can pass the 107 bytes a Unix socket's path may have)."""
    folder = Path(tempfile.mkdtemp(prefix="nnltl-t-"))
    yield folder / "service"
    shutil.rmtree(folder, ignore_errors=True)


def sockets(folder: Path) -> list[Path]:
    return sorted(folder.glob("tracker-*.sock"))


def wait_for(predicate, seconds: float = 20.0) -> bool:
    deadline = time.time() + seconds
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def session(record: Path, folder: Path, status: str = "FINISHED") -> TrackerWorker:
    worker = TrackerWorker(FileTracker(record), IDLE_S, folder)
    worker.start("r", {"experiment": "e"})
    worker.log_params({"seed": 0})
    worker.finish(status)
    return worker


def test_later_runs_reuse_the_service_which_ends_when_idle(tmp_path, short_dir):
    folder = short_dir
    first, second = tmp_path / "first.jsonl", tmp_path / "second.jsonl"
    assert session(first, folder).served and session(second, folder).served
    pids = {c[0] for c in calls(first) + calls(second)}
    assert len(pids) == 1 and os.getpid() not in pids  # one service, not this process, served both
    assert [c[1] for c in calls(second)] == ["start", "log_params", "finish"]
    (address,) = sockets(folder)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert wait_for(lambda: not address.exists(), IDLE_S + 10)  # idle: it removes its socket and ends
    (pid,) = pids
    assert wait_for(lambda: not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2])
    third = tmp_path / "third.jsonl"
    session(third, folder)
    assert {c[0] for c in calls(third)} != pids  # a new service


def test_a_run_that_vanishes_is_closed_killed_and_an_interrupted_run_does_not_wait(tmp_path, short_dir):
    folder = short_dir
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record, slow_start=1.5), IDLE_S, folder)
    worker.start("r", {})
    tick = time.perf_counter()
    worker.finish("KILLED")
    assert time.perf_counter() - tick < 0.5  # the service is still in the slow start
    assert wait_for(lambda: [c[1:] for c in calls(record)][-1:] == [["finish", "KILLED"]])
    gone = tmp_path / "gone.jsonl"
    worker = TrackerWorker(FileTracker(gone), IDLE_S, folder)
    worker.start("r", {})
    worker._conn.close()  # the run's process ended without finish
    assert wait_for(lambda: [c[1:] for c in calls(gone)] == [["start", "r", {}], ["finish", "KILLED"]])


def test_a_stale_socket_is_replaced(tmp_path, short_dir):
    folder = private_dir(short_dir)
    key = service_key(FileTracker(tmp_path / "x"))
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(folder / f"tracker-{key}.sock"))
    stale.close()  # the file stays, nobody listens: a service that died
    record = tmp_path / "calls.jsonl"
    assert session(record, folder).served
    assert [c[1] for c in calls(record)] == ["start", "log_params", "finish"]


class StoreTracker(FileTracker):
    """A FileTracker whose store is the file `store`, created by its first run (as an SQLite store is)."""

    def __init__(self, path: Path, store: Path) -> None:
        super().__init__(path)
        self.store = store

    def store_identity(self):
        return str(self.store), self.store.stat().st_ino if self.store.exists() else None

    def start(self, run_name, tags):
        self.store.touch()
        super().start(run_name, tags)


def test_a_store_file_deleted_under_the_service_retires_it_and_the_runs_still_track(tmp_path, short_dir):
    store = tmp_path / "store.db"

    def run(name: str) -> tuple[TrackerWorker, int]:
        worker = TrackerWorker(StoreTracker(tmp_path / f"{name}.jsonl", store), IDLE_S, short_dir)
        worker.start(name, {})
        worker.finish("FINISHED")
        made = calls(tmp_path / f"{name}.jsonl")
        assert [c[1] for c in made] == ["start", "finish"]
        return worker, made[0][0]

    first, first_pid = run("first")
    same, same_pid = run("same")
    assert first.served and same.served and same_pid == first_pid
    store.unlink()  # e.g. rm -rf outputs/: the service's connections are on the deleted file
    alone, alone_pid = run("alone")
    assert not alone.served  # refused by the service, tracked by a fork of its own
    anew, anew_pid = run("anew")
    assert anew.served and anew_pid not in (first_pid, alone_pid)  # a new service opened the new file
    assert wait_for(lambda: not Path(f"/proc/{first_pid}").exists()
                    or "Z" in Path(f"/proc/{first_pid}/stat").read_text().split()[2])  # the retired one ended


class EnvTracker(Tracker):
    service_env = ("MLFLOW_",)


def test_the_key_separates_environments_folders_and_tracker_classes(tmp_path, monkeypatch):
    base = service_key(EnvTracker())
    monkeypatch.setenv("UNRELATED_VARIABLE", "1")
    assert service_key(EnvTracker()) == base
    monkeypatch.setenv("MLFLOW_TRACKING_TOKEN", "other")
    assert service_key(EnvTracker()) != base
    monkeypatch.delenv("MLFLOW_TRACKING_TOKEN")
    assert service_key(Tracker()) != base
    monkeypatch.chdir(tmp_path)
    assert service_key(EnvTracker()) != base


def test_a_socket_path_too_long_for_unix_is_said_and_the_run_tracks_in_a_fork(tmp_path, caplog):
    folder = tmp_path / ("x" * 100)
    record = tmp_path / "calls.jsonl"
    with caplog.at_level(logging.INFO, logger="nnltl.tracking"):
        worker = session(record, folder)
    assert not worker.served and [c[1] for c in calls(record)] == ["start", "log_params", "finish"]
    assert "longer than a Unix socket allows (107 bytes): choose a shorter tracking.service_dir" in caplog.text


def test_a_folder_open_to_others_is_refused_and_the_run_tracks_in_a_fork(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir(mode=0o777)
    folder.chmod(0o777)
    with pytest.raises(PermissionError, match="mode 0700"):
        private_dir(folder)
    record = tmp_path / "calls.jsonl"
    worker = session(record, folder)
    assert not worker.served and [c[1] for c in calls(record)] == ["start", "log_params", "finish"]


def test_a_service_stopped_by_sigterm_closes_its_open_runs_killed_and_removes_its_socket(tmp_path, short_dir):
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record), 60.0, short_dir)
    worker.start("r", {})
    worker.log_params({"seed": 0})
    assert wait_for(lambda: len(calls(record)) == 2)
    (pid,) = {c[0] for c in calls(record)}
    (address,) = sockets(short_dir)
    os.kill(pid, signal.SIGTERM)  # e.g. the machine shutting down, or `pkill -f nnltl.tracker_service`
    assert wait_for(lambda: [c[1:] for c in calls(record)][-1] == ["finish", "KILLED"])
    assert wait_for(lambda: not address.exists())
