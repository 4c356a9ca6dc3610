"""The shared checks of config values (nnltl.checks): each names the key and says what it must be."""

import math

import pytest

from nnltl import checks
from nnltl.checks import fits_in_memory, flag, integer, integers, number
from nnltl.errors import ConfigError
from nnltl_plugins.search.bfs import BreadthFirst
from nnltl_plugins.search.dfs import ReachDFS
from nnltl_plugins.search.exhaustive import Exhaustive


def test_flag_takes_only_booleans():
    assert flag("k", True) is True and flag("k", False) is False
    for bad in ("maybe", "true", 1, 0, None):
        with pytest.raises(ConfigError, match=f"^k must be true or false, got {bad!r}$"):
            flag("k", bad)


def test_integer_takes_whole_numbers_in_range():
    assert integer("k", 3) == 3 and integer("k", 1e3) == 1000 and integer("k", "12") == 12 and integer("k", 0) == 0
    for bad in (-1, 2.5, "x", math.nan, math.inf, True, None):
        with pytest.raises(ConfigError, match=r"^k must be an integer >= 0, got "):
            integer("k", bad)
    with pytest.raises(ConfigError, match=r"^k must be an integer >= 1 and <= 5, got 6$"):
        integer("k", 6, least=1, most=5)


def test_number_takes_finite_numbers_in_range():
    assert number("k", 0.5) == 0.5 and number("k", "1e-3") == 1e-3 and number("k", 2, least=0.0, positive=True) == 2.0
    for bad in (math.nan, math.inf, -math.inf, "abc", None, True):
        with pytest.raises(ConfigError, match=r"^k must be a finite number, got "):
            number("k", bad)
    with pytest.raises(ConfigError, match=r"^k must be a finite number > 0, got 0$"):
        number("k", 0, positive=True)


def test_integers_takes_lists_of_whole_numbers():
    assert integers("k", [0, 1.0]) == [0, 1] and integers("k", (2,)) == [2]
    for bad, shown in (([0.5, 1], "[0.5, 1]"), (["x", "y"], "['x', 'y']"), ("01", "'01'"), (3, "3")):
        with pytest.raises(ConfigError, match=rf"^k must be a list of integers, got {shown}$".replace("[", r"\[")):
            integers("k", bad)


def test_a_count_that_cannot_fit_in_memory_is_refused_naming_the_key_and_the_limit(monkeypatch):
    monkeypatch.setattr(checks, "memory_bytes", lambda: 1000 * 2**20)
    fits_in_memory("k", 1000, 2**20, "thing")  # exactly the memory: allowed
    with pytest.raises(
        ConfigError,
        match=r"^k=1001 needs about 1001 MiB of memory \(1048576 bytes per thing\), "
        r"more than the 1000 MiB this machine allows: at most 1000$",
    ):
        fits_in_memory("k", 1001, 2**20, "thing")


def test_memory_bytes_is_at_most_the_physical_memory():
    import os

    assert 0 < checks.memory_bytes() <= os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


@pytest.mark.parametrize("make", [lambda d: ReachDFS(max_depth=d), lambda d: BreadthFirst(max_depth=d)])
def test_a_search_depth_cap_below_one_is_refused(make):
    assert make(3).config.max_depth == 3
    for bad in (-1, 0):
        with pytest.raises(ConfigError, match=f"^search.max_depth must be an integer >= 1, got {bad!r}$"):
            make(bad)
    with pytest.raises(ConfigError, match=r"^search\.max_depth must be an integer, got 'deep'$"):
        make("deep")


def test_exhaustive_search_caps_are_checked_one_by_one():
    with pytest.raises(ConfigError, match=r"^search\.max_depth must be an integer >= 0, got -1$"):
        Exhaustive(max_depth=-1)
    with pytest.raises(ConfigError, match=r"^search\.dwell_stride must be an integer >= 1, got 0$"):
        Exhaustive(dwell_stride=0)
