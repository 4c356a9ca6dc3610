"""reach.workers: the facet SDPs of a pass solved by forked workers give the serial answers, survive a dead worker and
leave no process behind."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from nnltl.reach.backend import ReachFailure
from nnltl_plugins.reach.sdp_workers import FacetWorkers


class FakeProblem:
    """Stands in for a StepSDP: facet_bound(T, c) = T . c, optionally failing on a facet, or killing the first worker
    that solves facet `kill` (the one that creates the file `marker`)."""

    def __init__(self, fail: int | None = None, kill: int | None = None, marker: str | None = None):
        self.fail, self.kill, self.marker, self.parent = fail, kill, marker, os.getpid()
        self.prepared = 0

    def prepare(self) -> None:
        self.prepared += 1

    def facet_bound(self, T: np.ndarray, c: np.ndarray) -> float:
        k = int(c[0])
        if k == self.kill and os.getpid() != self.parent:
            try:
                os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL))
            except FileExistsError:
                pass
            else:
                os.kill(os.getpid(), signal.SIGKILL)
        if k == self.fail:
            raise ReachFailure(f"facet {k} failed")
        return float(T @ c)


class LoggingProblem(FakeProblem):
    """Each facet solved leaves a file in `folder`. Facets other than `fail` first wait until `fail` has begun
    (so a worker that starts late cannot be overtaken by the others), then take 0.2 s."""

    def __init__(self, folder: str, fail: int):
        super().__init__(fail=fail)
        self.folder = folder

    def facet_bound(self, T: np.ndarray, c: np.ndarray) -> float:
        open(os.path.join(self.folder, str(int(c[0]))), "w").close()
        if int(c[0]) != self.fail:
            while not os.path.exists(os.path.join(self.folder, str(self.fail))):
                time.sleep(0.01)
            time.sleep(0.2)
        return super().facet_bound(T, c)


class SignalProbe(FakeProblem):
    """facet_bound reports the worker's dispositions: 1 if SIGINT is ignored, + 2 if SIGTERM has its default action."""

    def facet_bound(self, T: np.ndarray, c: np.ndarray) -> float:
        return float(signal.getsignal(signal.SIGINT) == signal.SIG_IGN) + 2.0 * float(
            signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        )


def _facets(count: int) -> np.ndarray:
    return np.column_stack([np.arange(count), np.linspace(-1.0, 1.0, count)])


def _alive(workers: FacetWorkers) -> list[bool]:
    return [process.is_alive() for process, _ in workers._workers]


def test_several_steps_give_the_serial_bounds_and_close_ends_the_workers():
    T = np.array([0.5, 2.0])
    workers = FacetWorkers(2)
    try:
        for count in (7, 3, 12):  # more facets than workers: handed out as workers finish
            C = _facets(count)
            np.testing.assert_array_equal(workers.bounds(FakeProblem(), T, C), C @ T)
        processes = [process for process, _ in workers._workers]
        assert len(processes) == 2 and all(_alive(workers))  # the same two processes served every step
    finally:
        workers.close()
    assert not any(process.is_alive() for process in processes)


def test_a_worker_that_dies_is_dropped_and_its_facet_solved_again(tmp_path):
    T = np.array([1.0, -3.0])
    C = _facets(9)
    workers = FacetWorkers(2)
    try:
        np.testing.assert_array_equal(workers.bounds(FakeProblem(kill=4, marker=str(tmp_path / "a")), T, C), C @ T)
        assert len(workers._workers) == 1
        np.testing.assert_array_equal(
            workers.bounds(FakeProblem(kill=0, marker=str(tmp_path / "b")), T, C), C @ T
        )  # in this process
        assert workers._workers == []
        np.testing.assert_array_equal(workers.bounds(FakeProblem(), T, C), C @ T)
    finally:
        workers.close()


def test_a_facet_that_fails_in_a_worker_fails_the_step():
    workers = FacetWorkers(2)
    try:
        with pytest.raises(ReachFailure, match="facet 5 failed"):
            workers.bounds(FakeProblem(fail=5), np.ones(2), _facets(8))
        np.testing.assert_array_equal(workers.bounds(FakeProblem(), np.ones(2), _facets(4)), _facets(4) @ np.ones(2))
    finally:
        workers.close()


def test_after_a_failure_no_further_facet_is_handed_out(tmp_path):
    workers = FacetWorkers(2)
    try:
        with pytest.raises(ReachFailure, match="facet 0 failed"):
            workers.bounds(LoggingProblem(str(tmp_path), fail=0), np.ones(2), _facets(12))
    finally:
        workers.close()
    # without the stop every facet is solved; with it, facet 0 and those begun before its failure was read
    assert str(0) in {p.name for p in tmp_path.iterdir()} and len(list(tmp_path.iterdir())) < 12


def test_the_problem_is_prepared_once_in_this_process_before_it_is_shipped():
    problem = FakeProblem()
    workers = FacetWorkers(2)
    try:
        workers.bounds(problem, np.ones(2), _facets(6))
    finally:
        workers.close()
    assert problem.prepared == 1


def test_a_worker_leaves_ctrl_c_to_the_run_and_dies_on_sigterm():
    """The run's SIGTERM handler raises KeyboardInterrupt; inherited by an idle worker, ending it could hang."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    workers = FacetWorkers(2)
    try:
        assert workers.bounds(SignalProbe(), np.ones(2), _facets(2)).tolist() == [3.0, 3.0]
    finally:
        signal.signal(signal.SIGTERM, previous)
        workers.close()


def test_workers_end_when_the_process_that_started_them_dies():
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # a run that starts workers and is killed with them still waiting for work
        os.close(read)
        workers = FacetWorkers(2)
        workers.bounds(FakeProblem(), np.ones(2), _facets(4))
        os.write(write, (" ".join(str(process.pid) for process, _ in workers._workers) + "\n").encode())
        os.close(write)
        signal.pause()
    os.close(write)
    with os.fdopen(read) as pipe:
        children = [int(p) for p in pipe.readline().split()]  # a line: the workers hold the pipe open too
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    assert len(children) == 2
    deadline = time.monotonic() + 600  # a bound against a hang: they notice the run's death within a second or so
    while any(_running(child) for child in children) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_running(child) for child in children)


def _running(pid: int) -> bool:
    """Whether pid is a live process (not gone, not a zombie)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
