import logging
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from nnltl.config.paths import PROJECT_ROOT
from nnltl.figures.worker import FigureRequest, FigureWorker, serve_figures


def writer(tmp_path: Path, pid_file: str = "drawn.txt"):
    def draw(result) -> list[str]:
        import os

        (tmp_path / pid_file).write_text(f"{result} {os.getpid()}")
        return [pid_file]

    return draw


def test_a_forked_worker_draws_in_another_process_and_returns_the_paths(tmp_path):
    import os

    worker = FigureWorker(writer(tmp_path), fork=True)
    worker.start("result-1")
    paths, seconds = worker.finish()
    assert paths == ["drawn.txt"] and seconds >= 0
    text, pid = (tmp_path / "drawn.txt").read_text().split()
    assert text == "result-1" and int(pid) != os.getpid()


def test_without_fork_the_figures_are_drawn_in_finish(tmp_path):
    import os

    worker = FigureWorker(writer(tmp_path), fork=False)
    worker.start("result-2")
    assert not (tmp_path / "drawn.txt").exists()  # nothing drawn before finish
    assert worker.finish()[0] == ["drawn.txt"]
    assert (tmp_path / "drawn.txt").read_text().split() == ["result-2", str(os.getpid())]


def test_a_failing_drawing_is_a_warning_and_no_paths(tmp_path, caplog):
    def broken(result):
        raise ValueError("no axes")

    worker = FigureWorker(broken, fork=True)
    worker.start("r")
    with caplog.at_level(logging.WARNING, logger="nnltl.figures.worker"):
        paths, _ = worker.finish()
    assert paths == []
    assert "figures not drawn: ValueError: no axes" in caplog.text


def test_a_child_that_dies_is_reported(tmp_path, caplog):
    def dies(result):
        import os

        os._exit(7)

    worker = FigureWorker(dies, fork=True)
    worker.start("r")
    with caplog.at_level(logging.WARNING, logger="nnltl.figures.worker"):
        assert worker.finish()[0] == []
    assert "exit code 7" in caplog.text


def test_no_search_no_figures_and_stop_ends_a_drawing_child(tmp_path):
    assert FigureWorker(writer(tmp_path)).finish() == ([], 0.0)

    def slow(result):
        (tmp_path / "drawing.txt").touch()
        time.sleep(60)
        (tmp_path / "drawn.txt").touch()  # reached only if stop waited for the drawing to end
        return []

    worker = FigureWorker(slow, fork=True)
    worker.start("r")
    deadline = time.monotonic() + 600  # a bound against a hang: the child starts drawing within seconds
    while not (tmp_path / "drawing.txt").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    worker.stop()
    assert (tmp_path / "drawing.txt").exists() and not (tmp_path / "drawn.txt").exists()
    assert not [p for p in multiprocessing.active_children() if p.name == "nnltl-figures"]


def test_a_prepared_child_preloads_while_the_run_searches_then_draws_the_result_it_is_sent(tmp_path):
    import os

    worker = FigureWorker(writer(tmp_path), fork=True)
    worker.prepare(lambda: (tmp_path / "preloaded.txt").write_text(str(os.getpid())))
    deadline = time.monotonic() + 600  # a bound against a hang: the child preloads within seconds
    while not (tmp_path / "preloaded.txt").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not (tmp_path / "drawn.txt").exists()  # preloaded, waiting for the search's outcome
    worker.start({"attempts": [1, 2]})  # sent, not inherited: the child was forked before it existed
    assert worker.finish()[0] == ["drawn.txt"]
    text, pid = (tmp_path / "drawn.txt").read_text().rsplit(" ", 1)
    assert text == "{'attempts': [1, 2]}" and pid == (tmp_path / "preloaded.txt").read_text() != str(os.getpid())


def test_an_outcome_that_cannot_be_sent_is_drawn_by_a_child_that_inherits_it_and_a_waiting_child_is_stopped(tmp_path):
    worker = FigureWorker(writer(tmp_path), fork=True)
    worker.prepare(lambda: None)
    worker.start(lambda: "unpicklable")  # a lambda pickles to an error: a new child inherits it
    assert worker.finish()[0] == ["drawn.txt"] and "lambda" in (tmp_path / "drawn.txt").read_text()
    waiting = FigureWorker(writer(tmp_path, "never.txt"), fork=True)
    waiting.prepare(lambda: None)
    waiting.stop()  # the run failed before its search ended: it returns without an outcome to draw
    assert not (tmp_path / "never.txt").exists()
    assert not [p for p in multiprocessing.active_children() if p.name == "nnltl-figures"]


def test_a_child_that_dies_with_the_outcome_unread_is_a_warning_not_an_error(tmp_path, caplog):
    """Killed while it imports (the outcome sent, not read yet), the child resets the connection: a warning, no paths."""
    go = tmp_path / "go"

    def preload_then_die():
        import os
        import signal

        while not go.exists():
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGKILL)

    worker = FigureWorker(writer(tmp_path), fork=True)
    worker.prepare(preload_then_die)
    worker.start({"attempts": list(range(1000))})  # sent into the pipe while the child still preloads
    go.write_text("")
    with caplog.at_level(logging.WARNING, logger="nnltl.figures.worker"):
        assert worker.finish() == ([], 0.0)
    assert "figures not drawn: the figure process died (exit code -9)" in caplog.text


