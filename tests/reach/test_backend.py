"""The reach-backend contract: a backend's settings are exactly its Settings dataclass's fields, and they key the
reach cache: private state and counters cannot enter the key, a setting cannot be left out of it."""

from dataclasses import dataclass
from itertools import islice

import numpy as np
import pytest

from nnltl.config.settings import StageSettings, setting
from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachBackend
from nnltl.reach.cache import CachedReach
from nnltl.sets import Box
from tests.helpers import random_controller, random_system


@dataclass(frozen=True)
class InflatingSettings(StageSettings):
    group = "reach"
    pad: float = setting(0.1, help="inflation per step")


class Inflating(ReachBackend):
    """R_t = X0 inflated by `pad` per step; counts its computations in a public attribute (not a setting)."""

    name = "inflating"
    Settings = InflatingSettings

    def __init__(self, *args, **values):
        super().__init__(*args, **values)
        self.calls = 0
        self._scratch = {}

    def reach(self, system, controller, initial_set, t0=0):
        self.calls += 1
        k = 0
        while True:
            k += 1
            yield initial_set.inflate(k * self.config.pad, 0.0)


def problem():
    rng = np.random.default_rng(0)
    return random_system(rng, 2, 1), random_controller(rng, 2, 1), Box([0, 0], [1, 1])


def test_settings_are_exactly_the_settings_fields():
    backend = Inflating(0.2)
    backend._scratch["x"] = 1
    assert backend.settings() == {"pad": 0.2}  # not `calls`, not `_scratch`
    with pytest.raises(ConfigError, match=r"^reach.pad must be a number, got 'x'$"):
        Inflating(pad="x")


def test_a_changed_setting_misses_the_cache_and_an_unchanged_one_hits_it(tmp_path):
    system, controller, x0 = problem()
    first = CachedReach(Inflating(0.1), tmp_path)
    list(islice(first.reach(system, controller, x0), 3))
    again = CachedReach(Inflating(0.1), tmp_path)  # a later run, the same settings: read from disk
    list(islice(again.reach(system, controller, x0), 3))
    assert again.inner.calls == 0 and again.stats["disk_hits"] == 1
    again.inner.calls = 5  # a public counter is not a setting: the key stays
    assert again.key(system, controller, x0, 0) == first.key(system, controller, x0, 0)
    changed = CachedReach(Inflating(0.2), tmp_path)
    sets = list(islice(changed.reach(system, controller, x0), 3))
    assert changed.inner.calls == 1 and changed.stats["misses"] == 1 and changed.stats["disk_hits"] == 0
    assert np.allclose(sets[0].bounding_box().hi, [1.2, 1.2])


def test_refined_defaults_to_nothing_tighter():
    assert Inflating(0.1).refined() is None


@pytest.mark.parametrize("name", ["interval", "lp", "sdp"])
def test_a_built_in_backends_cache_key_holds_exactly_its_settings_fields(name):
    import dataclasses

    from hydra.utils import instantiate

    from tests.helpers import cfg_for

    backend = instantiate(cfg_for("+experiment=paper_example", f"reach={name}").reach)
    names = [f.name for f in dataclasses.fields(backend.Settings)]
    assert list(backend.settings()) == names
    system, controller, x0 = problem()
    cached = CachedReach(backend)
    key = cached.key(system, controller, x0, 0)
    for f in dataclasses.fields(backend.Settings):  # every field is in the key: changing it changes the key
        value = backend.settings()[f.name]
        other = (
            {"x": 1}
            if isinstance(value, dict)
            else (
                [1] if isinstance(value, list) or value is None else (not value if isinstance(value, bool) else "other")
            )
        )
        object.__setattr__(backend.config, f.name, other)  # bypasses the checks: only the key is looked at
        assert cached.key(system, controller, x0, 0) != key, f.name
        object.__setattr__(backend.config, f.name, value)
    assert cached.key(system, controller, x0, 0) == key


def test_numerical_failures_turns_a_numerical_exception_into_a_reach_failure_naming_the_step():
    from nnltl.reach.backend import ReachFailure, numerical_failures

    closed = []

    def sets():
        try:
            yield "R1"
            raise ZeroDivisionError("float division by zero")
        finally:
            closed.append(True)

    wrapped = numerical_failures(sets())
    assert next(wrapped) == "R1"
    with pytest.raises(ReachFailure, match=r"^numerical failure at step 2: ZeroDivisionError: float division by zero$"):
        next(wrapped)
    assert closed == [True]
