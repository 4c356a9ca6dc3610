"""The CROWN/zonotope backend against simulation: random networks, systems and initial sets."""

from itertools import islice

import numpy as np
import pytest
import torch

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import LinearSystem
from nnltl.reach import partition as part
from nnltl.sets import Box, Ellipsoid, Polytope, Zonotope, ZonotopeUnion
from nnltl.sets.polytope import template_directions
from nnltl_plugins.reach.crown import controller_bounds
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import INITIAL_SET_TYPES, initial_set, random_controller, random_system

SETTINGS = [
    {"partition": "none"},
    {"partition": "none", "lower_slope": "adaptive", "max_generators": 4},
    {"partition": "uniform", "budget": 8},
    {"partition": "adaptive", "budget": 12, "tolerance": 0.0, "guide_samples": 50},
    {"partition": "uniform", "budget": 4, "output": "box"},
    {"partition": "uniform", "budget": 4, "output": "polytope"},
]


def random_initial_set(rng, n):
    return initial_set(INITIAL_SET_TYPES[rng.integers(len(INITIAL_SET_TYPES))], rng, n)


def assert_sound(backend, system, controller, x0set, steps, rng, t0=0):
    x0 = x0set.sample(1500, rng)
    traj = system.simulate(controller, x0, steps, t0)
    sets = list(islice(backend.reach(system, controller, x0set, t0), steps))
    for k, s in enumerate(sets):
        inside = s.contains_points(traj[k + 1])
        assert inside.all(), f"step {k + 1}: {np.sum(~inside)} simulated states outside {s}"
    return sets, traj


