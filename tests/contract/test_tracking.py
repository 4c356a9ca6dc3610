"""The contract of every registered tracker (conf/tracking/*.yaml): a Tracker whose declared hooks have their types,
that takes a run's calls in order, never raises into the run (with a store that fails too), and that a tracking
service can be sent (pickled before its start, one service key for equal trackers)."""

from __future__ import annotations

import logging
import pickle
from pathlib import Path

import pytest

from nnltl.track.service import service_key
from nnltl.track.tracker import Tracker
from tests.contract.registry import build, params, target

TRACKERS = params("tracking")  # mlflow slow (registry.SLOW): its import and a new SQLite store's migrations
# a store that fails, per tracker that has one (one line for a new tracker with a store)
BROKEN: dict[str, tuple[str, ...]] = {"mlflow": ("uri=http://127.0.0.1:9", "http_timeout=2")}


def a_run(tracker: Tracker, tmp_path: Path) -> None:
    """The calls a run makes, in the order it makes them (nnltl.run.app)."""
    artifact = tmp_path / "result.json"
    artifact.write_text("{}\n")
    tracker.start("contract", {"experiment": "paper_example"})
    tracker.log_params({"spec.formula": "F l1", "seed": 0, "reach.budget": 16})
    tracker.log_metrics({"seconds_total": 0.5, "reach_calls": 2.0})
    tracker.set_tags({"verdict": "verified"})
    tracker.log_artifact(artifact)
    tracker.log_artifact(artifact, "plots")
    tracker.log_dict({"states": ["1", "2"]}, "dfa.json")
    tracker.finish("FINISHED")


@pytest.mark.parametrize("name", TRACKERS)
def test_the_target_is_a_tracker_with_its_hooks_declared(name, tmp_path):
    assert issubclass(target("tracking", name), Tracker)
    tracker = build("tracking", name, tmp_path)
    assert all(isinstance(r, str) for r in tracker.requires) and all(isinstance(e, str) for e in tracker.service_env)
    assert isinstance(tracker.worker, bool) and tracker.service_idle_s >= 0
    identity = tracker.store_identity()
    assert identity is None or (isinstance(identity, tuple) and len(identity) == 2 and isinstance(identity[0], str))


@pytest.mark.parametrize("name", TRACKERS)
def test_it_takes_a_runs_calls_in_order_without_a_warning(name, tmp_path, caplog):
    a_run(build("tracking", name, tmp_path), tmp_path)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) for name in BROKEN])
def test_a_store_that_fails_is_one_warning_and_never_an_exception(name, tmp_path, caplog):
    a_run(build("tracking", name, tmp_path, *BROKEN[name]), tmp_path)
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and "\n" not in warnings[0], warnings


@pytest.mark.parametrize("name", TRACKERS)
def test_a_tracking_service_can_be_sent_it(name, tmp_path):
    tracker = build("tracking", name, tmp_path)
    copy = pickle.loads(pickle.dumps(tracker))
    assert type(copy) is type(tracker) and vars(copy) == vars(tracker)
    assert service_key(copy) == service_key(tracker) == service_key(build("tracking", name, tmp_path))
    a_run(copy, tmp_path)
