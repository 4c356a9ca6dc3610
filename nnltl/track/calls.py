"""The tracker process's side of a run's tracking (a forked tracker process or the tracking service): make the
calls a run sends over a connection on a real tracker, and send back the run's id and the tracker's warnings."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext, suppress
from multiprocessing.connection import Connection

from nnltl.track.tracker import Tracker

TRACKER_LOGGERS = ("nnltl.track.tracker", "nnltl_plugins")  # a tracker's warnings, sent back from the child


class _Collect(logging.Handler):
    """Tracker warnings, kept per thread (a service serves several runs) to send back to the run that caused them."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.lines: dict[int, list[str]] = {}

    def emit(self, record: logging.LogRecord) -> None:
        if record.thread is not None:  # None only with logging.logThreads off: then no run could take it
            self.lines.setdefault(record.thread, []).append(record.getMessage())

    def take(self) -> list[str]:
        return self.lines.pop(threading.get_ident(), [])


_COLLECT = _Collect()


def collect_tracker_warnings() -> None:
    """In a tracker process: a tracker's warnings go back to its run, not to the handlers a fork copied."""
    for logger in (logging.getLogger(name) for name in TRACKER_LOGGERS):
        logger.handlers, logger.propagate = [_COLLECT], False


def serve_calls(
    tracker: Tracker,
    conn: Connection,
    lock: AbstractContextManager[object] = nullcontext(),
    finished: Callable[[], None] = lambda: None,
) -> None:
    """Make a run's calls as they come (each under `lock`), until finish (then `finished()`), or until the run's
    process is gone (then close its run KILLED); send back the id of the run start opened and, at the end,
    the tracker's warnings."""
    done = False
    try:
        while not done:
            try:
                method, args = conn.recv()
            except (EOFError, OSError):  # the run's process ended (or was killed) without closing its run (a reset:
                # it had not read the run's id this process sent back)
                with lock:
                    tracker.finish("KILLED")
                break
            done = method == "finish"
            with lock:
                getattr(tracker, method)(*args)
            if method in ("start", "resume"):
                with suppress(OSError):  # the run's process is gone: the next recv says so
                    conn.send(("run_id", tracker.run_id))  # kept by the run: it resumes the run if this process ends
            if done:
                finished()
    except SystemExit:  # ended with the run's process
        if not done:
            tracker.finish("KILLED")
    except Exception as exc:  # noqa: BLE001 - a tracker that raises is off; the run goes on
        _COLLECT.lines.setdefault(threading.get_ident(), []).append(f"tracking off: {type(exc).__name__}: {exc}")
    with suppress(OSError):  # no one is waiting any more
        conn.send(_COLLECT.take())