def assert_sound_on_a_random_loop(settings: dict, seed: int) -> None:
    """assert_sound for lp with these settings on a random system, ReLU controller and initial set of the seed."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    system = random_system(rng, n, m)
    controller = random_controller(rng, n, m, hidden=(int(rng.integers(3, 9)),) * int(rng.integers(1, 3)))
    assert_sound(LPReach(**settings), system, controller, random_initial_set(rng, n), 6, rng)


@pytest.mark.parametrize("settings", SETTINGS)
@pytest.mark.parametrize("seed", range(8))
def test_every_simulated_state_is_inside_every_set(settings, seed):
    assert_sound_on_a_random_loop(settings, seed)


def test_crown_bounds_enclose_the_clipped_network(rng):
    """x = c + G xi + M z, xi in the box, z in the triangle conv(V): every output between the affine bounds."""
    controller = random_controller(rng, 3, 2, hidden=(10, 6))
    c = rng.normal(size=(5, 3))
    G = 0.5 * rng.normal(size=(5, 3, 4))
    M = 0.5 * rng.normal(size=(5, 3, 2))
    V = rng.normal(size=(5, 3, 2))
    u_lo, u_hi = np.array([-0.3, -np.inf]), np.array([0.2, np.inf])
    for slope in ("parallel", "adaptive"):
        bnd = controller_bounds(controller.layers(), u_lo, u_hi, (c, G, M, V), slope)
        xi = rng.uniform(-1, 1, size=(2000, 4))
        xi[:500] = np.sign(xi[:500])
        weights = rng.dirichlet(np.ones(3), size=2000)
        for p in range(5):
            z = weights @ V[p]
            u = np.clip(controller(c[p] + xi @ G[p].T + z @ M[p].T), u_lo, u_hi)
            lower = xi @ bnd.lower_A[p].T + z @ bnd.lower_Z[p].T + bnd.lower_b[p]
            upper = xi @ bnd.upper_A[p].T + z @ bnd.upper_Z[p].T + bnd.upper_b[p]
            assert np.all(u >= lower - 1e-12) and np.all(u <= upper + 1e-12)
        lo, hi = bnd.concrete()
        assert np.all(lo <= hi)


def test_sets_are_tight_enough_that_a_shrunk_set_fails(rng):
    """The soundness check has teeth: the sets touch the simulated states, so shrinking them by 2% loses some."""
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(6,))
    sets, traj = assert_sound(
        LPReach(partition="uniform", budget=16), system, controller, Box([0, 0], [0.4, 0.4]), 4, rng
    )
    lo, hi = sets[-1].bounds()
    mid, rad = (lo + hi) / 2, (hi - lo) / 2
    shrunk = Box(mid - 0.98 * rad, mid + 0.98 * rad)
    assert not shrunk.contains_points(traj[-1]).all()


def test_linear_feedback_is_propagated_exactly(rng):
    """An unsaturated linear controller makes the closed loop linear: the zonotope is the exact reach set."""
    module = relu_mlp([2, 2, 1])
    with torch.no_grad():  # u = relu(k x + 5) - 5 = k x for k x > -5
        module[0].weight.copy_(torch.tensor([[-0.3, -0.8], [0.0, 0.0]]))
        module[0].bias.copy_(torch.tensor([5.0, 0.0]))
        module[2].weight.copy_(torch.tensor([[1.0, 0.0]]))
        module[2].bias.copy_(torch.tensor([-5.0]))
    controller = NNController("lin", module)
    system = LinearSystem.create([[1, 1], [0, 1]], [[0.5], [1]], [-10], [10])
    x0 = Box([0.9, -0.1], [1.1, 0.1])
    z = next(LPReach(partition="none").reach(system, controller, x0))
    K = controller.affine_layers()[0][0][:1]
    closed = np.array([[1, 1], [0, 1]]) + np.array([[0.5], [1]]) @ K
    z0 = Zonotope.from_set(x0)
    exact = Zonotope(closed @ z0.center, closed @ z0.generators)  # the exact image of X0 under the closed loop
    d = rng.normal(size=(50, 2))
    np.testing.assert_allclose(z.support(d), exact.support(d), atol=1e-8)


def test_time_varying_system_from_t0(rng):
    A = np.stack([np.eye(2) + 0.1 * k * np.array([[0, 1], [0, 0]]) for k in range(10)])
    system = LinearSystem.create(A, [[0.3], [1.0]], [-1], [1], c=[0.05, 0.0])
    controller = random_controller(rng, 2, 1)
    assert_sound(LPReach(partition="uniform", budget=4), system, controller, Box([0, 0], [0.5, 0.5]), 5, rng, t0=3)


def test_partitions_yield_a_union_and_tighten_the_sets(rng):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(8, 8), scale=2.0)
    x0 = Box([-1, -1], [1, 1])
    one = list(islice(LPReach(partition="none").reach(system, controller, x0), 4))
    many = list(islice(LPReach(partition="uniform", budget=32).reach(system, controller, x0), 4))
    assert isinstance(many[-1], ZonotopeUnion) and len(many[-1]) == 32
    widths = lambda s: np.subtract(*s.bounds()[::-1])  # noqa: E731
    assert np.all(widths(many[-1]) <= widths(one[-1]) + 1e-9) and np.any(widths(many[-1]) < widths(one[-1]))


def test_split_dims_restrict_the_cuts_and_pieces_tile_the_parent(rng):
    G0 = np.array([[0.5, 0.0, 0.0], [0.0, 0.5, 0.1], [0.0, 0.0, 0.5]])
    W1, b1 = rng.normal(size=(4, 3)), rng.normal(size=4)
    mask = part.eligible(G0, [2])
    cells = part.uniform_cells(part.scores(np.zeros((1, 3)), G0[None], W1, b1, mask)[0], 8)
    assert cells.tolist() == [1, 1, 8]
    centers, Gs = part.grid(np.zeros(3), G0, cells)
    pieces = [Zonotope(c, G) for c, G in zip(centers, Gs, strict=True)]
    parent = Zonotope(np.zeros(3), G0)
    pts = parent.sample(3000, rng)
    assert np.all(np.sum([p.contains_points(pts) for p in pieces], axis=0) >= 1)  # the pieces cover the parent
    assert all(np.all(parent.contains_points(p.sample(200, rng))) for p in pieces)  # and lie in it
    c2, G2 = part.bisect(centers[:2], Gs[:2], np.array([0, 2]))
    assert len(c2) == 4 and np.allclose(Gs[0][:, 0] / 2, G2[0][:, 0]) and np.allclose(G2[1][:, 2], Gs[1][:, 2] / 2)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"partition": "grid"}, "reach.partition"),
        ({"lower_slope": "zero"}, "reach.lower_slope"),
        ({"budget": 0}, "positive"),
        ({"tolerance": -1}, "tolerance"),
    ],
)
def test_bad_settings_are_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        LPReach(**kwargs)


def test_too_small_generator_budget_and_bad_split_dims(rng):
    system, controller = random_system(rng, 3, 1), random_controller(rng, 3, 1)
    with pytest.raises(ConfigError, match="max_generators"):
        next(LPReach(max_generators=2).reach(system, controller, Box([0] * 3, [1] * 3)))
    with pytest.raises(ConfigError, match="split_dims"):
        next(LPReach(split_dims=[5]).reach(system, controller, Box([0] * 3, [1] * 3)))


@pytest.mark.parametrize("partition", ["none", "uniform", "adaptive"])
def test_polytope_input_is_bounded_exactly_and_beats_its_bounding_box(rng, partition):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(8,))
    triangle = Polytope([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]], [0.0, 0.0, 0.6])
    backend = LPReach(partition=partition, budget=8, tolerance=0.0, guide_samples=100)
    sets, _ = assert_sound(backend, system, controller, triangle, 4, rng)
    assert all(isinstance(s, Polytope) for s in sets)
    as_box = LPReach(partition=partition, budget=8, tolerance=0.0, guide_samples=100, output="polytope")
    from_box = list(islice(as_box.reach(system, controller, triangle.bounding_box()), 4))
    d = template_directions(2, "octagon")  # the facets of both templates
    assert np.all(sets[-1].support(d) <= from_box[-1].support(d) + 1e-6)
    assert np.any(sets[-1].support(d) < from_box[-1].support(d) - 1e-3)


@pytest.mark.parametrize("partition", ["none", "uniform", "adaptive"])
def test_a_reach_set_is_a_valid_initial_set_for_the_next_edge(rng, partition):
    """The verifier chains edges: R_H of one controller is X0 of the next, here a union of zonotopes."""
    system = random_system(rng, 2, 1)
    first, second = random_controller(rng, 2, 1), random_controller(rng, 2, 1)
    backend = LPReach(partition=partition, budget=8, guide_samples=100)
    x0 = Box([0, 0], [0.5, 0.5])
    r3 = list(islice(LPReach(partition="uniform", budget=4).reach(system, first, x0), 3))[-1]
    assert isinstance(r3, ZonotopeUnion)
    states = system.simulate(first, x0.sample(1500, rng), 3)[-1]
    traj = system.simulate(second, states, 4, t0=3)
    sets = list(islice(backend.reach(system, second, r3, t0=3), 4))
    for k, s in enumerate(sets):
        assert s.contains_points(traj[k + 1]).all()


def test_an_initial_set_of_many_generators_is_partitioned(rng):
    """More generators than numpy's 32 mesh axes (a chained reach set of order 50): only cut ones are meshed."""
    system, controller = random_system(rng, 3, 2), random_controller(rng, 3, 2)
    x0 = Zonotope(rng.normal(size=3), 0.02 * rng.normal(size=(3, 40)))
    sets, _ = assert_sound(LPReach(partition="uniform", budget=8, max_generators=50), system, controller, x0, 4, rng)
    assert isinstance(sets[0], ZonotopeUnion) and len(sets[0].pieces) > 1


