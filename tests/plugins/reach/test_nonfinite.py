"""Every backend refuses NaN/Inf (weights, system data, bounds) with ReachFailure, never a set."""

import dataclasses

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.reach.backend import ReachFailure
from nnltl.sets import Box, Ellipsoid
from nnltl_plugins.reach.crown import Crown, controller_bounds
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.reach.sdp_network import LiftedNetwork, chord
from nnltl_plugins.reach.symbolic import ZonotopeBatch, step
from tests.helpers import published_sdp, random_controller

BACKENDS = {
    "interval": IntervalReach,
    "lp": LPReach,
    "lp-adaptive-box": lambda: LPReach(partition="adaptive", output="box"),
    "sdp": published_sdp,
    "sdp-interval-unscaled": lambda: published_sdp(bounds="interval", scaling="none"),
    "sdp-ellipsoid": lambda: published_sdp(output="ellipsoid"),
}
X0 = Box([0.5, 0.5], [1.0, 1.0])


def planar() -> LinearSystem:
    return LinearSystem.create(np.eye(2), 0.25 * np.eye(2), [-1, -1], [1, 1])


def poisoned(rng, value: float, layer: int = 2) -> NNController:
    """A 2-8-8-2 controller with one weight of Linear layer `layer` (1-based) set to value, built in memory."""
    c = random_controller(rng, 2, 2, hidden=(8, 8))
    layers = [(W.copy(), b, relu) for W, b, relu in c.affine_layers()]
    layers[layer - 1][0][0, 0] = value
    return NNController(c.name, layers)


@pytest.mark.parametrize("name", BACKENDS)
@pytest.mark.parametrize("value, layer", [(np.nan, 2), (np.inf, 1), (-np.inf, 3)])
def test_a_non_finite_controller_gives_reach_failure(rng, name, value, layer):
    sets = BACKENDS[name]().reach(planar(), poisoned(rng, value, layer), X0)
    with pytest.raises(ReachFailure, match=rf"controller xi1 has non-finite weights or biases: layer {layer} "):
        next(sets)


def bypassing_checks(**fields) -> LinearSystem:
    """planar() with some fields replaced past LinearSystem.create's own checks (which refuse NaN): a backend
    must still refuse what a system built another way holds."""
    return dataclasses.replace(planar(), **{k: np.asarray(v, dtype=float) for k, v in fields.items()})


@pytest.mark.parametrize("fields", [{"c": [0.0, np.nan]}, {"u_lo": [-1, np.nan]}])
def test_create_refuses_nan(fields):
    with pytest.raises(ConfigError, match="no NaN"):
        LinearSystem.create(np.eye(2), 0.25 * np.eye(2), fields.get("u_lo", [-1, -1]), [1, 1], c=fields.get("c"))


@pytest.mark.parametrize("name", BACKENDS)
def test_nan_in_the_dynamics_gives_reach_failure(rng, name):
    system = bypassing_checks(c=[[0.0, np.nan]])
    with pytest.raises(ReachFailure, match="not finite"):
        next(BACKENDS[name]().reach(system, random_controller(rng, 2, 2), X0))


@pytest.mark.parametrize("name", BACKENDS)
def test_a_nan_input_limit_is_not_taken_for_no_limit(rng, name):
    system = bypassing_checks(u_lo=[-1, np.nan])
    with pytest.raises(ReachFailure, match=r"NaN|not finite"):
        next(BACKENDS[name]().reach(system, random_controller(rng, 2, 2), X0))


def test_sdp_neuron_classification_refuses_nan_bounds(rng):
    """NaN bounds pass neither the active nor the unstable test: they must not be read as an inactive ReLU."""
    net = LiftedNetwork.build(random_controller(rng, 2, 2, hidden=(4,)), -np.ones(2), np.ones(2))
    p_lo, p_hi = -np.ones(net.n_neurons), np.ones(net.n_neurons)
    p_lo[1] = np.nan
    with pytest.raises(ReachFailure, match="pre-activation bounds are not finite"):
        net.reduce(p_lo, p_hi)
    with pytest.raises(ReachFailure, match="pre-activation bounds are not finite"):
        chord(p_lo, p_hi)


@pytest.mark.parametrize("method", ["interval", "lp"])
def test_sdp_pre_activation_bounds_of_a_nan_network_are_refused(rng, method):
    net = LiftedNetwork.build(poisoned(rng, np.nan), -np.ones(2), np.ones(2))
    with pytest.raises(ReachFailure, match="not finite"):
        net.neuron_bounds(X0.lo, X0.hi, method)


def test_crown_and_the_zonotope_step_refuse_a_nan_network(rng):
    layers = poisoned(rng, np.nan, layer=1).layers()
    inputs = (X0.center[None], np.diag(X0.radius)[None], np.zeros((1, 2, 0)), np.zeros((1, 1, 0)))
    with pytest.raises(ReachFailure, match="CROWN pre-activation bounds are not finite"):
        Crown(layers, *inputs).add_layer_bounds()
    with pytest.raises(ReachFailure, match="CROWN pre-activation bounds are not finite"):
        controller_bounds(layers, -np.ones(2), np.ones(2), inputs, "parallel")
    with pytest.raises(ReachFailure, match="not finite"):
        step(ZonotopeBatch.zonotopes(*inputs[:2]), layers, planar(), 0, "parallel", (0.0, 0.0))


def test_an_ellipsoid_input_with_a_nan_controller_gives_reach_failure(rng):
    x0 = Ellipsoid([0.75, 0.75], 0.05 * np.eye(2))
    for make in BACKENDS.values():
        backend = make()
        if isinstance(x0, backend.input_types):
            with pytest.raises(ReachFailure, match="non-finite"):
                next(backend.reach(planar(), poisoned(rng, np.nan), x0))
