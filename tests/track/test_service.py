"""The tracking service: later runs reuse it (one process, calls in order), it ends when idle, a run that
vanishes is closed KILLED, an interrupted run does not wait, a stale socket is replaced, its key
separates runs that must not share one, a run whose service is killed finishes its tracked run itself, and
its command line lists and stops services. A service that must serve several runs has an idle time no test
can reach; waits end on their condition (bounded only against a hang)."""

import functools
import importlib
import logging
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from nnltl.config.paths import PROJECT_ROOT
from nnltl.figures.worker import FigureWorker
from nnltl.track.service import figure_service, main, private_dir, service_key, services, stop
from nnltl.track.tracker import NoOpTracker, Tracker
from nnltl.track.worker import TrackerWorker
from tests.track.test_worker import FileTracker, alive, calls, wait_for

IDLE_S = 86400.0  # never reached in a test: a service ends when a test stops it
SHORT_IDLE_S = 0.5  # for the one test of the idle ending: a single run, then the service is to end


@pytest.fixture
def short_dir():
    """A service folder with a short path (tmp_path's can pass the 107 bytes a Unix socket's path may have);
    its services are stopped at the end."""
    folder = Path(tempfile.mkdtemp(prefix="nnltl-t-"))
    yield folder / "service"
    for service in services():
        if service["folder"] == str(folder / "service"):
            stop(service)
    shutil.rmtree(folder, ignore_errors=True)


def sockets(folder: Path) -> list[Path]:
    return sorted(folder.glob("tracker-*.sock"))


def log_of(folder: Path) -> str:
    (log,) = folder.glob("tracker-*.log")
    return log.read_text()


def session(record: Path, folder: Path, idle_s: float = IDLE_S) -> TrackerWorker:
    worker = TrackerWorker(FileTracker(record), idle_s, folder)
    worker.start("r", {"experiment": "e"})
    worker.log_params({"seed": 0})
    worker.finish("FINISHED")
    return worker


def test_later_runs_reuse_the_service(tmp_path, short_dir):
    folder = short_dir
    first, second = tmp_path / "first.jsonl", tmp_path / "second.jsonl"
    assert session(first, folder).served and session(second, folder).served
    pids = {c[0] for c in calls(first) + calls(second)}
    assert len(pids) == 1 and os.getpid() not in pids  # one service, not this process, served both
    assert [c[1] for c in calls(second)] == ["start", "log_params", "finish"]
    assert len(sockets(folder)) == 1 and stat.S_IMODE(folder.stat().st_mode) == 0o700


def test_a_service_ends_when_idle_says_why_in_its_log_and_the_next_run_starts_a_new_one(tmp_path, short_dir):
    folder = short_dir
    first = tmp_path / "first.jsonl"
    assert session(first, folder, SHORT_IDLE_S).served
    (address,) = sockets(folder)
    (pid,) = {c[0] for c in calls(first)}
    assert wait_for(lambda: not address.exists() and not alive(pid))  # idle: it removes its socket and ends
    assert f"tracking service {pid} stopped: idle timeout (0.5 s without a run)" in log_of(folder)
    second = tmp_path / "second.jsonl"
    session(second, folder)
    assert {c[0] for c in calls(second)} != {pid}  # a new service


def test_a_run_that_vanishes_is_closed_killed_and_an_interrupted_run_does_not_wait(tmp_path, short_dir):
    folder = short_dir
    record, gate = tmp_path / "calls.jsonl", tmp_path / "gate"
    worker = TrackerWorker(FileTracker(record, gate), IDLE_S, folder)
    worker.start("r", {})
    worker.finish("KILLED")  # returns though the service is still in the tracker's start
    assert calls(record) == []
    gate.touch()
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
    assert wait_for(lambda: not alive(first_pid))  # the retired one ended
    assert (
        f"tracking service {first_pid} stopped: retired (its store file was deleted or replaced) and its last run ended"
    ) in log_of(short_dir)


class EnvTracker(NoOpTracker):
    service_env = ("MLFLOW_",)


def test_the_key_separates_environments_folders_and_tracker_classes(tmp_path, monkeypatch):
    base = service_key(EnvTracker())
    monkeypatch.setenv("UNRELATED_VARIABLE", "1")
    assert service_key(EnvTracker()) == base
    monkeypatch.setenv("MLFLOW_TRACKING_TOKEN", "other")
    assert service_key(EnvTracker()) != base
    monkeypatch.delenv("MLFLOW_TRACKING_TOKEN")
    assert service_key(NoOpTracker()) != base
    monkeypatch.chdir(tmp_path)
    assert service_key(EnvTracker()) != base