def test_cells_per_dim_give_each_generator_its_dims_count():
    G0 = np.array([[0.0, 0.3, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.2]])  # generators along dims 1, 0, 2
    assert part.cells_per_dim(G0, [5, 2, 3]).tolist() == [2, 5, 3]
    for bad in ([5, 2], [5, 0, 3], [1, 1, -2]):
        with pytest.raises(ConfigError, match=r"reach\.cells must be 3 positive integers"):
            part.cells_per_dim(G0, bad)


def _tilted_ellipsoid(rng, n: int) -> Ellipsoid:
    M = rng.normal(size=(n, n))
    return Ellipsoid(rng.normal(size=n), M @ M.T + 0.1 * np.eye(n))


@pytest.mark.parametrize("square", [True, False])
def test_cells_missing_an_ellipsoid_are_dropped_and_the_rest_cover_it(rng, square):
    e = _tilted_ellipsoid(rng, 3)
    # the principal-axes box, or a sheared square enclosing zonotope: L (I + S) with |(I + S)^-1| <= 1 in xi
    G = e.factor if square else e.factor @ np.array([[1.0, 0.4, 0.0], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]]) * 2.0
    radius = part.ball_radius(e, G)
    cells = np.array([6, 5, 4])
    keep = part.meets_ball(cells, radius)
    assert 0 < keep.sum() < keep.size  # some cells miss the ellipsoid, not all
    centers, Gs = part.grid(e.center, G, cells)
    surface = rng.normal(size=(4000, 3))
    points = np.vstack(
        [e.sample(4000, rng), e.center + (surface / np.linalg.norm(surface, axis=1, keepdims=True)) @ e.factor.T]
    )
    kept = [Zonotope(c, g) for c, g in zip(centers[keep], Gs[keep], strict=True)]
    assert np.all(np.any([z.contains_points(points) for z in kept], axis=0))  # the kept cells cover the ellipsoid
    for c, g in zip(centers[~keep], Gs[~keep], strict=True):  # and a dropped cell holds none of its points
        assert not np.any(e.contains_points(Zonotope(c, g).sample(300, rng)))
    assert part.ball_radius(e, np.hstack([G, G[:, :1]])) is None  # more generators than dims: no ball in xi


