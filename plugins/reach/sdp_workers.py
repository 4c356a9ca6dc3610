"""Processes that solve one reach pass's facet SDPs side by side (reach.workers).

They are forked once per pass, not once per step (forking a pool cost 75-160 ms a step, on case II's 34 steps
about 3 s). Each step every worker used receives the step's problem, pickled (about 1-2 MB and 3 ms for
case II's largest: the cvxpy problem with its parameter values and the LOWRANK solver's factored forms), then
facet indices one at a time, so that a worker that finishes early takes the next facet. A worker solves a facet
and checks its certificate by the same code as a serial solve (StepSDP.facet_bound) and sends back the
certified bound, or the failure.

A worker that dies (killed, out of memory) is dropped: its facet is solved in this process, and so are the rest
of the pass's facets if none is left. Workers ignore Ctrl-C (the run handles it) and die on SIGTERM; each also
ends when this process closes its pipe or dies, so none outlives the run.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachFailure

_JOIN_S = 1.0  # how long close() waits for a terminated worker before killing it


def solver_workers(workers: int | str) -> int:
    """reach.workers: a positive integer, or auto (the CPUs this process may run on)."""
    if workers == "auto":
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"reach.workers must be a positive integer or auto, not {workers!r}")
    return workers


def worker_setup() -> None:
    """In a forked worker: one BLAS thread (the workers are one per CPU; the bench, unlike a run, does not limit
    BLAS, and two workers of two threads each on two cores ran the 8-step bench in 111 s). Ctrl-C is the
    parent's to handle, and SIGTERM ends the worker at once. Inherited, the run's SIGTERM handler raised
    KeyboardInterrupt in an idle worker, which could then hang in its exit, and the run with it (case II hung once)."""
    threadpool_limits(1, user_api="blas")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _serve(conn: Connection, inherited: list[Connection]) -> None:
    """A worker's loop: ("step", (problem, T, C)) loads a step; ("facet", k) answers (k, bound | ReachFailure |
    another exception); EOF (the parent closed its end or died) ends it. `inherited`: the parent's ends of this and
    the earlier workers' pipes, closed here so that only the parent holds them."""
    for end in inherited:
        end.close()
    worker_setup()
    problem = T = C = None
    while True:
        try:
            kind, body = pickle.loads(conn.recv_bytes())
        except (EOFError, OSError):
            return
        if kind == "step":
            problem, T, C = body
            continue
        try:
            answer: Any = problem.facet_bound(T, C[body])
        except ReachFailure as exc:
            answer = exc
        except Exception as exc:  # noqa: BLE001 - a bug: raised again in the parent, as a serial solve would
            answer = exc
        conn.send_bytes(pickle.dumps((body, answer), protocol=pickle.HIGHEST_PROTOCOL))


class FacetWorkers:
    """Up to `count` forked workers for the facet SDPs of one reach pass (started on first use; close() ends them)."""

    def __init__(self, count: int):
        self.count = count
        self._workers: list[tuple[multiprocessing.process.BaseProcess, Connection]] = []
        self._started = False

    def bounds(self, problem: Any, T: np.ndarray, C: np.ndarray) -> np.ndarray:
        """problem.facet_bound(T, c) for each row c of C, solved by the workers (in this process when only one is
        wanted, the platform cannot fork, or every worker has died). A facet's failure fails the step: no further
        facet is handed out, and it is raised once the facets being solved have ended."""
        if self.count <= 1 or len(C) <= 1 or "fork" not in multiprocessing.get_all_start_methods():
            return np.array([problem.facet_bound(T, c) for c in C], dtype=float)
        if not self._started:
            self._start()
        problem.prepare()  # once here, shipped with the problem, not once per worker
        message = pickle.dumps(("step", (problem, T, C)), protocol=pickle.HIGHEST_PROTOCOL)
        pending, answers, failure = list(range(len(C))), {}, None
        busy: dict[Connection, int] = {}
        idle = [conn for _, conn in list(self._workers[: len(C)]) if self._send(conn, message)]

        def feed() -> None:
            while pending and idle and failure is None:
                conn, k = idle.pop(), pending.pop(0)
                if self._send(conn, pickle.dumps(("facet", k))):
                    busy[conn] = k
                else:
                    pending.insert(0, k)

        feed()
        while busy:
            for conn in wait(list(busy)):
                k = busy.pop(conn)
                try:
                    _, answer = pickle.loads(conn.recv_bytes())
                except (EOFError, OSError):  # the worker died: its facet goes to another, or is solved below
                    self._drop(conn)
                    pending.append(k)
                else:
                    answers[k] = answer
                    idle.append(conn)
                    if isinstance(answer, BaseException) and failure is None:
                        failure = answer
                feed()
        if failure is not None:
            raise failure
        for k in pending:  # every worker has died
            answers[k] = problem.facet_bound(T, C[k])
        return np.array([answers[k] for k in range(len(C))], dtype=float)

    def close(self) -> None:
        """End every worker: SIGTERM, and SIGKILL if it has not gone within _JOIN_S."""
        for process, conn in self._workers:
            conn.close()
            process.terminate()
        for process, _ in self._workers:
            process.join(_JOIN_S)
            if process.is_alive():
                process.kill()
                process.join()
        self._workers = []

    def _start(self) -> None:
        self._started = True
        context = multiprocessing.get_context("fork")
        for _ in range(self.count):
            ours, theirs = context.Pipe(duplex=True)
            inherited = [ours] + [end for _, end in self._workers]
            process = context.Process(target=_serve, args=(theirs, inherited), daemon=True, name="nnltl-sdp-worker")
            process.start()
            theirs.close()
            self._workers.append((process, ours))

    def _send(self, conn: Connection, message: bytes) -> bool:
        """Send to a worker; False (and the worker dropped) if it has died."""
        try:
            conn.send_bytes(message)
            return True
        except (BrokenPipeError, OSError):
            self._drop(conn)
            return False

    def _drop(self, conn: Connection) -> None:
        for process, c in self._workers:
            if c is conn:
                conn.close()
                process.join(_JOIN_S)
                if process.is_alive():
                    process.kill()
                    process.join()
        self._workers = [(p, c) for p, c in self._workers if c is not conn]
