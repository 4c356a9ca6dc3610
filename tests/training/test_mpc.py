"""The MPC expert: input box, velocity bounds, convergence to the target, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.plant import quadrotor
from nnltl.training.closed_loop import rollout
from nnltl.training.mpc import MPCExpert, MPCSettings

TARGET = np.array([2.1, 3.0, 1.5, 0.0, 0.0, 0.0])
SETTINGS = MPCSettings(horizon=20, q=(1, 1, 1, 0.5, 0.5, 0.5), r=(1, 1, 0.1), v_max=1.0)


@pytest.fixture(scope="module")
def expert_and_paths():
    system = quadrotor()
    expert = MPCExpert(system, TARGET, SETTINGS)
    rng = np.random.default_rng(1)
    x0 = np.hstack([rng.uniform([-0.5, -0.5, -0.5], [4.5, 4.5, 4.0], (12, 3)), rng.uniform(-0.3, 0.3, (12, 3))])
    raw = []

    def policy(X: np.ndarray) -> np.ndarray:
        U = np.stack([expert(x) for x in X])
        raw.append(U)
        return U

    return system, expert, rollout(system, policy, x0, 60), np.concatenate(raw)


def test_inputs_stay_in_the_box(expert_and_paths):
    system, _, _, U = expert_and_paths
    assert np.all(system.u_lo <= U) and np.all(system.u_hi >= U)
    assert np.isclose(U[:, :2].max(), np.tan(np.pi / 9))  # the tilt saturates on the way


def test_velocities_respect_the_bound(expert_and_paths):
    _, _, traj, _ = expert_and_paths
    assert np.abs(traj[:, :, 3:]).max() <= SETTINGS.v_max + 1e-4


def test_drives_to_rest_at_the_target(expert_and_paths):
    _, _, traj, _ = expert_and_paths
    assert np.abs(traj[-1] - TARGET).max() < 0.05


def test_holds_the_target_with_the_equilibrium_input(expert_and_paths):
    _, expert, _, _ = expert_and_paths
    np.testing.assert_allclose(expert(TARGET), [0.0, 0.0, 9.8], atol=1e-5)


def test_too_fast_initial_state_is_a_config_error(expert_and_paths):
    _, expert, _, _ = expert_and_paths
    with pytest.raises(ConfigError, match="v_max"):
        expert(TARGET + np.array([0, 0, 0, 1.5, 0, 0]))


def test_malformed_settings_are_config_errors():
    with pytest.raises(ConfigError, match=r"mpc\.q"):
        MPCExpert(quadrotor(), TARGET, MPCSettings(20, (1, 1, 1), (1, 1, 0.1), 1.0))
    with pytest.raises(ConfigError, match="outside the input box"):
        MPCExpert(quadrotor(thrust_max=5.0), TARGET, SETTINGS)
