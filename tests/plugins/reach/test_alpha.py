"""lp's alpha-CROWN (reach.alpha_steps > 0): lower slopes optimised by projected gradient. Every slope in [0, 1] is a
valid relaxation, so each optimised bound must still enclose every sampled output; the analytic gradient matches
finite differences; and the optimised bound is never looser (by its objective) than the start."""

from itertools import islice

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.plant import make_system
from nnltl_plugins.reach.crown import Alpha, Crown, _path, _path_gradient, _relaxation, controller_bounds
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.reach.symbolic import width_objective
from tests.helpers import assert_clipped_bounds_enclose, forward, random_controller, random_layers, random_system


@pytest.mark.parametrize("layers_opt", ["output", "clip", "all"])
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("hidden", [{"name": "relu"}, {"name": "leaky_relu", "alpha": 0.2}])
def test_alpha_bounds_enclose_the_clipped_network(layers_opt, seed, hidden):
    """x = c + G xi + M z over a zonotope-and-polytope input: every clipped output between the optimised affine bounds
    (leaky ReLUs: slopes kept in [alpha, 1])."""
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 12, 12, 10, 2], **hidden)
    P, q = 3, 4
    c, G = rng.normal(size=(P, 3)), rng.normal(size=(P, 3, q))
    M, V = 0.5 * rng.normal(size=(P, 3, 2)), rng.normal(size=(P, 3, 2))
    u_lo, u_hi = np.array([-1.0, -np.inf]), np.array([1.5, np.inf])
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    for objective in (None, width_objective(A, B, G, V, "width"), width_objective(A, B, G, V, "gap")):
        bnd = controller_bounds(
            layers, u_lo, u_hi, (c, G, M, V), "parallel", alpha=Alpha(15, 0.3, layers_opt), objective=objective
        )
        assert_clipped_bounds_enclose(layers, bnd, (c, G, M, V), u_lo, u_hi, rng)


@pytest.mark.parametrize("seed", range(4))
def test_alpha_intermediate_bounds_are_sound_and_no_looser(seed):
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 16, 16, 16, 2])
    c, G = rng.normal(size=(2, 3)), rng.normal(size=(2, 3, 3))
    inputs = (c, G, np.zeros((2, 3, 0)), np.zeros((2, 1, 0)))
    plain, opt = Crown(layers, *inputs), Crown(layers, *inputs, alpha=Alpha(20, 0.3), alpha_from=1)
    xi = rng.uniform(-1, 1, size=(4000, 3))
    tighter = 0.0
    for k in range(len(layers)):
        lo, hi = plain.add_layer_bounds()
        a_lo, a_hi = opt.add_layer_bounds()
        if k <= 1:  # same earlier bounds: intersected with CROWN's own
            assert np.all(a_lo >= lo - 1e-9) and np.all(a_hi <= hi + 1e-9)
        tighter = max(tighter, float(np.max((hi - lo) - (a_hi - a_lo))))
        for p in range(2):
            pre = forward(layers[:k], c[p] + xi @ G[p].T) @ layers[k].W.T + layers[k].b
            assert np.all(pre >= a_lo[p] - 1e-9) and np.all(pre <= a_hi[p] + 1e-9)
    assert tighter > 1e-3  # the optimisation does something on these networks


def test_path_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    layers = random_layers(rng, [3, 8, 8, 8, 2])
    P = 2
    crown = Crown(layers, rng.normal(size=(P, 3)), rng.normal(size=(P, 3, 4)), np.zeros((P, 3, 0)), np.zeros((P, 1, 0)))
    for _ in range(len(layers) - 1):
        crown.add_layer_bounds()
    k = len(layers) - 1
    relax = [
        _relaxation(lo, hi, layer, "parallel") for (lo, hi), layer in zip(crown.bounds, crown.layers, strict=False)
    ]  # the bounded layers: all but the last
    C = np.broadcast_to(np.eye(2), (P, 2, 2))
    for upper in (True, False):
        slopes = [rng.uniform(0, 1, size=(P, 2, s.shape[1])) for _, _, s, _ in relax]
        gA, gb = rng.normal(size=(P, 2, 4)), rng.normal(size=(P, 2))

        def value(sl, upper=upper, gA=gA, gb=gb):
            v, bias, ws = _path(crown, k, C, relax, sl, upper)
            return (gA * (v @ crown.first_A)).sum() + (
                gb * (bias + np.einsum("poh,ph->po", v, crown.first_b))
            ).sum(), ws

        base, ws = value(slopes)
        grads = _path_gradient(crown, k, relax, slopes, upper, ws, gA, gb)
        for j in range(k):
            for _ in range(4):
                idx = tuple(int(rng.integers(s)) for s in slopes[j].shape)
                moved = [s.copy() for s in slopes]
                moved[j][idx] += 1e-6
                assert abs((value(moved)[0] - base) / 1e-6 - grads[j][idx]) < 1e-4 * (1 + abs(grads[j][idx]))


