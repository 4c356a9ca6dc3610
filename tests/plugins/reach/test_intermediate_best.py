"""lp's intermediate="best": CROWN's pre-activation bounds intersected over several lower slopes stay sound.
Up to the second layer they are never looser than CROWN's; deeper, CROWN's 0/1 slope choice follows the
(different) earlier bounds, so only soundness is guaranteed there."""

import re
from itertools import islice

import numpy as np
import pytest
import torch

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import make_system
from nnltl.sets import Box
from nnltl_plugins.reach.crown import Crown
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import pre_activations, random_layers


@pytest.mark.parametrize("seed", range(5))
def test_best_intermediate_bounds_are_sound(seed):
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 16, 16, 16, 2])
    c, G = rng.normal(size=(2, 3)), rng.normal(size=(2, 3, 3))
    inputs = (c, G, np.zeros((2, 3, 0)), np.zeros((2, 1, 0)))
    plain, best = Crown(layers, *inputs), Crown(layers, *inputs, intermediate="best")
    xi = rng.uniform(-1, 1, size=(4000, 3))
    for k in range(len(layers)):
        lo, hi = plain.add_layer_bounds()
        b_lo, b_hi = best.add_layer_bounds()
        if k <= 1:  # same earlier bounds: the intersection includes CROWN's own
            assert np.all(b_lo >= lo - 1e-9) and np.all(b_hi <= hi + 1e-9)  # each bound carries its own 1e-12 slack
        for p in range(2):
            pre = pre_activations(layers, c[p] + xi @ G[p].T)[k]
            assert np.all(pre >= b_lo[p] - 1e-9) and np.all(pre <= b_hi[p] + 1e-9)


def test_lp_with_best_intermediate_is_sound_on_a_closed_loop():
    torch.manual_seed(0)
    controller = NNController("deep", relu_mlp([2, 12, 12, 12, 1]).double())
    system = make_system(A=[[1.0, 0.1], [0.0, 1.0]], B=[[0.005], [0.1]], u_lo=[-1.0], u_hi=[1.0])
    x0 = Box([0.9, -0.1], [1.1, 0.1])
    backend = LPReach(intermediate="best", budget=4)
    assert backend.settings()["intermediate"] == "best"
    traj = system.simulate(controller, x0.sample(2000, np.random.default_rng(1)), 20)
    for k, s in enumerate(islice(backend.reach(system, controller, x0), 20)):
        assert s.contains_points(traj[k + 1]).all()


def test_unknown_intermediate_is_a_config_error():
    with pytest.raises(ConfigError, match=re.escape("reach.intermediate")):
        LPReach(intermediate="alpha")
