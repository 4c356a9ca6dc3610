"""Shared fixtures. Helpers that test modules import (controllers, systems, configs) are in tests/helpers.py."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis.configuration import set_hypothesis_home_dir


@pytest.fixture(scope="session", autouse=True)
def _hypothesis_under_tmp(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Hypothesis keeps its example database and caches in the session's temporary dir, not ./.hypothesis."""
    set_hypothesis_home_dir(tmp_path_factory.mktemp("hypothesis"))


@pytest.fixture(scope="session", autouse=True)
def _short_lived_tracking_services() -> None:
    """The tracking services the tests' runs start end 5 s after their last run, not 15 min after the suite
    (the runs in subprocesses inherit the variable; tracking.service_idle_s reads it)."""
    os.environ.setdefault("NNLTL_TRACKING_SERVICE_IDLE_S", "5")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