def test_a_socket_path_too_long_for_unix_is_said_and_the_run_tracks_in_a_fork(tmp_path, caplog):
    folder = tmp_path / ("x" * 100)
    record = tmp_path / "calls.jsonl"
    with caplog.at_level(logging.INFO, logger="nnltl.track.tracker"):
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
    worker = TrackerWorker(FileTracker(record), IDLE_S, short_dir)
    worker.start("r", {})
    worker.log_params({"seed": 0})
    assert wait_for(lambda: len(calls(record)) == 2)
    (pid,) = {c[0] for c in calls(record)}
    (address,) = sockets(short_dir)
    os.kill(pid, signal.SIGTERM)  # e.g. the machine shutting down
    assert wait_for(lambda: [c[1:] for c in calls(record)][-1] == ["finish", "KILLED"])
    assert wait_for(lambda: not address.exists() and not alive(pid))
    assert f"tracking service {pid} stopped: signal SIGTERM (1 open run(s) closed KILLED)" in log_of(short_dir)


def test_a_run_whose_service_is_killed_finishes_its_tracked_run_itself(tmp_path, short_dir, caplog):
    """SIGKILL: the service cannot close anything. The run, at finish, makes its calls again in a fork of its
    own, which resumes the run the service opened (not a new one) and closes it with the run's status."""
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record), IDLE_S, short_dir)
    worker.start("r", {})
    worker.log_params({"seed": 0})
    assert wait_for(lambda: len(calls(record)) == 2)
    (pid,) = {c[0] for c in calls(record)}
    os.kill(pid, signal.SIGKILL)
    assert wait_for(lambda: not alive(pid))
    worker.log_metrics({"verdict": 1.0})
    with caplog.at_level(logging.WARNING, logger="nnltl.track.tracker"):
        worker.finish("FINISHED")
    served, alone = calls(record)[:2], calls(record)[2:]
    assert [c[1] for c in served] == ["start", "log_params"]
    assert [c[1:] for c in alone] == [
        ["resume", f"run-{pid}"],
        ["log_params", {"seed": 0}],
        ["log_metrics", {"verdict": 1.0}],
        ["finish", "FINISHED"],
    ]
    assert {c[0] for c in alone} not in ({pid}, {os.getpid()})  # in a fork of the run's own
    assert "the tracking service ended before this run did" in caplog.text
    assert not any(s["pid"] == pid for s in services())  # its registry entry, left behind, is removed


def test_a_served_run_says_its_id_before_finish_and_a_killed_service_is_made_up_for_in_this_process(
    tmp_path, short_dir, caplog
):
    """A sweep's parent run (fork=False): its id, which the sweep hands to its jobs, is the one the service's
    tracker opened; if the service is killed, the run's calls are made again in the sweep's own process."""
    record = tmp_path / "calls.jsonl"
    worker = TrackerWorker(FileTracker(record), IDLE_S, short_dir, fork=False)
    worker.start("sweep", {})
    run_id = worker.run_id  # waits for the service's answer to start
    worker.log_params({"sweep": "p"})
    assert wait_for(lambda: len(calls(record)) == 2)
    (pid,) = {c[0] for c in calls(record)}
    assert run_id == f"run-{pid}" and pid != os.getpid()
    os.kill(pid, signal.SIGKILL)
    assert wait_for(lambda: not alive(pid))
    with caplog.at_level(logging.WARNING, logger="nnltl.track.tracker"):
        worker.finish("FINISHED")
    alone = calls(record)[2:]
    assert [c[1:] for c in alone] == [["resume", f"run-{pid}"], ["log_params", {"sweep": "p"}], ["finish", "FINISHED"]]
    assert {c[0] for c in alone} == {os.getpid()} and worker.pid is None


def test_a_first_service_in_a_folder_of_its_own_leaves_the_default_folder_private(tmp_path, monkeypatch):
    """Its registry entry goes under the default service folder: that folder must be made 0700 too, else every
    later run with the default folder is refused by private_dir and forks a tracker of its own (a sweep: tracks
    in its own process, importing mlflow)."""
    xdg = Path(tempfile.mkdtemp(prefix="nnltl-x-"))
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(xdg))  # the service started below inherits it
    try:
        worker = session(tmp_path / "calls.jsonl", xdg / "own")
        assert worker.served
        assert stat.S_IMODE((xdg / "nnltl").stat().st_mode) == 0o700
        assert private_dir(xdg / "nnltl") == xdg / "nnltl"  # a run with the default folder may use it
    finally:
        for service in services():  # this test's own registry: its one service
            stop(service)
        shutil.rmtree(xdg, ignore_errors=True)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "nnltl.track.service", *args], capture_output=True, text=True, cwd=PROJECT_ROOT
    )


