"""Reach-SDP's parallelotope output (facets chosen per step) and its zonotope pre-activation bounds: sound sets."""

from itertools import islice

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl_plugins.reach.sdp_network import LiftedNetwork, parallelotope_zonotope
from tests.helpers import published_sdp, random_controller, random_system
from tests.plugins.reach.test_sdp import random_input_set


@pytest.mark.parametrize("condition", [1.0, 1e3, 1e7])
def test_parallelotope_zonotope_contains_the_parallelotope(rng, condition):
    n = 4
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    W = U @ np.diag(np.geomspace(1.0, 1.0 / condition, n)) @ V
    lo = rng.normal(size=n)
    hi = lo + rng.uniform(0.0, 2.0, size=n)
    c, G = parallelotope_zonotope(W, lo, hi)
    corners = np.array(np.meshgrid(*zip(lo, hi, strict=True), indexing="ij")).reshape(n, -1).T
    vertices = np.linalg.solve(W, corners.T).T  # of {lo <= W x <= hi} (up to the solve's round-off)
    d = np.vstack([rng.normal(size=(50, n)), np.eye(n), -np.eye(n), W, -W])
    zonotope_support = d @ c + np.abs(d @ G).sum(axis=1)
    assert np.all(zonotope_support >= (d @ vertices.T).max(axis=1))


def test_parallelotope_zonotope_refuses_a_singular_matrix():
    assert parallelotope_zonotope(np.ones((2, 2)), np.zeros(2), np.ones(2)) is None


def test_zonotope_bounds_contain_sampled_pre_activations_and_are_within_the_box_bounds(rng):
    system = random_system(rng, 3, 2)
    controller = random_controller(rng, 3, 2, hidden=(6, 6))
    net = LiftedNetwork.build(controller, system.u_lo, system.u_hi)
    c, G = rng.normal(size=3), 0.3 * rng.normal(size=(3, 5))
    x = c + rng.uniform(-1, 1, size=(4000, 5)) @ G.T
    lo, hi = x.min(axis=0) - 0.1, x.max(axis=0) + 0.1  # a box around it, larger
    box_lo, box_hi = net.neuron_bounds(lo, hi, "lp")
    p_lo, p_hi = net.neuron_bounds(lo, hi, "lp", [(c, G)])
    assert np.all(p_lo >= box_lo) and np.all(p_hi <= box_hi) and np.any((p_lo > box_lo) | (p_hi < box_hi))
    from tests.plugins.reach.test_sdp import true_z

    p = true_z(net, controller, x) @ net.pre.T
    assert np.all(p >= p_lo) and np.all(p <= p_hi)


CASES = [
    ("box", {"output": "parallelotope"}),
    ("ellipsoid", {"output": "parallelotope", "with_box": "none"}),
    ("polytope", {"output": "parallelotope", "with_box": "zonotope"}),
    ("polytope", {"output": "parallelotope", "zonotope_bounds": False}),
    ("box", {"output": "box", "zonotope_bounds": True}),
    ("ellipsoid", {"output": "ellipsoid", "zonotope_bounds": True, "max_generators": 4}),
    ("box", {"output": "parallelotope", "max_condition": 1.0}),  # every step falls back to the box facets
]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("seed", range(3))
def test_every_simulated_state_is_inside_every_set(case, seed):
    kind, settings = CASES[case]
    rng = np.random.default_rng(1000 + 100 * case + seed)
    n, m = int(rng.integers(2, 5)), int(rng.integers(1, 3))
    system = random_system(rng, n, m)
    controller = random_controller(rng, n, m, hidden=(int(rng.integers(3, 6)),) * int(rng.integers(1, 3)))
    x0set = random_input_set(rng, n, kind)
    steps = 4
    traj = system.simulate(controller, x0set.sample(2000, rng), steps)
    sets = list(islice(published_sdp(**settings).reach(system, controller, x0set), steps))
    for k, s in enumerate(sets):
        inside = s.contains_points(traj[k + 1])
        assert inside.all(), f"step {k + 1}: {np.sum(~inside)} simulated states outside {s}"


def test_parallelotope_with_box_is_within_the_box_output_on_a_random_loop():
    """The intersection with the box facets and the tighter bounds: here every step's box is inside plain box output's."""
    rng = np.random.default_rng(3)
    system = random_system(rng, 3, 1)
    controller = random_controller(rng, 3, 1, hidden=(5, 5))
    x0set = random_input_set(rng, 3, "box")
    plain = list(islice(published_sdp(output="box", zonotope_bounds=False).reach(system, controller, x0set), 4))
    oriented = list(islice(published_sdp(output="parallelotope").reach(system, controller, x0set), 4))
    for a, b in zip(plain, oriented, strict=True):
        lo, hi = b.bounds()
        assert np.all(lo >= a.lo - 1e-7) and np.all(hi <= a.hi + 1e-7)
    assert np.prod(oriented[-1].bounds()[1] - oriented[-1].bounds()[0]) < 0.9 * np.prod(plain[-1].hi - plain[-1].lo)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_condition": 0.5},
        {"max_generators": 0},
        {"with_box": "yes"},
        {"with_box": "zonotope", "zonotope_bounds": False},
    ],
)
def test_bad_parallelotope_settings_are_config_errors(kwargs):
    with pytest.raises(ConfigError):
        published_sdp(**kwargs)