def test_a_drawing_in_the_process_that_fails_is_a_warning_and_no_paths(tmp_path, caplog):
    def broken(result):
        raise OSError(28, "No space left on device")

    worker = FigureWorker(broken, fork=False)
    worker.start("r")
    with caplog.at_level(logging.WARNING, logger="nnltl.figures.worker"):
        assert worker.finish()[0] == []
    assert "figures not drawn: OSError: [Errno 28] No space left on device" in caplog.text


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the kernel's parent-death signal is Linux's")
def test_the_figure_process_dies_with_its_run_even_a_killed_one(tmp_path):
    pid_file = tmp_path / "child.pid"
    script = (
        "import os, signal, sys\nfrom pathlib import Path\nfrom nnltl.figures.worker import FigureWorker\n"
        "worker = FigureWorker(lambda result: [], fork=True)\nworker.prepare(lambda: None)\n"
        f"Path({str(pid_file)!r}).write_text(str(worker._child.pid))\nos.kill(os.getpid(), signal.SIGKILL)\n"
    )
    with (tmp_path / "out.txt").open("w") as out:  # a file, not a pipe: an orphan holding it open cannot hang the test
        proc = subprocess.run([sys.executable, "-c", script], stdout=out, stderr=out, cwd=PROJECT_ROOT)
    assert proc.returncode == -signal.SIGKILL, (tmp_path / "out.txt").read_text()
    child = int(pid_file.read_text())
    deadline = time.time() + 60
    while alive(child) and time.time() < deadline:
        time.sleep(0.1)
    orphaned = alive(child)
    if orphaned:
        os.kill(child, signal.SIGKILL)
    assert not orphaned


def alive(pid: int) -> bool:
    """True while pid is a process that has not exited (a zombie nobody reaps has exited)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return fields[0] not in ("Z", "X")


def drawn_by(path: Path) -> tuple[str, int]:
    """What a `writer` drawing wrote: the result's text and the pid of the process that drew it."""
    text, pid = path.read_text().rsplit(" ", 1)
    return text, int(pid)


class ThreadService:
    """A figure service in a thread of this process (as the tracking service serves a figure session): each
    session's request is served by serve_figures on the other end of a pipe; `requests` keeps what came."""

    def __init__(self, reply: bool = True) -> None:
        self.reply, self.requests, self.threads = reply, [], []

    def __call__(self, request: FigureRequest):
        ours, theirs = multiprocessing.Pipe()
        self.requests.append(request)
        serve = (
            (lambda: serve_figures(request.draw, request.preload, theirs))
            if self.reply
            else (lambda: (theirs.recv(), theirs.close()))
        )  # it reads the outcome, then ends without the figures
        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        self.threads.append(thread)
        return ours


def test_a_served_worker_sends_its_outcome_to_the_service_and_forks_no_child(tmp_path):
    service = ThreadService()
    worker = FigureWorker(writer(tmp_path), fork=True)
    worker.prepare(lambda: (tmp_path / "preloaded.txt").write_text("yes"), service)
    assert worker.served and worker._child is None
    worker.start("served-result")
    assert worker.finish()[0] == ["drawn.txt"]
    assert drawn_by(tmp_path / "drawn.txt") == ("served-result", os.getpid())  # the service (a thread here) drew it
    assert (tmp_path / "preloaded.txt").read_text() == "yes" and len(service.requests) == 1
    assert not [p for p in multiprocessing.active_children() if p.name == "nnltl-figures"]


def test_no_service_to_be_had_means_a_forked_child_draws(tmp_path, caplog):
    def unreachable(request):
        raise ConnectionError("no tracking service listens")

    worker = FigureWorker(writer(tmp_path), fork=True)
    with caplog.at_level(logging.DEBUG, logger="nnltl.figures.worker"):
        worker.prepare(lambda: None, unreachable)
    assert not worker.served and worker._child is not None
    worker.start("forked-result")
    assert worker.finish()[0] == ["drawn.txt"]
    text, pid = drawn_by(tmp_path / "drawn.txt")
    assert text == "forked-result" and pid != os.getpid()
    assert "figure service not used (ConnectionError: no tracking service listens)" in caplog.text


def test_a_service_that_ends_before_sending_the_figures_leaves_the_run_to_draw_them_in_a_child(tmp_path, caplog):
    service = ThreadService(reply=False)  # it takes the outcome, then ends (a service stopped or killed meanwhile)
    worker = FigureWorker(writer(tmp_path), fork=True)
    worker.prepare(lambda: None, service)
    assert worker.served
    worker.start("redrawn-result")
    service.threads[0].join()
    with caplog.at_level(logging.INFO, logger="nnltl.figures.worker"):
        assert worker.finish()[0] == ["drawn.txt"]
    text, pid = drawn_by(tmp_path / "drawn.txt")
    assert text == "redrawn-result" and pid != os.getpid()  # drawn by a child the run forked with its outcome
    assert "the figure service ended before sending the figures" in caplog.text
    assert not [p for p in multiprocessing.active_children() if p.name == "nnltl-figures"]


def test_a_served_drawing_that_fails_is_a_warning_and_stop_closes_an_unused_session(tmp_path, caplog):
    def broken(result):
        raise ValueError("no axes")

    worker = FigureWorker(broken, fork=True)
    worker.prepare(lambda: None, ThreadService())
    worker.start("r")
    with caplog.at_level(logging.WARNING, logger="nnltl.figures.worker"):
        assert worker.finish()[0] == []
    assert "figures not drawn: ValueError: no axes" in caplog.text
    service = ThreadService()
    waiting = FigureWorker(writer(tmp_path, "never.txt"), fork=True)
    waiting.prepare(lambda: None, service)
    waiting.stop()  # the run failed before its search ended: the session closes, the service draws nothing
    service.threads[0].join(600)  # a bound against a hang: it ends as soon as the session closes
    assert not service.threads[0].is_alive() and not (tmp_path / "never.txt").exists()
