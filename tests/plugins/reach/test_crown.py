"""CROWN with skip_stable (lp's default): interval arithmetic picks the rows that CROWN back-substitutes.

The bounds stay sound at every layer, CROWN is asked only for the neurons interval arithmetic leaves
unstable, from the same earlier bounds each such neuron's bound is no wider than CROWN's own, on a network
where every neuron is stable by intervals no row is back-substituted at all, and pieces bounded in groups get
the bounds of one batch."""

import numpy as np
import pytest

from nnltl.problem.layers import Dense
from nnltl_plugins.reach import crown as crown_module
from nnltl_plugins.reach.crown import Crown, _unstable_rows
from tests.helpers import pre_activations, random_layers


def _inputs(rng, P: int, n: int, q: int, scale: float):
    c, G = rng.normal(size=(P, n)), scale * rng.normal(size=(P, n, q))
    return c, G, np.zeros((P, n, 0)), np.zeros((P, 1, 0))


def _plain_crown_and_row_recorder(seed: int, monkeypatch):
    """A random 3-20-20-20-2 network on 4 pieces, plain CROWN's bounds of every layer, and the list into which
    Crown.backward now records the rows it is asked to back-substitute (calls with rows only)."""
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 20, 20, 20, 2])
    inputs = _inputs(rng, 4, 3, 3, 0.3)
    plain = Crown(layers, *inputs)
    plain_bounds = [plain.add_layer_bounds() for _ in layers]
    asked: list[np.ndarray] = []
    backward = Crown.backward

    def recording(self, k, C, relax, rows=None):
        if rows is not None:
            asked.append(rows)
        return backward(self, k, C, relax, rows)

    monkeypatch.setattr(crown_module.Crown, "backward", recording)
    return layers, inputs, plain, plain_bounds, asked


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("scale", [0.05, 0.5])
def test_skip_stable_bounds_are_sound_at_every_layer(seed, scale):
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, [3, 24, 24, 24, 2])
    inputs = _inputs(rng, 5, 3, 3, scale)
    crown = Crown(layers, *inputs, skip_stable=True)
    bounds = [crown.add_layer_bounds() for _ in layers]
    xi = rng.uniform(-1, 1, size=(3000, 3))
    for p in range(5):
        for (lo, hi), pre in zip(bounds, pre_activations(layers, inputs[0][p] + xi @ inputs[1][p].T), strict=True):
            assert np.all(pre >= lo[p] - 1e-9) and np.all(pre <= hi[p] + 1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_only_interval_unstable_rows_are_back_substituted_and_none_is_looser(seed, monkeypatch):
    """Layer by layer, from the same earlier bounds (copied from plain CROWN): the skipped rows are exactly the
    neurons interval arithmetic shows stable, and a neuron left unstable has bounds within CROWN's (a skipped one
    keeps its interval bounds, which may be wider than CROWN's but show it stable: its relaxation is exact)."""
    layers, inputs, plain, plain_bounds, asked = _plain_crown_and_row_recorder(seed, monkeypatch)
    for k in range(1, len(layers) - 1):  # hidden ReLU layers
        skip = Crown(layers, *inputs, skip_stable=True)
        skip.bounds, skip.relax = list(plain.bounds[:k]), list(plain.relax[:k])
        i_lo, i_hi = skip._interval_bounds(k)
        asked.clear()
        lo, hi = skip.add_layer_bounds()
        unstable = (i_lo < 0) & (i_hi > 0)
        if unstable.any():
            (rows,) = asked
            for p in range(len(rows)):
                assert set(rows[p]) == set(np.flatnonzero(unstable[p]))
        p_lo, p_hi = plain_bounds[k]
        assert not np.any(((lo < 0) & (hi > 0)) & ~unstable)
        assert np.all(lo[unstable] >= p_lo[unstable] - 1e-9) and np.all(hi[unstable] <= p_hi[unstable] + 1e-9)


def test_a_network_stable_by_intervals_back_substitutes_nothing(monkeypatch):
    """Positive weights and biases on a positive input box: every hidden neuron is active, intervals show it."""
    rng = np.random.default_rng(0)
    layers = [
        Dense.of(rng.uniform(0.1, 1, (8, 3)), np.ones(8), "relu"),
        Dense.of(rng.uniform(0.1, 1, (8, 8)), np.ones(8), "relu"),
        Dense.of(rng.normal(size=(2, 8)), np.zeros(2)),
    ]
    c, G = np.full((2, 3), 2.0), 0.5 * np.broadcast_to(np.eye(3), (2, 3, 3)).copy()
    calls = []
    backward = Crown.backward
    monkeypatch.setattr(
        crown_module.Crown,
        "backward",
        lambda self, k, C, relax, rows=None: calls.append(k) or backward(self, k, C, relax, rows),
    )
    crown = Crown(layers, c, G, np.zeros((2, 3, 0)), np.zeros((2, 1, 0)), skip_stable=True)
    first, second = crown.add_layer_bounds(), crown.add_layer_bounds()
    assert calls == [0]  # the first layer's exact bounds; the second layer's rows all skipped
    assert np.all(first[0] > 0) and np.all(second[0] > 0)


def test_unstable_rows_pad_with_a_row_of_the_same_piece():
    lo = np.array([[-1.0, 1.0, -1.0, -1.0], [1.0, 1.0, 1.0, -2.0], [1.0, 1.0, 1.0, 1.0]])
    hi = np.array([[1.0, 2.0, 1.0, -0.5], [2.0, 2.0, 2.0, 1.0], [2.0, 2.0, 2.0, 2.0]])
    rows = _unstable_rows((lo < 0) & (hi > 0))
    assert rows.shape == (3, 2)
    assert set(rows[0]) == {0, 2} and set(rows[1]) == {3}


def test_pieces_bounded_in_groups_get_the_bounds_of_one_batch(monkeypatch):
    """With 64 pieces the rows are back-substituted in groups of pieces of similar counts: the same bounds as one
    batch padded to the largest count, and sound."""
    rng = np.random.default_rng(3)
    layers = random_layers(rng, [3, 24, 24, 24, 2])
    c, G = rng.normal(size=(64, 3)), rng.uniform(0.01, 0.6, size=(64, 1, 1)) * rng.normal(size=(64, 3, 3))
    inputs = (c, G, np.zeros((64, 3, 0)), np.zeros((64, 1, 0)))
    crown = Crown(layers, *inputs, skip_stable=True)
    grouped = [crown.add_layer_bounds() for _ in layers]
    monkeypatch.setattr(crown_module, "_ROW_GROUPS", 1)
    crown = Crown(layers, *inputs, skip_stable=True)
    single = [crown.add_layer_bounds() for _ in layers]
    for (g_lo, g_hi), (s_lo, s_hi) in zip(grouped, single, strict=True):
        np.testing.assert_allclose(g_lo, s_lo, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(g_hi, s_hi, rtol=1e-12, atol=1e-12)
    xi = rng.uniform(-1, 1, size=(500, 3))
    for p in range(64):
        for (lo, hi), pre in zip(grouped, pre_activations(layers, c[p] + xi @ G[p].T), strict=True):
            assert np.all(pre >= lo[p] - 1e-9) and np.all(pre <= hi[p] + 1e-9)


def test_prior_bounds_narrow_the_rows_and_are_intersected(monkeypatch):
    """A layer's prior bounds (sound bounds known from elsewhere; here CROWN's own) are intersected with the interval
    ones before the rows are picked: only the neurons unstable under both are back-substituted, and the bounds are
    within both."""
    layers, inputs, plain, plain_bounds, asked = _plain_crown_and_row_recorder(3, monkeypatch)
    k = 2
    skip = Crown(layers, *inputs, skip_stable=True)
    skip.bounds, skip.relax = list(plain.bounds[:k]), list(plain.relax[:k])
    i_lo, i_hi = skip._interval_bounds(k)
    skip.prior[k] = plain_bounds[k]
    lo, hi = skip.add_layer_bounds()
    p_lo, p_hi = plain_bounds[k]
    unstable = (np.maximum(i_lo, p_lo) < 0) & (np.minimum(i_hi, p_hi) > 0)
    assert unstable.sum() < ((i_lo < 0) & (i_hi > 0)).sum()  # the prior shows more neurons stable
    (rows,) = asked
    for p in range(len(rows)):
        assert set(rows[p]) == set(np.flatnonzero(unstable[p]))
    slack = 1e-9 * (1 + np.abs(p_lo) + np.abs(p_hi))
    assert np.all(lo >= np.maximum(i_lo, p_lo) - slack) and np.all(hi <= np.minimum(i_hi, p_hi) + slack)
