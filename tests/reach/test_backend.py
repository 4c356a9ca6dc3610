"""The reach-backend contract: settings default to the backend's own fields, so cache keys cannot collide."""

import numpy as np
import pytest

from nnltl.reach.cache import CachedReach
from nnltl.reach.backend import ReachBackend
from nnltl.sets import Box
from tests.helpers import random_controller, random_system


class Inflating(ReachBackend):
    """A backend that forgot to override settings(): R_t = X0 inflated by `pad` per step."""

    name = "inflating"

    def __init__(self, pad: float):
        self.pad = pad

    def reach(self, system, controller, initial_set, t0=0):
        k = 0
        while True:
            k += 1
            yield initial_set.inflate(k * self.pad)


def test_a_backend_without_its_own_settings_is_keyed_by_its_fields():
    rng = np.random.default_rng(0)
    system, controller, x0 = random_system(rng, 2, 1), random_controller(rng, 2, 1), Box([0, 0], [1, 1])
    assert Inflating(0.1).settings() == {"pad": 0.1}
    keys = {CachedReach(Inflating(pad)).key(system, controller, x0, 0) for pad in (0.1, 0.2)}
    assert len(keys) == 2


def test_refined_defaults_to_nothing_tighter():
    assert Inflating(0.1).refined() is None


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
