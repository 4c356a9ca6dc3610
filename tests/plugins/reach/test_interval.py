"""The interval backend's own properties (its soundness against simulation: tests/contract/test_reach.py)."""

import numpy as np

from nnltl.problem.layers import interval_network
from nnltl.sets import Box
from nnltl_plugins.reach.interval import IntervalReach
from tests.helpers import random_controller


def test_network_bounds_contain_sampled_outputs(rng):
    controller = random_controller(rng, 3, 2, hidden=(16, 16))
    box = Box([-1, 0, 2], [1, 0.5, 3])
    lo, hi = interval_network(controller.layers(), box.lo, box.hi)
    u = controller(box.sample(5000, rng))
    assert np.all(u >= lo) and np.all(u <= hi)


def test_reach_sets_of_a_saturated_controller_are_exact_translations():
    import torch

    from nnltl.problem.network import NNController, relu_mlp
    from nnltl.problem.plant import single_integrator

    module = relu_mlp([2, 1, 2])
    with torch.no_grad():
        module[0].weight.zero_()
        module[0].bias.fill_(1.0)
        module[2].weight.fill_(5.0)
        module[2].bias.zero_()  # u = 5 -> clipped to 1
    system = single_integrator(2, 0.5, 1.0)
    sets = IntervalReach(0.0, 0.0).reach(system, NNController("xi1", module), Box([0, 0], [1, 1]))
    R1, R2 = next(sets), next(sets)
    assert np.allclose(R1.lo, [0.5, 0.5]) and np.allclose(R2.hi, [2.0, 2.0])


def test_time_varying_system_uses_absolute_time(rng):
    from nnltl.problem.plant import LinearSystem

    A = np.stack([np.eye(2) * (1 + 0.1 * k) for k in range(10)])
    system = LinearSystem.create(A, np.ones((2, 1)), [-1], [1])
    controller = random_controller(rng, 2, 1)
    x0_set = Box([0, 0], [0.2, 0.2])
    traj = system.simulate(controller, x0_set.sample(500, rng), 3, t0=4)
    sets = IntervalReach().reach(system, controller, x0_set, t0=4)
    for t in range(1, 4):
        assert next(sets).contains_points(traj[t]).all()
