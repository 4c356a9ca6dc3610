"""Networks of every registered activation against sampling: interval bounds, CROWN's clipped-controller bounds and
the interval and lp backends' reach sets hold every sampled output / simulated state (random weights, random input
sets, samples at box corners included); a relaxation broken on purpose (the secant where a tangent is needed) makes
the same checks fail."""

from itertools import islice

import numpy as np
import pytest

from nnltl.problem.activations import Tanh
from nnltl.problem.layers import Dense, interval_network
from nnltl.problem.network import NNController
from nnltl.sets import Box
from nnltl_plugins.reach.crown import controller_bounds
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import assert_clipped_bounds_enclose, forward, random_layers, random_system

SPECS = [
    ("tanh", {}),
    ("sigmoid", {}),
    ("leaky_relu", {"alpha": 0.1}),
    ("hardtanh", {}),
    ("hardtanh", {"lo": 0.0, "hi": 1.0}),
    ("relu", {}),
]


def corner_samples(rng, lo: np.ndarray, hi: np.ndarray, count: int = 4000) -> np.ndarray:
    """Uniform samples of the box [lo, hi], a quarter of them at its corners."""
    x = rng.uniform(lo, hi, size=(count, lo.size))
    x[: count // 4] = np.where(rng.uniform(size=(count // 4, lo.size)) < 0.5, lo, hi)
    return x


def scaled_output(rng, layers: list[Dense], u_max: np.ndarray) -> list[Dense]:
    """The network with a tanh output scaled to [-u_max, u_max]: u = u_max tanh(z)."""
    last = layers[-1]
    return [*layers[:-1], Dense.of(last.W, last.b, "tanh"), Dense.of(np.diag(u_max), np.zeros(u_max.size))]


@pytest.mark.parametrize(("name", "params"), SPECS)
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("widen", [False, True])
def test_interval_bounds_hold_every_sampled_output(name, params, seed, widen):
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 12, 12, 2], name, **params)
    c, r = rng.normal(size=3), rng.uniform(0.01, 2.0, size=3)
    lo, hi = interval_network(layers, c - r, c + r, widen=widen)
    y = forward(layers, corner_samples(rng, c - r, c + r))
    assert np.all(y >= lo) and np.all(y <= hi)


@pytest.mark.parametrize(("name", "params"), SPECS)
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("slope", "intermediate"), [("adaptive", "adaptive"), ("parallel", "best")])
def test_crown_bounds_hold_every_sampled_clipped_output(name, params, seed, slope, intermediate):
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 10, 10, 2], name, **params)
    if seed % 2:
        layers = scaled_output(rng, layers, np.array([1.5, 0.5]))
    P, q = 3, 4
    c, G = rng.normal(size=(P, 3)), rng.uniform(0.05, 1.0) * rng.normal(size=(P, 3, q))
    inputs = (c, G, np.zeros((P, 3, 0)), np.zeros((P, 1, 0)))
    u_lo, u_hi = np.array([-1.0, -np.inf]), np.array([0.8, np.inf])
    bnd = controller_bounds(layers, u_lo, u_hi, inputs, slope, intermediate)
    assert_clipped_bounds_enclose(layers, bnd, inputs, u_lo, u_hi, rng)


LOOP_SETTINGS = [
    {"partition": "none"},
    {"partition": "uniform", "budget": 6, "intermediate": "best"},
    {"partition": "adaptive", "budget": 8, "tolerance": 0.0, "guide_samples": 40},
    {"partition": "none", "time_budget": 4},
]


@pytest.mark.parametrize(("name", "params"), SPECS[:4])
@pytest.mark.parametrize("settings", LOOP_SETTINGS)
@pytest.mark.parametrize("seed", range(2))
def test_lp_and_interval_sets_hold_every_simulated_state(name, params, settings, seed):
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    system = random_system(rng, n, m)
    layers = scaled_output(rng, random_layers(rng, [n, 8, 8, m], name, **params), system.u_hi)
    controller = NNController("pi", layers)
    x0set = Box.from_center(rng.normal(size=n), rng.uniform(0.05, 0.4, size=n))
    traj = system.simulate(controller, x0set.sample(1500, rng), 6)
    for backend in (LPReach(**settings), IntervalReach()):
        for k, s in enumerate(islice(backend.reach(system, controller, x0set), 6)):
            inside = s.contains_points(traj[k + 1])
            assert inside.all(), f"{backend.name} step {k + 1}: {np.sum(~inside)} simulated states outside"


class _SecantTanh(Tanh):
    """Broken on purpose: the chord as the upper line everywhere, also where tanh is concave."""

    def upper(self, lo, hi):
        k = (self(hi) - self(lo)) / np.where(hi > lo, hi - lo, 1.0)
        return k, np.maximum(self(lo) - k * lo, self(hi) - k * hi)


def test_a_broken_tanh_relaxation_makes_the_crown_check_fail():
    rng = np.random.default_rng(0)
    layers = [
        Dense(layer.W, layer.b, _SecantTanh()) if not layer.linear else layer
        for layer in random_layers(rng, [3, 10, 10, 2], "tanh")
    ]
    c, G = rng.normal(size=(3, 3)), 0.8 * rng.normal(size=(3, 3, 4))
    inputs = (c, G, np.zeros((3, 3, 0)), np.zeros((3, 1, 0)))
    u_lo, u_hi = np.full(2, -np.inf), np.full(2, np.inf)
    bnd = controller_bounds(layers, u_lo, u_hi, inputs, "adaptive")
    with pytest.raises(AssertionError):
        assert_clipped_bounds_enclose(layers, bnd, inputs, u_lo, u_hi, rng)
