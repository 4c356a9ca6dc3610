"""A run's tracker in a forked process, so that importing the tracking library, opening its store,
creating the run and logging params happen beside the run's work; the run waits only for the final flush.

`TrackerWorker(tracker)` forks a child at `start` that makes every call the run makes on `tracker`, in
order, read from a pipe; `finish(status)` sends the last call and waits for the child to end, except
after Ctrl-C or SIGTERM (status KILLED): then the run's process exits at once and the child, which
ignores Ctrl-C and is not the run's to wait for or terminate at exit (a plain fork, not a
multiprocessing child), makes the calls still queued (a store still opening, the run still being
created) and closes the run KILLED on its own. If the run's process ends without finishing (killed
outright), the child sees the pipe close and closes the run as KILLED itself.
The tracker's warnings (its failures, one line each) are sent back and logged by the run's process at
finish; a child that dies is one warning too. Nothing the tracker does can change the run's verdict.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Mapping

from nnltl.tracking import Tracker

log = logging.getLogger("nnltl.tracking")
TRACKER_LOGGERS = ("nnltl.tracking", "nnltl_plugins")  # a tracker's warnings, sent back from the child


class TrackerWorker(Tracker):
    """Forwards every call to `tracker` in a forked child (see the module docstring)."""

    def __init__(self, tracker: Tracker) -> None:
        self.tracker = tracker
        self.name = tracker.name
        self.pid: int | None = None  # the child's
        self._code: int | None = None
        self._calls: Connection | None = None
        self._replies: Connection | None = None

    def start(self, run_name: str, tags: Mapping[str, str]) -> None:
        calls, self._calls = multiprocessing.Pipe(duplex=False)
        self._replies, replies = multiprocessing.Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:  # the child: serve, then end without the run's exit handlers
            code = 0
            try:
                self._calls.close()  # the fork's copy of the run's end: the pipe must close when the run's process does
                self._replies.close()
                _detach_output()
                _serve(self.tracker, calls, replies)
            except BaseException:  # noqa: BLE001 - nothing may reach the run's code copied into this process
                code = 1
            finally:
                os._exit(code)
        self.pid = pid
        calls.close()
        replies.close()
        self._send("start", run_name, dict(tags))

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
        """Send the last call, then wait for the child to make every call and end and log its warnings;
        after an interrupt (KILLED) leave the child to finish on its own."""
        self._send("finish", status)
        if self._calls is not None:
            self._calls.close()
            self._calls = None
        if self.pid is None:
            return
        if status == "KILLED":
            self._replies.close()
            self.pid = None
            return
        try:
            warnings = self._replies.recv()
        except (EOFError, OSError):
            warnings = [f"tracking off: the tracker process died (exit code {self._exit_code()}); "
                        "result.json has the run's results"]
        self._exit_code()
        self._replies.close()
        self.pid = None
        for line in warnings:
            log.warning("%s", line)

    def _exit_code(self) -> int | None:
        """Wait for the child (once) and return its exit code."""
        if self._code is None and self.pid is not None:
            self._code = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self._code

    def _send(self, method: str, *args: Any) -> None:
        if self._calls is None:
            return
        try:
            self._calls.send((method, args))
        except OSError:  # the child died: finish() says so
            self._calls.close()
            self._calls = None


def _detach_output() -> None:
    """The child's stdout and stderr to /dev/null: whoever reads the run's output (a pipe) gets its end when
    the run's process exits, not when a child closing a run after an interrupt does; the tracker's own
    warnings come back through the replies pipe."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)


class _Collect(logging.Handler):
    """The child's tracker warnings, kept to send back to the run's process."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


def _serve(tracker: Tracker, calls: Connection, replies: Connection) -> None:
    """The child: make the calls as they come, until finish (or the run's process is gone: then KILLED)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the run answers it

    def stop(signum, frame):  # a SIGTERM sent to the whole process group (a scheduler's stop)
        raise SystemExit

    signal.signal(signal.SIGTERM, stop)
    collect = _Collect()
    loggers = [logging.getLogger(name) for name in TRACKER_LOGGERS]
    for logger in loggers:  # warnings go back to the run's process, not to the handlers the fork copied
        logger.handlers, logger.propagate = [collect], False
    finished = False
    try:
        while not finished:
            try:
                method, args = calls.recv()
            except EOFError:  # the run's process ended (or was killed) without closing its run
                tracker.finish("KILLED")
                break
            finished = method == "finish"
            getattr(tracker, method)(*args)
    except SystemExit:  # ended with the run's process
        if not finished:
            tracker.finish("KILLED")
    except Exception as exc:  # noqa: BLE001 - a tracker that raises is off; the run goes on
        collect.lines.append(f"tracking off: {type(exc).__name__}: {exc}")
    try:
        replies.send(collect.lines)
        replies.close()
    except OSError:  # no one is waiting any more
        pass
