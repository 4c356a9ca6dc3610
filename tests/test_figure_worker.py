import logging
import multiprocessing
import time
from pathlib import Path

from nnltl.figure_worker import FigureWorker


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
    with caplog.at_level(logging.WARNING, logger="nnltl.figure_worker"):
        paths, _ = worker.finish()
    assert paths == []
    assert "figures not drawn: ValueError: no axes" in caplog.text


def test_a_child_that_dies_is_reported(tmp_path, caplog):
    def dies(result):
        import os

        os._exit(7)

    worker = FigureWorker(dies, fork=True)
    worker.start("r")
    with caplog.at_level(logging.WARNING, logger="nnltl.figure_worker"):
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
