"""A run's figures drawn in another process while the run validates its verdict.

The figures need only the search's outcome (attempts, strategy, DFA). `prepare` opens, at the start of
the run, a figure session with the tracking service when the run has one (`service`: the service keeps
matplotlib imported and warm from run to run, nnltl.track.service), else forks a child; either
imports its plotting library (matplotlib: half a second and more) while the run searches; `start`
sends it the outcome (pickled) the moment the search ends, and `finish` waits for it after validation:
on two cores the drawing then costs the run little wall time. A service that cannot be reached, or
that ends before it has sent the figures, leaves the run to draw them itself, in a child forked with the
outcome (in its own process with `fork` false: a sweep's verdict map). Without a prepared child (or with an outcome that cannot be pickled) `start` forks one that
inherits it. Without fork (Windows) or with `plots.worker=false` the figures are drawn in the process,
after the run. A child that fails sends its error back; the parent logs it and the run keeps its
verdict, without figures. A child that dies (killed, out of memory) is logged the same way. The child
dies with its run: it closes its copy of the run's end of the pipe (a run that ends leaves it an end of
file), and on Linux the kernel kills it when the run's process ends, however that ends (prctl
PR_SET_PDEATHSIG). A service's figure session ends when its run's connection closes.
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
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

log = logging.getLogger(__name__)

Draw = Callable[[Any], list[str]]  # the run's result -> figure paths relative to the run dir
PR_SET_PDEATHSIG = 1  # linux/prctl.h


@dataclass(frozen=True)
class FigureRequest:
    """A figure session's first message to a service: what to draw with and what to call (imports) while the
    run searches, both pickled by reference (a module's function, or a partial of one)."""

    draw: Draw
    preload: Callable[[], Any]

    def serve(self, conn: Connection, lock: AbstractContextManager[object]) -> None:
        """The service's side of the session (nnltl.track.service): serve_figures, drawing under `lock`."""
        serve_figures(self.draw, self.preload, conn, lock=lock)


Service = Callable[[FigureRequest], Connection]  # opens a figure session (OSError, pickle's errors: none can be had)


class FigureWorker:
    """Draws a run's figures with `draw`: in a service when prepare() got one that answers, else in a forked child
    when `fork` is true and the platform has fork, else in this process at finish()."""

    def __init__(self, draw: Draw, fork: bool = True):
        self.draw = draw
        self.fork = fork and "fork" in multiprocessing.get_all_start_methods()
        self.served = False  # True: a service draws (its figure session is self._conn)
        self._result: Any = None
        self._child: multiprocessing.process.BaseProcess | None = None
        self._conn: Connection | None = None
        self._prepared = False

    def prepare(self, preload: Callable[[], Any], service: Service | None = None) -> None:
        """Open a figure session with `service`, else (with `fork`) fork the child now; either runs `preload`
        (imports) and waits for the search's outcome."""
        if service is not None:
            try:
                self._conn = service(FigureRequest(self.draw, preload))
                self.served = self._prepared = True
                return
            except Exception as exc:  # noqa: BLE001 - no service: the figures are drawn by this run
                log.debug("figure service not used (%s: %s): drawing in %s", type(exc).__name__, exc, self._where())
        if not self.fork:
            return
        self._fork(None, preload)
        self._prepared = True

    def start(self, result: Any) -> None:
        """The search has ended: begin drawing (in the child), or keep the result for finish()."""
        self._result = result
        if self._prepared and self._conn is not None:  # prepared: a session with the service or the child
            try:
                self._conn.send(result)
                return
            except (OSError, pickle.PicklingError, TypeError, AttributeError):  # died, or an outcome pickle cannot send
                self.stop()
        if self.fork:
            self._fork(result, None)

    def _where(self) -> str:
        return "a forked process" if self.fork else "this process"

    def _fork(self, result: Any, preload: Callable[[], Any] | None) -> None:
        ours, theirs = multiprocessing.Pipe()
        self._child = multiprocessing.get_context("fork").Process(
            target=_draw_in_child,
            args=(self.draw, preload, result, theirs, ours, os.getpid()),
            name="nnltl-figures",
            daemon=True,
        )
        self._child.start()
        theirs.close()
        self._conn = ours

    def finish(self) -> tuple[list[str], float]:
        """The figure paths and the seconds spent drawing them ([] if the search never ended or drawing failed:
        a warning says why, and the run keeps its verdict)."""
        if self._result is None:
            return [], 0.0
        tick = time.perf_counter()
        status: str
        value: Any  # the figure paths, or the error's message
        seconds: float
        if self._conn is None:  # no child, no service: drawn here
            try:
                return self.draw(self._result), time.perf_counter() - tick
            except Exception as exc:  # noqa: BLE001 - figures failing never cost the run its verdict
                status, value, seconds = "error", f"{type(exc).__name__}: {exc}", time.perf_counter() - tick
        else:
            try:
                status, value, seconds = self._conn.recv()
            except (EOFError, OSError):  # OSError: it died with the outcome unread (connection reset)
                if self.served:  # the service ended (stopped, killed): this run draws its figures itself
                    log.info("the figure service ended before sending the figures: drawing them in %s", self._where())
                    self.stop()
                    if self.fork:
                        self._fork(self._result, None)
                    return self.finish()
                status, value, seconds = "error", f"the figure process died (exit code {self._wait()})", 0.0
        self._wait()
        if status == "error":
            log.warning("figures not drawn: %s", value)
            return [], seconds
        return value, seconds

    def stop(self) -> None:
        """End a child still drawing or waiting (the run was interrupted or failed), or a figure session."""
        if self._child is not None and self._child.is_alive():
            self._child.terminate()
        self._wait()
        self._prepared = self.served = False

    def _wait(self) -> int | None:
        if self._child is None:
            if self._conn is not None:  # a figure session: closing it ends the service's side
                self._conn.close()
                self._conn = None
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


def _draw_in_child(
    draw: Draw, preload: Callable[[], Any] | None, result: Any, conn: Connection, parents: Connection, parent: int
) -> None:
    """The child's work (serve_figures). Ctrl-C is the parent's to handle (it ends the child), and so is SIGTERM:
    here it ends the process silently, whatever handler the run set. `parents` is the parent's end of the
    pipe, closed here so that the parent's end alone keeps the pipe open."""
    _die_with(parent)
    parents.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    serve_figures(draw, preload, conn, result)


def serve_figures(
    draw: Draw,
    preload: Callable[[], Any] | None,
    conn: Connection,
    result: Any = None,
    lock: AbstractContextManager[object] = nullcontext(),
) -> None:
    """Call `preload`, wait for the result unless given it, draw (under `lock`: a service draws one run's
    figures at a time), then send ("ok", paths, seconds) or ("error", message, seconds) and close `conn`.
    A run that closes its connection first (it ended before its search did, or stopped waiting) ends this."""
    tick = time.perf_counter()
    try:
        if preload is not None:
            preload()
        if result is None:
            try:
                result = conn.recv()
            except (EOFError, OSError):  # the run ended before its search did
                return
            tick = time.perf_counter()
        with lock:
            message: tuple[str, Any, float] = ("ok", draw(result), time.perf_counter() - tick)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which keeps the run's verdict
        message = ("error", f"{type(exc).__name__}: {exc}", time.perf_counter() - tick)
    try:
        conn.send(message)
    except OSError:  # the run has ended without waiting for the figures
        return
    finally:
        conn.close()
