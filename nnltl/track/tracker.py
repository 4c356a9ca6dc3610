"""The Tracker interface (params, metrics, artifacts) and the no-op tracker (`tracking=none`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any


class Tracker:
    """Receives what a run produced. The base class records nothing (the no-op tracker)."""

    name = "none"
    run_id: str | None = None  # the open run's id, when the tracker has one (a sweep's parent run)
    requires: tuple[str, ...] = ()  # the packages it imports (their versions are in a tracking service's key)
    service_env: tuple[str, ...] = ()  # prefixes of the environment variables it reads (likewise)

    def store_identity(self) -> tuple[str, Any] | None:
        """(store name, what identifies its current content) for a store that a long-lived process keeps open,
        such as a database file: a tracking service serves a run only while that identity is the one it opened."""
        return None

    def start(self, run_name: str, tags: Mapping[str, str]) -> None:
        """Open a run."""

    def resume(self, run_id: str) -> None:
        """Go on with the open run `run_id`, which another process opened (a tracking service that ended before
        the run did): the calls that follow complete and close it."""

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Record the flattened configuration."""

    def log_metrics(self, metrics: Mapping[str, float]) -> None:
        """Record numeric results."""

    def set_tags(self, tags: Mapping[str, str]) -> None:
        """Record labels of the run's outcome (its verdict), for a runs table to show and filter."""

    def log_artifact(self, path: Path, folder: str | None = None) -> None:
        """Record a file the run wrote (under `folder` of the run's artifacts, if given)."""

    def log_dict(self, data: Mapping[str, Any], name: str) -> None:
        """Record a JSON-serialisable mapping as the artifact file `name`."""

    def finish(self, status: str) -> None:
        """Close the run with status 'FINISHED', 'FAILED' or 'KILLED' (an interrupted sweep)."""


class NoOpTracker(Tracker):
    """Tracks nothing; selected by `tracking=none` and used by tests."""
