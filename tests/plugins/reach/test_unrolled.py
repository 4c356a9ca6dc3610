"""lp's unroll_steps (plugins/reach/unrolled.py): one closed-loop step as layers, and sets bounded back through W steps."""

from itertools import islice
from pathlib import Path

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem, quadrotor
from nnltl.sets import Box, ZonotopeUnion
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.reach.unrolled import step_layers
from tests.helpers import forward, random_controller, random_layers, random_system
from tests.plugins.reach.test_lp import assert_sound, random_initial_set

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize("limits", ["finite", "infinite", "mixed"])
def test_step_layers_are_the_closed_loop_step(rng, limits):
    """On states inside the boxes it was built for, the block of layers computes A x + B clip(net(x)) + c exactly
    (the carried rows x - l are never cut by their ReLUs)."""
    n, m = 3, 2
    system = random_system(rng, n, m)
    if limits != "finite":
        u_lo, u_hi = system.u_lo.copy(), system.u_hi.copy()
        u_hi[0] = np.inf
        if limits == "infinite":
            u_lo[:], u_hi[:] = -np.inf, np.inf
        system = LinearSystem.create(system.A[0], system.B[0], u_lo, u_hi, system.c[0])
    layers = random_layers(rng, [n, 6, 5, m])
    lo, hi = rng.normal(size=(4, n)) - 1.0, rng.normal(size=(4, n)) + 1.0  # four pieces' boxes
    block = step_layers(layers, system, 0, np.minimum(lo, hi), np.maximum(lo, hi))
    x = rng.uniform(np.minimum(lo, hi).min(axis=0), np.maximum(lo, hi).max(axis=0), size=(2000, n))
    expected = system.step(x, forward(layers, x), 0)
    assert np.allclose(forward(block, x), expected, rtol=1e-12, atol=1e-10)


UNROLLED = [
    {"partition": "none", "unroll_steps": 1},
    {"partition": "none", "unroll_steps": 3, "lower_slope": "adaptive", "max_generators": 6},
    {"partition": "uniform", "budget": 4, "unroll_steps": 10},
    {"partition": "uniform", "budget": 4, "unroll_steps": 2, "output": "box"},
    {"partition": "none", "unroll_steps": 4, "alpha_steps": 3, "alpha_layers": "all"},
    {"partition": "none", "unroll_steps": 4, "alpha_steps": 3, "alpha_layers": "output", "intermediate": "best"},
]


@pytest.mark.parametrize("settings", UNROLLED)
@pytest.mark.parametrize("seed", range(6))
def test_every_simulated_state_is_inside_every_set(settings, seed):
    """Random systems, controllers and initial sets (boxes, zonotopes, ellipsoids, polytopes) for 8 steps."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    system = random_system(rng, n, m)
    controller = random_controller(rng, n, m, hidden=(int(rng.integers(3, 9)),) * int(rng.integers(1, 3)))
    assert_sound(LPReach(**settings), system, controller, random_initial_set(rng, n), 8, rng)


def test_time_varying_system_and_unlimited_inputs_from_t0(rng):
    n, m = 2, 1
    A = np.stack([np.eye(n) + 0.1 * rng.normal(size=(n, n)) for _ in range(10)])
    B = np.stack([0.3 * rng.normal(size=(n, m)) for _ in range(10)])
    system = LinearSystem.create(A, B, [-np.inf], [np.inf])
    controller = random_controller(rng, n, m, hidden=(6, 6))
    assert_sound(
        LPReach(partition="none", unroll_steps=4), system, controller, Box([0.0, 0.0], [0.4, 0.3]), 6, rng, t0=3
    )


def _largest_ratio(
    backend: LPReach, controller: NNController, piece: Box, rng: np.random.Generator, steps: int
) -> float:
    system = quadrotor(dt=0.1)
    x = piece.sample(2000, rng)
    ratios = []
    for s in islice(backend.reach(system, controller, piece), steps):
        x = system.step(x, controller(x), len(ratios))
        lo, hi = s.bounds()
        assert np.all(lo <= x.min(axis=0)) and np.all(hi >= x.max(axis=0))
        ratios.append(float(((hi - lo) / (x.max(axis=0) - x.min(axis=0)))[:3].max()))
    return max(ratios)


def test_unrolling_keeps_a_steep_controller_bounded(rng):
    """The 4x128 UAV controller on a box of 0.05 m / 0.01 m/s: one step at a time the relaxation feeds back (a wider
    set, a wider gap, a wider set) and the sets grow to 1585x the simulated width in 24 steps; bounded back through 3
    steps they stay at 2.03x."""
    path = ROOT / "experiments/scaling/controllers/xi2_4x128.onnx"
    controller = NNController.load("xi2_4x128", str(path))
    centre = np.array([3.168, 3.731, 3.014, 0.0088, 0.0209, 0.0084])
    radius = np.r_[np.full(3, 0.05), np.full(3, 0.01)]
    piece = Box(centre - radius, centre + radius)
    one_step = _largest_ratio(LPReach(partition="none"), controller, piece, rng, 24)
    unrolled = _largest_ratio(
        LPReach(partition="none", unroll_steps=3, lower_slope="adaptive"), controller, piece, rng, 24
    )
    assert one_step > 100 and unrolled < 5, (one_step, unrolled)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"unroll_steps": -1}, "non-negative"),
        ({"unroll_steps": 2, "partition": "adaptive"}, "unroll_steps needs"),
        ({"unroll_steps": 2, "time_splits": 1}, "unroll_steps needs"),
        ({"unroll_steps": 2, "time_budget": 32}, "unroll_steps needs"),
    ],
)
def test_unsupported_combinations_are_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        LPReach(**kwargs)


def test_an_unrolled_reach_set_chains_into_the_next_edge(rng):
    """The verifier chains edges: the union of zonotopes of one controller's last step is X0 of the next."""
    system = random_system(rng, 2, 1)
    first, second = random_controller(rng, 2, 1), random_controller(rng, 2, 1)
    backend = LPReach(partition="uniform", budget=4, unroll_steps=5, lower_slope="adaptive")
    x0 = Box([0, 0], [0.5, 0.5])
    r3 = list(islice(backend.reach(system, first, x0), 3))[-1]
    assert isinstance(r3, ZonotopeUnion)
    states = system.simulate(first, x0.sample(1500, rng), 3)[-1]
    traj = system.simulate(second, states, 4, t0=3)
    for k, s in enumerate(islice(backend.reach(system, second, r3, t0=3), 4)):
        assert s.contains_points(traj[k + 1]).all(), k


@pytest.mark.parametrize("chunk", [1, 3])
def test_pieces_bounded_in_chunks_give_the_sets_of_one_batch(rng, chunk):
    system = random_system(rng, 3, 2)
    controller = random_controller(rng, 3, 2, hidden=(8, 8))
    x0set = Box.from_center(rng.normal(size=3), rng.uniform(0.2, 0.5, size=3))
    settings = {"partition": "uniform", "budget": 8, "unroll_steps": 4, "lower_slope": "adaptive"}
    chunked = LPReach(**settings, chunk=chunk).reach(system, controller, x0set)
    whole = LPReach(**settings, chunk=1000).reach(system, controller, x0set)
    for _, a, b in zip(range(6), chunked, whole, strict=False):  # the first six steps of two endless reaches
        assert len(a) == len(b) == 8
        np.testing.assert_allclose(a.centers, b.centers, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            np.abs(a.generator_batch).sum(-1), np.abs(b.generator_batch).sum(-1), rtol=1e-12, atol=1e-12
        )
