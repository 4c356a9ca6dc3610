"""The contract of every registered reach backend (conf/reach/*.yaml), with its YAML's settings.

Sound against simulation on small random closed loops, from every initial set type it declares; it accepts its
own output sets (the next edge of a time-triggered strategy starts from them) and the sets the event tube hands
it (nnltl.compose.tube: a Box, a ZonotopeUnion of zonotope pieces, merged sets); anything else is a one-line
error; its sets survive a pickle (the reach cache's files, the figure process); its cache key is deterministic,
and two backends whose sets differ never share one.
"""

from __future__ import annotations

import pickle
from itertools import islice

import numpy as np
import pytest
from omegaconf import OmegaConf

from nnltl.compose.tube import merge_sets
from nnltl.config.stages import instantiate_stage
from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachBackend
from nnltl.reach.cache import CachedReach
from nnltl.sets import ConvexSet, ZonotopeUnion
from tests.contract.registry import build, config, params, registered, target
from tests.helpers import INITIAL_SET_TYPES, initial_set, random_controller, random_system

BACKENDS = params("reach")  # sdp slow (registry.SLOW): an SDP per facet and step, seconds per loop
STEPS = 4


def closed_loop(seed: int):
    """A random linear system with a random ReLU controller (2-3 states, 1-2 inputs)."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    return (
        rng,
        n,
        random_system(rng, n, m),
        random_controller(rng, n, m, hidden=(int(rng.integers(3, 8)),) * int(rng.integers(1, 3))),
    )


def assert_contains(sets: list[ConvexSet], states: np.ndarray) -> None:
    """sets[k] contains every row of states[k + 1]."""
    for k, s in enumerate(sets):
        inside = s.contains_points(states[k + 1])
        assert inside.all(), f"step {k + 1}: {int(np.sum(~inside))} simulated states outside {type(s).__name__} {s}"


def accepted_types(name: str) -> list[type]:
    return [t for t in INITIAL_SET_TYPES if issubclass(t, target("reach", name).input_types)]


@pytest.mark.parametrize("name", BACKENDS)
def test_the_target_is_a_reach_backend(name):
    assert issubclass(target("reach", name), ReachBackend)
    assert accepted_types(name), "it accepts none of the initial set types"


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("name", BACKENDS)
def test_every_simulated_state_is_inside_every_set(name, seed, tmp_path):
    rng, n, system, controller = closed_loop(seed)
    x0 = initial_set(accepted_types(name)[seed % len(accepted_types(name))], rng, n)
    t0 = int(rng.integers(0, 3))
    traj = system.simulate(controller, x0.sample(1500, rng), STEPS, t0)
    assert_contains(list(islice(build("reach", name, tmp_path).reach(system, controller, x0, t0), STEPS)), traj)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("name", BACKENDS)
def test_it_goes_on_soundly_from_its_own_sets_and_from_those_the_event_tube_makes_of_them(name, seed, tmp_path):
    rng, n, system, controller = closed_loop(100 + seed)
    backend = build("reach", name, tmp_path)
    x0 = initial_set(accepted_types(name)[0], rng, n)
    traj = system.simulate(controller, x0.sample(1500, rng), 2 + STEPS)
    first, second = islice(backend.reach(system, controller, x0), 2)
    merged = merge_sets([first, second], 256)  # a Box, or a ZonotopeUnion of the zonotope pieces (the tube's merge)
    assert isinstance(merged, (*tuple(INITIAL_SET_TYPES), ZonotopeUnion))
    for start in (second, merged):
        assert start.contains_points(traj[2]).all()
        assert_contains(list(islice(backend.reach(system, controller, start, 2), STEPS)), traj[2:])


@pytest.mark.parametrize(
    "name, kind",
    [
        pytest.param(name, kind, id=f"{name}-{kind.__name__}")
        for name in registered("reach")
        for kind in INITIAL_SET_TYPES
        if kind not in accepted_types(name)
    ],
)
def test_an_initial_set_it_does_not_take_is_a_one_line_error(name, kind, tmp_path):
    rng, n, system, controller = closed_loop(7)
    with pytest.raises(ConfigError) as error:
        next(iter(build("reach", name, tmp_path).reach(system, controller, initial_set(kind, rng, n))))
    assert "\n" not in str(error.value) and kind.__name__ in str(error.value)


@pytest.mark.parametrize("name", BACKENDS)
def test_its_sets_survive_a_pickle(name, tmp_path):
    rng, n, system, controller = closed_loop(3)
    x0 = initial_set(accepted_types(name)[0], rng, n)
    points = x0.sample(500, rng)
    for s in islice(build("reach", name, tmp_path).reach(system, controller, x0), 2):
        copy = pickle.loads(pickle.dumps(s))
        assert (
            type(copy) is type(s)
            and np.array_equal(copy.bounds()[0], s.bounds()[0])
            and np.array_equal(copy.bounds()[1], s.bounds()[1])
        )
        assert np.array_equal(copy.contains_points(points), s.contains_points(points))


@pytest.mark.parametrize("name", BACKENDS)
def test_its_cache_key_is_deterministic_and_backends_with_other_sets_have_other_keys(name, tmp_path):
    rng, n, system, controller = closed_loop(5)
    x0 = initial_set(accepted_types(name)[0], rng, n)

    node = OmegaConf.to_container(
        config("reach", name, tmp_path)["reach"], resolve=True
    )  # the YAML's settings, resolved

    def key_and_set(**changes: float) -> tuple[str, ConvexSet] | None:
        try:
            backend = instantiate_stage(OmegaConf.create({**node, **changes}), "reach")
            return CachedReach(backend, tmp_path).key(system, controller, x0, 0), next(
                iter(backend.reach(system, controller, x0))
            )
        except ConfigError:
            return None  # a value the backend refuses

    default_key, default_set = key_and_set()
    assert key_and_set()[0] == default_key  # another backend built alike
    changed = 0
    numeric = {k: v for k, v in node.items() if type(v) in (int, float)}
    for setting, value in numeric.items():
        altered = key_and_set(**{setting: value * 2 if value else 1})
        if altered is None:
            continue
        key, s = altered
        other = type(s) is not type(default_set) or not (
            np.allclose(s.bounds()[0], default_set.bounds()[0], rtol=0, atol=0)
            and np.allclose(s.bounds()[1], default_set.bounds()[1], rtol=0, atol=0)
        )
        if other:
            changed += 1
            assert key != default_key, f"{setting}={value} and twice that give other sets under one cache key"
    assert changed >= 1, "no numeric setting changes the sets: the check above said nothing"
