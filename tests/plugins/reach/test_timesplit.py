"""lp's branching in time: reach.time_splits (bound each piece on its 2^k halves, merge back to one affine bound)
and reach.time_budget (bisect the widest pieces before a step and keep both halves). Sound: every sampled output
of the clipped network lies between the merged bounds, every simulated state in every set."""

from itertools import islice

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl_plugins.reach.crown import Alpha, controller_bounds
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.reach.symbolic import width_objective
from nnltl_plugins.reach.timesplit import children, split_controller_bounds
from tests.helpers import assert_clipped_bounds_enclose, random_controller, random_layers, random_system
from tests.plugins.reach.test_lp import assert_sound_on_a_random_loop


def test_children_cover_the_piece_exactly():
    rng = np.random.default_rng(0)
    c, G = rng.normal(size=(3, 3)), rng.normal(size=(3, 3, 5))
    W1, b1 = rng.normal(size=(8, 3)), rng.normal(size=8)
    cc, Gc, which, signs = children(c, G, 2, W1, b1)
    assert len(signs) == 4 and len(cc) == 12
    xi = rng.uniform(-1, 1, size=(500, 5))
    for p in range(3):
        x = c[p] + xi @ G[p].T
        # the child holding xi: sign of each split coordinate; its own coordinates 2 xi_j - sign
        s = np.where(xi[:, which[p]] >= 0, 1.0, -1.0)
        h = np.array([np.flatnonzero((signs == row).all(axis=1))[0] for row in s])
        own = xi.copy()
        own[:, which[p]] = 2 * xi[:, which[p]] - s
        assert np.all(np.abs(own) <= 1 + 1e-12)
        back = cc[h * 3 + p] + np.einsum("snq,sq->sn", Gc[h * 3 + p], own)
        assert np.allclose(back, x)


@pytest.mark.parametrize("splits", [1, 2, 3])
@pytest.mark.parametrize("seed", range(6))
def test_merged_bounds_enclose_the_clipped_network(splits, seed):
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 10, 10, 2])
    P, q = 3, 4
    c, G = rng.normal(size=(P, 3)), rng.normal(size=(P, 3, q))
    M, V = 0.5 * rng.normal(size=(P, 3, 2)), rng.normal(size=(P, 3, 2))
    u_lo, u_hi = np.array([-1.0, -np.inf]), np.array([1.5, np.inf])
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    for alpha, objective_for in (
        (None, None),
        (Alpha(8, 0.3, "clip"), lambda G_, V_: width_objective(A, B, G_, V_, "width")),
    ):
        bnd = split_controller_bounds(
            layers, u_lo, u_hi, (c, G, M, V), "parallel", "adaptive", alpha, objective_for, splits
        )
        assert_clipped_bounds_enclose(layers, bnd, (c, G, M, V), u_lo, u_hi, rng)


def test_merged_gap_is_never_above_the_unsplit_one():
    """On random networks the merged gap is at most the unsplit bound's (a candidate) and somewhere well below it."""
    gap = lambda b: b.upper_b - b.lower_b + np.abs(b.upper_A - b.lower_A).sum(-1)  # noqa: E731
    rng = np.random.default_rng(5)
    gain = 0.0
    for _ in range(5):
        net = random_layers(rng, [2, 8, 8, 2])
        inp = (rng.normal(size=(3, 2)), rng.normal(size=(3, 2, 3)), np.zeros((3, 2, 0)), np.zeros((3, 1, 0)))
        lim = (-2 * np.ones(2), 2 * np.ones(2))
        merged = gap(split_controller_bounds(net, *lim, inp, "parallel", "adaptive", None, None, 2))
        plain = gap(controller_bounds(net, *lim, inp, "parallel"))
        assert np.all(merged <= plain + 1e-9)
        gain = max(gain, float(np.max(1 - merged / plain)))
    assert gain > 0.1


SETTINGS = [
    {"partition": "none", "time_splits": 2},
    {"partition": "uniform", "budget": 2, "time_splits": 1, "alpha_steps": 5},
    {"partition": "none", "time_budget": 8},
    {"partition": "uniform", "budget": 2, "time_budget": 6, "time_splits": 1, "output": "box"},
    {"partition": "uniform", "budget": 2, "time_budget": 8, "output": "polytope"},
]


@pytest.mark.parametrize("settings", SETTINGS)
@pytest.mark.parametrize("seed", range(5))
def test_every_simulated_state_is_inside_every_set(settings, seed):
    assert_sound_on_a_random_loop(settings, seed)


def test_time_budget_caps_the_pieces():
    rng = np.random.default_rng(2)
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(6,))
    from nnltl.sets import Box

    sets = list(islice(LPReach(partition="none", time_budget=5).reach(system, controller, Box([-1, -1], [1, 1])), 6))
    pieces = [len(getattr(s, "centers", [None])) for s in sets]
    assert pieces[0] == 2 and max(pieces) == 5


def test_bad_time_settings_are_config_errors():
    with pytest.raises(ConfigError, match="time_splits"):
        LPReach(time_splits=9)
    with pytest.raises(ConfigError, match="time_budget"):
        LPReach(time_budget=-1)
    with pytest.raises(ConfigError, match="time_budget"):
        LPReach(partition="adaptive", time_budget=8)
