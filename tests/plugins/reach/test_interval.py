import numpy as np
import pytest

from nnltl.sets import Box, Ellipsoid
from nnltl.problem.layers import interval_network
from nnltl_plugins.reach.interval import IntervalReach
from tests.helpers import random_controller, random_system


@pytest.mark.parametrize("seed", range(12))
def test_every_sampled_trajectory_stays_in_the_reach_sets(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 5)), int(rng.integers(1, 3))
    system = random_system(rng, n, m)
    controller = random_controller(rng, n, m, hidden=(int(rng.integers(3, 10)),) * int(rng.integers(1, 3)))
    center = rng.standard_normal(n)
    if seed % 2:
        L = rng.standard_normal((n, n)) * 0.3
        x0_set = Ellipsoid(center, L @ L.T)
    else:
        x0_set = Box.from_center(center, rng.uniform(0.01, 0.5, size=n))
    steps = 6
    x0 = x0_set.sample(3000, rng)
    traj = system.simulate(controller, x0, steps)
    for t, R in zip(range(1, steps + 1), IntervalReach().reach(system, controller, x0_set)):
        assert R.contains_points(traj[t]).all(), f"step {t}: a trajectory leaves the reach set"


def test_network_bounds_contain_sampled_outputs(rng):
    controller = random_controller(rng, 3, 2, hidden=(16, 16))
    box = Box([-1, 0, 2], [1, 0.5, 3])
    lo, hi = interval_network(controller.layers(), box.lo, box.hi)
    u = controller(box.sample(5000, rng))
    assert np.all(u >= lo) and np.all(u <= hi)


def test_reach_sets_of_a_saturated_controller_are_exact_translations():
    from nnltl.problem.plant import single_integrator
    from nnltl.problem.network import NNController, relu_mlp
    import torch

    module = relu_mlp([2, 1, 2])
    with torch.no_grad():
        module[0].weight.zero_(); module[0].bias.fill_(1.0)
        module[2].weight.fill_(5.0); module[2].bias.zero_()  # u = 5 -> clipped to 1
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
