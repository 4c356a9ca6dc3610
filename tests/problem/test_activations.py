"""The activation registry: every registered activation's interval bounds and linear relaxation hold on sampled
pre-activations of random intervals; a broken relaxation is caught; an unregistered name is a one-line error."""

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.activations import LOWER_SLOPES, REGISTRY, Relaxation, ReLU, activation
from nnltl.problem.layers import Dense, forward, interval_network


def random_intervals(rng: np.random.Generator, count: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Intervals of every kind: both signs, around 0, points, wide and narrow."""
    a, b = rng.normal(scale=3.0, size=(2, count))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    hi[:20] = lo[:20]  # points
    lo[20:40], hi[20:40] = -np.abs(lo[20:40]), np.abs(hi[20:40])  # straddling 0
    return lo, hi


def worst_violation(act, lo: np.ndarray, hi: np.ndarray, lower_slope: str, rng: np.random.Generator) -> float:
    """The largest amount by which f(p) leaves its interval bounds or its relaxation, p sampled in [lo, hi]
    (endpoints included)."""
    t = np.concatenate([np.zeros((1, lo.size)), np.ones((1, lo.size)), rng.uniform(size=(300, lo.size))])
    p = lo + t * (hi - lo)
    y = act(p)
    i_lo, i_hi = act.interval(lo, hi)
    r = act.relaxation(lo, hi, lower_slope)
    tl = 0.0 if r.lower_intercept is None else r.lower_intercept
    gaps = [i_lo - y, y - i_hi, r.lower_slope * p + tl - y, y - (r.upper_slope * p + r.upper_intercept)]
    return float(max(g.max() for g in gaps))


@pytest.mark.parametrize("name", sorted(REGISTRY))
@pytest.mark.parametrize("lower_slope", LOWER_SLOPES)
@pytest.mark.parametrize("seed", range(3))
def test_every_registered_activation_is_sound_on_random_intervals(name, lower_slope, seed):
    rng = np.random.default_rng(seed)
    lo, hi = random_intervals(rng)
    scale = 1.0 + np.abs(lo).max() + np.abs(hi).max()
    assert worst_violation(activation(name), lo, hi, lower_slope, rng) <= 1e-12 * scale


class _ShiftedChord(ReLU):
    """A deliberately broken ReLU relaxation: the upper chord lowered by a tenth of the interval's width."""

    def relaxation(self, lo, hi, lower_slope):
        r = super().relaxation(lo, hi, lower_slope)
        return Relaxation(r.upper_slope, r.upper_intercept - 0.1 * (hi - lo), r.lower_slope, r.lower_intercept)


def test_a_broken_relaxation_is_caught():
    rng = np.random.default_rng(0)
    lo, hi = random_intervals(rng)
    assert worst_violation(_ShiftedChord(), lo, hi, "parallel", rng) > 1e-3


def test_an_unregistered_activation_is_a_one_line_error_naming_it():
    with pytest.raises(ConfigError, match=r"activation 'swish' is not registered \(registered: hardtanh, ") as info:
        Dense.of(np.eye(2), np.zeros(2), "swish")
    assert "\n" not in str(info.value)


def test_interval_network_holds_the_forward_pass():
    rng = np.random.default_rng(1)
    layers = [
        Dense.of(rng.normal(size=(8, 3)), rng.normal(size=8), "relu"),
        Dense.of(rng.normal(size=(2, 8)), rng.normal(size=2)),
    ]
    lo, hi = -np.ones(3), np.ones(3)
    u_lo, u_hi = interval_network(layers, lo, hi)
    u = forward(layers, rng.uniform(lo, hi, size=(5000, 3)))
    assert np.all(u >= u_lo - 1e-12) and np.all(u <= u_hi + 1e-12)
