"""Shared fixtures. Helpers that test modules import (controllers, systems, configs) are in tests/helpers.py."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis.configuration import set_hypothesis_home_dir


@pytest.fixture(scope="session", autouse=True)
def _hypothesis_under_tmp(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Hypothesis keeps its example database and caches in the session's temporary dir, not ./.hypothesis."""
    set_hypothesis_home_dir(tmp_path_factory.mktemp("hypothesis"))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