@pytest.mark.parametrize("seed", range(6))
def test_lp_with_alpha_is_sound_on_random_closed_loops(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    system = random_system(rng, n, m)
    controller = random_controller(rng, n, m, hidden=(8, 8))
    from tests.plugins.reach.test_lp import assert_sound, random_initial_set

    for layers_opt, objective in (("clip", "width"), ("all", "gap"), ("output", "concrete")):
        backend = LPReach(budget=4, alpha_steps=8, alpha_layers=layers_opt, alpha_objective=objective)
        assert_sound(backend, system, controller, random_initial_set(rng, n), 6, rng)


def test_alpha_is_tighter_on_a_deep_closed_loop():
    rng = np.random.default_rng(2)
    layers = random_layers(rng, [2, 16, 16, 16, 1])
    from nnltl.problem.network import NNController
    from nnltl.sets import Box

    controller = NNController("deep", layers)
    system = make_system(A=[[1.0, 0.1], [0.0, 1.0]], B=[[0.005], [0.1]], u_lo=[-1.0], u_hi=[1.0])
    x0 = Box([0.9, -0.1], [1.1, 0.1])
    traj = system.simulate(controller, x0.sample(2000, np.random.default_rng(1)), 10)
    widths = {}
    for steps in (0, 20):
        sets = list(islice(LPReach(partition="none", alpha_steps=steps).reach(system, controller, x0), 10))
        for k, s in enumerate(sets):
            assert s.contains_points(traj[k + 1]).all()
        lo, hi = sets[-1].bounds()
        widths[steps] = float(np.sum(hi - lo))
    # measured: 2.34 against 3.07 (plain CROWN's own sets reach 17.6; the controller-free and interval bounds
    # now cap them, InputBox)
    assert widths[20] < 0.85 * widths[0]


def test_bad_alpha_settings_are_config_errors():
    with pytest.raises(ConfigError, match="alpha_layers"):
        LPReach(alpha_layers="hidden")
    with pytest.raises(ConfigError, match="alpha_objective"):
        LPReach(alpha_objective="volume")
    with pytest.raises(ConfigError, match="alpha_steps"):
        LPReach(alpha_steps=-1)


def test_leaky_slopes_below_alpha_would_be_unsound_and_are_never_taken(monkeypatch):
    """The projection keeps a leaky ReLU's slopes in [alpha, 1]: projected onto [0, 1] instead (as for a ReLU),
    the optimised bounds of a leaky network miss sampled outputs."""
    from nnltl.problem.activations import LeakyReLU

    def run():
        rng = np.random.default_rng(3)
        layers = random_layers(rng, [3, 12, 12, 10, 2], "leaky_relu", alpha=0.5)
        c, G = rng.normal(size=(3, 3)), rng.normal(size=(3, 3, 4))
        inputs = (c, G, np.zeros((3, 3, 0)), np.zeros((3, 1, 0)))
        u_lo, u_hi = np.full(2, -np.inf), np.full(2, np.inf)
        bnd = controller_bounds(layers, u_lo, u_hi, inputs, "parallel", alpha=Alpha(30, 0.5, "all"))
        assert_clipped_bounds_enclose(layers, bnd, inputs, u_lo, u_hi, rng)

    run()
    original = LeakyReLU.__init__

    def broken(self, alpha=0.01):
        original(self, alpha)
        self.lower_slopes = (0.0, 1.0)

    monkeypatch.setattr(LeakyReLU, "__init__", broken)
    with pytest.raises(AssertionError):
        run()