def test_the_command_line_explains_itself_and_bad_usage_is_one_line_exit_2():
    helped = cli("--help")
    assert helped.returncode == 0 and "{status,stop,serve}" in helped.stdout and "Traceback" not in helped.stderr
    assert "KEY|PID" in cli("stop", "--help").stdout
    for bad in ((), ("frobnicate",), ("stop", "--everything"), ("stop", "99999999")):
        done = cli(*bad)
        assert done.returncode == 2 and done.stdout == "", bad
        (line,) = done.stderr.splitlines()
        assert line.startswith("error: "), bad


def test_status_lists_the_services_and_stop_ends_one_by_pid_or_key_saying_why_in_its_log(tmp_path, short_dir, capsys):
    first, second = short_dir, short_dir.with_name("other")
    session(tmp_path / "a.jsonl", first)
    session(tmp_path / "b.jsonl", second, 3600)

    def listed() -> dict:
        return {s["folder"]: s for s in services()}

    # idle once each has closed its session (a moment after the run got its last answer)
    assert wait_for(lambda: [listed()[str(f)]["state"] for f in (first, second)] == ["idle", "idle"])
    a, b = listed()[str(first)], listed()[str(second)]
    assert a["checkout"] == str(PROJECT_ROOT) and a["idle_s"] == IDLE_S
    assert a["key"] == b["key"] == service_key(FileTracker(tmp_path / "x")) and a["pid"] != b["pid"]
    assert cli("status").returncode == 0
    assert main(["status"]) == 0
    header, *rows = capsys.readouterr().out.splitlines()
    assert header.split() == ["PID", "KEY", "STATE", "IDLE", "RUNS", "FOLDER", "CHECKOUT"]
    assert [str(a["pid"]), a["key"], "idle"] in [row.split()[:3] for row in rows]
    ambiguous = cli("stop", a["key"][:8])  # two services have that key
    assert ambiguous.returncode == 2 and "more than one tracking service" in ambiguous.stderr
    assert main(["stop", str(a["pid"])]) == 0
    assert capsys.readouterr().out == f"stopped tracking service {a['pid']} (key {a['key']}, folder {first})\n"
    assert wait_for(lambda: not alive(a["pid"])) and not sockets(first)  # its files closed: it is exiting
    assert f"tracking service {a['pid']} stopped: the stop command" in log_of(first)
    assert main(["stop", b["key"][:8]]) == 0 and wait_for(lambda: not alive(b["pid"]))  # now one of a kind
    assert f"tracking service {b['pid']} stopped: the stop command" in log_of(second)
    shutil.rmtree(second)


def figure_drawing(out: Path, result) -> list[str]:
    """A figure session's drawing (pickled by reference into the service): the result and the drawing pid."""
    (out / "figure.txt").write_text(f"{result} {os.getpid()}")
    return ["figure.txt"]


def figures(out: Path, tracker: Tracker, result: str) -> tuple[FigureWorker, int]:
    """A run's figures as nnltl.app draws them (the session opened before the search, its outcome sent after
    it): the worker and the pid that drew them."""
    worker = FigureWorker(functools.partial(figure_drawing, out), fork=True)
    worker.prepare(functools.partial(importlib.import_module, "json"), figure_service(tracker))
    worker.start(result)
    assert worker.finish()[0] == ["figure.txt"]
    text, pid = (out / "figure.txt").read_text().rsplit(" ", 1)
    assert text == result
    return worker, int(pid)


def test_the_service_draws_the_figures_of_later_runs_and_without_one_a_run_draws_its_own(tmp_path, short_dir):
    tracker = FileTracker(tmp_path / "unused.jsonl")
    assert figure_service(tracker) is None  # a tracker without a service: its runs fork their figure process
    tracker.service_idle_s, tracker.service_dir = IDLE_S, str(short_dir)
    worker, pid = figures(tmp_path, tracker, "before-any-service")
    assert not worker.served and pid != os.getpid() and not sockets(short_dir)  # a figure session starts no service
    record = tmp_path / "calls.jsonl"
    session(record, short_dir)  # a tracked run starts the service (the same key: the same tracker class)
    (service_pid,) = {c[0] for c in calls(record)}
    worker, pid = figures(tmp_path, tracker, "served")
    assert worker.served and pid == service_pid  # drawn in the service, with no process forked for it
    worker, pid = figures(tmp_path, tracker, "served-again")
    assert worker.served and pid == service_pid
    (entry,) = [s for s in services() if s["folder"] == str(short_dir)]
    assert entry["state"] in ("idle", "serving") and stop(entry)
    worker, pid = figures(tmp_path, tracker, "after-the-stop")
    assert not worker.served and pid not in (service_pid, os.getpid())  # stopped: the run draws its own again
