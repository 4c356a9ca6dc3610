"""A run's tracker in another process, so that importing the tracking library, opening its store,
creating the run and logging params happen beside the run's work; the run waits only for the final flush.

That process is the tracking service (nnltl.track.service) when `service_idle_s` > 0: one process that
serves run after run, so the import and the store are paid once. Otherwise, or when no service can be
reached, `TrackerWorker(tracker)` forks a child at `start`. Either makes every call the run makes on
`tracker`, in order, read from a connection; `finish(status)` sends the last call and waits for the child to end, except
after Ctrl-C or SIGTERM (status KILLED): then the run's process exits at once and the child, which
ignores Ctrl-C and is not the run's to wait for or terminate at exit (a plain fork, not a
multiprocessing child), makes the calls still queued (a store still opening, the run still being
created) and closes the run KILLED on its own. If the run's process ends without finishing (killed
outright), the child sees the pipe close and closes the run as KILLED itself.
The tracker's warnings (its failures, one line each) are sent back and logged by the run's process at
finish; a child that dies is one warning too. Nothing the tracker does can change the run's verdict.
A run whose tracking service ends before the run does (killed, stopped) notices it at finish and makes its
calls again in a forked child: the tracked run the service opened (its id came back after `start`) is
resumed, completed and closed with the run's own status, so it is not left RUNNING, nor closed KILLED.
With `fork=False` (a sweep's jobs and its parent run, which share one process: a forked child per job would
import the tracking library per job) no child is forked: without a service the calls are made in this process.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
from collections.abc import Mapping
from multiprocessing.connection import Connection
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

from nnltl.track.calls import collect_tracker_warnings, serve_calls
from nnltl.track.tracker import Tracker

log = logging.getLogger("nnltl.track.tracker")


class TrackerWorker(Tracker):
    """Forwards every call to `tracker` in another process (see the module docstring): the tracking
    service of nnltl.track.service when `service_idle_s` > 0 and one can be reached, else a forked child
    (`fork`), else this process."""

    def __init__(
        self, tracker: Tracker, service_idle_s: float = 0.0, service_dir: Path | None = None, fork: bool = True
    ) -> None:
        self.tracker = tracker
        self.fork = fork
        self.local = False  # True: no other process; the calls are made here, on `tracker`
        self.name = tracker.name
        self.service_idle_s = service_idle_s
        self.service_dir = service_dir
        self.pid: int | None = None  # the forked child's
        self.served = False  # True: the calls go to the tracking service
        self._code: int | None = None
        self._conn: Connection | None = None
        self._sent: list[tuple[str, tuple[Any, ...]]] = []  # a served run's calls, to make again if the service ends
        self._run_id: str | None = None  # the opened run's id, once read (`run_id`)
        self._early: list[str] | None = None  # warnings that came instead of the run's id (the tracker failed)

    def start(self, run_name: str, tags: Mapping[str, str]) -> None:
        if self.service_idle_s > 0:
            from nnltl.track.service import connect, default_dir

            try:
                self._conn = connect(
                    self.tracker, Path(self.service_dir) if self.service_dir else default_dir(), self.service_idle_s
                )
                self.served = True
            except Exception as exc:  # noqa: BLE001 - no service: a tracker process of this run's own
                log.info(
                    "tracking service not used (%s: %s): tracking in a %s",
                    type(exc).__name__,
                    exc,
                    "forked process" if self.fork else "this process",
                )
        if self._conn is None:
            self._alone()
        self._send("start", run_name, dict(tags))

    @property
    def run_id(self) -> str | None:  # type: ignore[override]
        """The id of the run `start` opened, waiting for the other process to say it (a sweep's parent run: its
        jobs nest under it); None if it opened none."""
        if self.local:
            return self.tracker.run_id
        if self._run_id is None and self._early is None and self._conn is not None:
            try:
                message = self._conn.recv()
            except (EOFError, OSError):  # the other process ended: finish() says so
                return None
            if isinstance(message, list):
                self._early = message
            else:
                self._run_id = message[1]
        return self._run_id

    def _alone(self) -> None:
        """No service: a forked child (`fork`), else the calls in this process."""
        if self.fork:
            self._fork()
        else:
            self.local = True

    def _fork(self) -> None:
        conn, self._conn = multiprocessing.Pipe()
        pid = os.fork()
        if pid == 0:  # the child: serve, then end without the run's exit handlers
            code = 0
            try:
                self._conn.close()  # the fork's copy of the run's end: the pipe must close when the run's process does
                _detach_output()
                signal.signal(
                    signal.SIGINT, signal.SIG_IGN
                )  # Ctrl-C reaches the whole process group: the run answers it
                signal.signal(signal.SIGTERM, _exit_on_sigterm)  # sent to the whole process group (a scheduler's stop)
                collect_tracker_warnings()
                serve_calls(self.tracker, conn)
            except BaseException:  # noqa: BLE001 - nothing may reach the run's code copied into this process
                code = 1
            finally:
                os._exit(code)
        self.pid = pid
        conn.close()

    def log_params(self, params: Mapping[str, Any]) -> None:
        self._send("log_params", dict(params))

    def log_metrics(self, metrics: Mapping[str, float]) -> None:
        self._send("log_metrics", dict(metrics))

    def set_tags(self, tags: Mapping[str, str]) -> None:
        self._send("set_tags", dict(tags))

    def log_artifact(self, path: Path, folder: str | None = None) -> None:
        self._send("log_artifact", Path(path), folder)

    def log_dict(self, data: Mapping[str, Any], name: str) -> None:
        self._send("log_dict", dict(data), name)

    def finish(self, status: str) -> None:
        """Send the last call, then wait for the tracker's warnings (and a forked child's end) and log them;
        after an interrupt (KILLED) leave the other process to finish on its own. A service that ended before
        the run: the calls are made again in a forked child, which finishes the run's tracked run."""
        self._send("finish", status)
        if self._conn is None:
            return
        conn, self._conn = self._conn, None
        if status == "KILLED":
            conn.close()
            self.pid = None
            return
        run_id, warnings = (self._run_id, self._early) if self._early is not None else _reply(conn)
        run_id = run_id or self._run_id
        conn.close()
        code = self._exit_code()
        self.pid = None
        if warnings is None and self.served:
            log.warning(
                "tracking: the tracking service ended before this run did (its log: tracker-*.log in %s): "
                "the run's tracking is finished by a process of its own",
                self.service_dir or "the service folder",
            )
            self._make_again(run_id)
            self.finish(status)
            return
        if warnings is None:
            warnings = [f"tracking off: the tracker process died (exit code {code}); result.json has the run's results"]
        for line in warnings:
            log.warning("%s", line)

    def _make_again(self, run_id: str | None) -> None:
        """The calls sent to a service that ended, but the last (finish), in a forked child (or this process:
        `fork`); the run the service opened (`run_id`) resumed instead of a new one started."""
        calls, self._sent, self.served = self._sent, [], False
        if run_id is not None:
            calls[0] = ("resume", (run_id,))
        self._alone()
        for method, args in calls[:-1]:
            self._send(method, *args)

    def _exit_code(self) -> int | None:
        """Wait for a forked child (once) and return its exit code."""
        if self._code is None and self.pid is not None:
            self._code = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self._code

    def _send(self, method: str, *args: Any) -> None:
        if self.local:
            getattr(self.tracker, method)(*args)
            return
        if self._conn is None:
            return
        if self.served:
            self._sent.append((method, args))
        with contextlib.suppress(OSError):  # the other process died: finish() says so
            self._conn.send((method, args))


def worker_for(tracker: Tracker, fork: bool = True) -> TrackerWorker:
    """A TrackerWorker around `tracker` with the tracker's own service settings (`service_idle_s`, `service_dir`)."""
    folder = tracker.service_dir
    return TrackerWorker(
        tracker, tracker.service_idle_s, Path(str(folder)).expanduser().absolute() if folder else None, fork
    )


def _reply(conn: Connection) -> tuple[str | None, list[str] | None]:
    """What the tracker process sends back: the id of the run it opened (after start) and, at the end, its
    warnings; warnings None if the connection closed before them (the process ended)."""
    run_id = None
    try:
        while True:
            message = conn.recv()
            if isinstance(message, list):
                return run_id, message
            run_id = message[1]
    except (EOFError, OSError):
        return run_id, None


def _exit_on_sigterm(signum: int, frame: FrameType | None) -> NoReturn:
    raise SystemExit


def _detach_output() -> None:
    """The child's stdout and stderr to /dev/null: whoever reads the run's output (a pipe) gets its end when
    the run's process exits, not when a child closing a run after an interrupt does; the tracker's own
    warnings come back through the connection."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)
