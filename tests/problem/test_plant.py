import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.plant import LinearSystem, check_compatible, quadrotor


def test_step_clips_the_input():
    s = LinearSystem.create(np.eye(2), np.eye(2), [-1, -1], [1, 1])
    x = s.step(np.zeros((1, 2)), np.array([[5.0, -0.5]]), 0)
    assert np.allclose(x, [[1.0, -0.5]])


def test_time_varying_system_is_defined_for_its_steps():
    s = LinearSystem.create(np.stack([np.eye(2)] * 3), np.ones((2, 1)), [-1], [1])
    assert s.steps_defined == 3
    with pytest.raises(ConfigError, match="defined for 3 steps"):
        s.matrices(3)


def test_quadrotor_matches_reach_sdp():
    q = quadrotor()
    A, B, c = q.matrices(0)
    assert np.allclose(A[:3, 3:], 0.1 * np.eye(3)) and np.allclose(B[3:], 0.1 * np.diag([9.8, -9.8, 1]))
    assert np.isclose(c[5], -0.98) and np.isclose(q.u_hi[2], 19.6) and np.isclose(q.u_hi[0], np.tan(np.pi / 9))


def test_mismatched_controller_is_rejected():
    s = quadrotor()
    with pytest.raises(ConfigError, match="maps 2 -> 2, but the system has 6 states and 3 inputs"):
        check_compatible(s, [("xi1", 2, 2)])


def test_bad_system_shapes_are_rejected():
    with pytest.raises(ConfigError, match=r"system\.B"):
        LinearSystem.create(np.eye(2), np.ones((3, 1)), [-1], [1])
    with pytest.raises(ConfigError, match="u_lo"):
        LinearSystem.create(np.eye(2), np.ones((2, 1)), [-1, -1], [1])
