"""Shared fixtures. Helpers that test modules import (controllers, systems, configs) are in tests/helpers.py."""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis.configuration import set_hypothesis_home_dir


def pytest_configure(config: pytest.Config) -> None:
    """The stages' settings schemas registered, as the entry points do, before any test composes a config."""
    from nnltl.config.settings import register_schemas

    register_schemas()


@pytest.fixture(autouse=True)
def logging_as_it_was():
    """Every logger's handlers, level and propagation put back after each test: a test that runs an entry point
    in this process (Hydra configures logging there) must not leave handlers on streams pytest has closed."""
    loggers = [logging.root, *(v for v in logging.Logger.manager.loggerDict.values() if isinstance(v, logging.Logger))]
    saved = [(lg, list(lg.handlers), lg.level, lg.propagate, lg.disabled) for lg in loggers]
    yield
    for lg, handlers, level, propagate, disabled in saved:
        lg.handlers[:] = handlers
        lg.setLevel(level)
        lg.propagate, lg.disabled = propagate, disabled


@pytest.fixture(scope="session", autouse=True)
def _hypothesis_under_tmp(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Hypothesis keeps its example database and caches in the session's temporary dir, not ./.hypothesis."""
    set_hypothesis_home_dir(tmp_path_factory.mktemp("hypothesis"))


@pytest.fixture(scope="session", autouse=True)
def _the_suites_own_tracking_services():
    """The tracking services the tests' runs start: in a folder of the session's own (XDG_RUNTIME_DIR: the
    default tracking.service_dir and the services' registry), with an idle time no test can reach however
    loaded the machine (tracking.service_idle_s reads NNLTL_TRACKING_SERVICE_IDLE_S), and stopped at the
    session's end. Runs in subprocesses inherit both variables."""
    folder = Path(tempfile.mkdtemp(prefix="nnltl-t-"))  # short: a Unix socket's path has at most 107 bytes
    os.environ["XDG_RUNTIME_DIR"] = str(folder)
    os.environ["NNLTL_TRACKING_SERVICE_IDLE_S"] = "86400"
    yield
    from nnltl.track.service import services, stop

    for service in services():
        stop(service)
    shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