def test_lp_cells_fix_the_grid_drop_cells_outside_an_ellipsoid_and_stay_sound(rng):
    system, controller = random_system(rng, 3, 2), random_controller(rng, 3, 2, hidden=(8, 8))
    x0set = _tilted_ellipsoid(rng, 3)
    backend = LPReach(cells=[6, 5, 6], ellipsoid_generators=3, budget=2)
    sets, _ = assert_sound(backend, system, controller, x0set, 5, rng)
    # of the 6 x 5 x 6 cells of the principal-axes box, only the 8 corners miss the ellipsoid (in xi, the unit
    # ball: a corner's nearest point is at |(2/3, 3/5, 2/3)| > 1, its neighbours' at |(2/3, 3/5, 1/3)| < 1)
    assert isinstance(sets[0], ZonotopeUnion) and len(sets[0]) == 180 - 8
    assert backend.refined() is None  # a fixed grid has no larger budget to retry with
    assert backend.settings()["cells"] == [6, 5, 6]
    box = Box(x0set.center - 1, x0set.center + 1)
    assert len(next(LPReach(cells=[6, 5, 6]).reach(system, controller, box))) == 180  # a box keeps every cell


def test_cells_need_the_uniform_partition():
    with pytest.raises(ConfigError, match=r"reach\.cells needs reach\.partition uniform"):
        LPReach(partition="none", cells=[2, 2])


def test_cells_bound_the_pieces_of_a_many_generator_x0_and_leave_a_union_to_the_budget(rng):
    system, controller = random_system(rng, 3, 1), random_controller(rng, 3, 1)
    G = 0.2 * rng.normal(size=(3, 40))
    assert part.cells_per_dim(G, [3, 2, 2]).prod() <= 12  # one generator cut per dim, not every generator
    assert len(next(LPReach(cells=[3, 2, 2]).reach(system, controller, Zonotope(np.zeros(3), G)))) <= 12
    union = ZonotopeUnion(np.zeros((2, 3)), np.stack([G, G[:, ::-1]]))  # an earlier edge's set
    assert len(next(LPReach(cells=[3, 2, 2], budget=4).reach(system, controller, union))) <= 4


def test_the_budget_grid_of_an_ellipsoid_drops_the_cells_missing_it_and_stays_sound(rng):
    system, controller = random_system(rng, 3, 2), random_controller(rng, 3, 2, hidden=(8, 8))
    x0set = _tilted_ellipsoid(rng, 3)
    sets, _ = assert_sound(LPReach(budget=512, ellipsoid_generators=3), system, controller, x0set, 5, rng)
    assert len(sets[0]) < 512  # a grid of 512 cells of the principal-axes box has cells that miss the ellipsoid


@pytest.mark.parametrize(
    "setting, key",
    [
        ({"budget": 10**9}, "reach.budget"),
        ({"time_budget": 10**9}, "reach.time_budget"),
        ({"refine_max_budget": 10**12}, "reach.refine_max_budget"),
        ({"cells": [100000, 100000]}, "the product of reach.cells"),
    ],
)
def test_a_count_of_pieces_that_cannot_fit_in_memory_is_refused_before_any_step(rng, setting, key):
    """Before: numpy's MemoryError from the grid of X0 (exit 4); now a ConfigError naming the key and the limit."""
    system = random_system(rng, 2, 1)
    backend = LPReach(**setting)
    with pytest.raises(
        ConfigError,
        match=rf"^{key}=\d+ needs about .* \(1632 bytes per piece of X0\), more than the .* this "
        r"machine allows: at most \d+$",
    ):
        next(backend.reach(system, random_controller(rng, 2, 1), Box([0, 0], [1, 1])))
    LPReach(budget=16).check_input(Box([0, 0], [1, 1]))  # the default fits
