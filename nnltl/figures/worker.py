"""A run's figures drawn in a forked process while the run validates its verdict.

The figures need only the search's outcome (attempts, strategy, DFA). `prepare` forks the child at
the start of the run, and it imports its plotting library (matplotlib: over a second) while the run
searches; `start` sends it the outcome (pickled) the moment the search ends, and `finish` waits for
it after validation: on two cores the drawing then costs the run little wall time. Without a
prepared child (or with an outcome that cannot be pickled) `start` forks one that inherits it. Without fork (Windows) or with
`plots.worker=false` the figures are drawn in the process, after the run. A child that fails
sends its error back; the parent logs it and the run keeps its verdict, without figures. A child
that dies (killed, out of memory) is logged the same way. The child dies with its run: it closes
its copy of the run's end of the pipe (a run that ends leaves it an end of file), and on Linux the
kernel kills it when the run's process ends, however that ends (prctl PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing
import os
import pickle
import signal
import sys
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

log = logging.getLogger(__name__)

Draw = Callable[[Any], list[str]]  # the run's result -> figure paths relative to the run dir
PR_SET_PDEATHSIG = 1  # linux/prctl.h


class FigureWorker:
    """Draws a run's figures with `draw`, in a forked child when `fork` is true and the platform has fork."""

    def __init__(self, draw: Draw, fork: bool = True):
        self.draw = draw
        self.fork = fork and "fork" in multiprocessing.get_all_start_methods()
        self._result: Any = None
        self._child: multiprocessing.process.BaseProcess | None = None
        self._conn: Connection | None = None
        self._prepared = False

    def prepare(self, preload: Callable[[], None]) -> None:
        """Fork the child now; it runs `preload` (imports) and waits for the search's outcome."""
        if self.fork:
            self._fork(None, preload)
            self._prepared = True

    def start(self, result: Any) -> None:
        """The search has ended: begin drawing (in the child), or keep the result for finish()."""
        self._result = result
        if not self.fork:
            return
        if self._prepared and self._conn is not None:
            try:
                self._conn.send(result)
                return
            except (OSError, pickle.PicklingError, TypeError, AttributeError):  # died, or an outcome pickle cannot send
                self.stop()
        self._fork(result, lambda: None)

    def _fork(self, result: Any, preload: Callable[[], None]) -> None:
        ours, theirs = multiprocessing.Pipe()
        self._child = multiprocessing.get_context("fork").Process(
            target=_draw_in_child, args=(self.draw, preload, result, theirs, ours, os.getpid()), name="nnltl-figures",
            daemon=True)
        self._child.start()
        theirs.close()
        self._conn = ours

    def finish(self) -> tuple[list[str], float]:
        """The figure paths and the seconds spent drawing them ([] if the search never ended or drawing failed:
        a warning says why, and the run keeps its verdict)."""
        if self._result is None:
            return [], 0.0
        tick = time.perf_counter()
        value: Any  # the figure paths, or what went wrong
        if self._child is None or self._conn is None:
            try:
                return self.draw(self._result), time.perf_counter() - tick
            except Exception as exc:  # noqa: BLE001 - figures failing never cost the run its verdict
                status, value, seconds = "error", f"{type(exc).__name__}: {exc}", time.perf_counter() - tick
        else:
            try:
                status, value, seconds = self._conn.recv()
            except (EOFError, OSError):  # OSError: it died with the outcome unread (connection reset)
                status, value, seconds = "error", f"the figure process died (exit code {self._wait()})", 0.0
        self._wait()
        if status == "error":
            log.warning("figures not drawn: %s", value)
            return [], seconds
        return value, seconds

    def stop(self) -> None:
        """End a child still drawing or waiting (the run was interrupted or failed)."""
        if self._child is not None and self._child.is_alive():
            self._child.terminate()
        self._wait()
        self._prepared = False

    def _wait(self) -> int | None:
        if self._child is None:
            return None
        self._child.join()
        if self._conn is not None:
            self._conn.close()
        code, self._child, self._conn = self._child.exitcode, None, None
        return code


def _die_with(parent: int) -> None:
    """Have the kernel kill this process when its parent ends (Linux), and end now if it already has. The kernel's
    parent is the thread that forked: the one that runs the run and waits for its figures."""
    if sys.platform.startswith("linux"):
        # no prctl in this libc: the pipe's end of file still ends a waiting child
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent ended before prctl took effect
        os._exit(0)


def _draw_in_child(draw: Draw, preload: Callable[[], None], result: Any, conn: Connection, parents: Connection,
                   parent: int) -> None:
    """The child's work: preload, wait for the result unless it has it, draw, then send ("ok", paths, seconds)
    or ("error", message, seconds). Ctrl-C is the parent's to handle (it ends the child), and so is SIGTERM:
    here it ends the process silently, whatever handler the run set. `parents` is the parent's end of the
    pipe, closed here so that the parent's end alone keeps the pipe open."""
    _die_with(parent)
    parents.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    tick = time.perf_counter()
    try:
        preload()
        if result is None:
            try:
                result = conn.recv()
            except EOFError:  # the run ended before its search did
                return
            tick = time.perf_counter()
        message: tuple[str, Any, float] = ("ok", draw(result), time.perf_counter() - tick)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which keeps the run's verdict
        message = ("error", f"{type(exc).__name__}: {exc}", time.perf_counter() - tick)
    try:
        conn.send(message)
    except OSError:  # the run has ended without waiting for the figures
        return
    conn.close()
