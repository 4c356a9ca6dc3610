"""The linear relaxations and interval bounds of every activation hold pointwise in exact arithmetic: on dense grids
of [lo, hi] (endpoints included) for tiny, point, huge, one-sided and straddling intervals, each line k p + b is
compared with the true f(p) to 200 bits (mpmath), no tolerance. Deliberately broken relaxations (a secant where a
tangent is needed, a tangent point on the unsound side of the bisection, an unpadded intercept) are caught."""

import mpmath
import numpy as np
import pytest

from nnltl.problem.activations import LOWER_SLOPES, Relaxation, Tanh, _pad, activation

mpmath.mp.prec = 200

ACTIVATIONS = [
    ("relu", {}),
    ("leaky_relu", {}),
    ("leaky_relu", {"alpha": 0.3}),
    ("tanh", {}),
    ("sigmoid", {}),
    ("hardtanh", {}),
    ("hardtanh", {"lo": 0.0, "hi": 1.0}),
    ("hardtanh", {"lo": -0.25, "hi": 3.0}),
]


def exact(name: str, params: dict, p: float) -> mpmath.mpf:
    """f(p) to 200 bits, written out independently of the registry."""
    x = mpmath.mpf(p)  # a float is exactly representable
    if name == "tanh":
        return mpmath.tanh(x)
    if name == "sigmoid":
        return 1 / (1 + mpmath.exp(-x))
    if name == "relu":
        return max(x, mpmath.mpf(0))
    if name == "leaky_relu":
        return max(x, mpmath.mpf(params.get("alpha", 0.01)) * x)
    return min(max(x, mpmath.mpf(params.get("lo", -1.0))), mpmath.mpf(params.get("hi", 1.0)))


def intervals(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Intervals of every kind: points, tiny (width 1e-12 and 1e-300 scale), unit, wide (1e2) and huge (1e4, 1e8),
    below 0, above 0, straddling 0, around the kinks +-1, 0 and 3 of the hardtanh variants, and saturated (|p| ~ 40)."""
    centres = np.concatenate(
        [rng.normal(scale=s, size=12) for s in (1e-300, 1e-12, 0.5, 3.0, 40.0, 1e4)] + [np.array([-1.0, 0.0, 1.0, 3.0])]
    )
    lo, hi = [], []
    for width in (0.0, 1e-300, 1e-12, 1e-6, 0.3, 2.0, 30.0, 1e4, 1e8):
        r = width * rng.uniform(0.1, 1.0, size=centres.size)
        off = rng.uniform(0.0, 1.0, size=centres.size)  # where the centre sits in the interval
        lo.append(centres - off * r)
        hi.append(centres + (1 - off) * r)
    lo, hi = np.concatenate(lo), np.concatenate(hi)
    return np.minimum(lo, hi), np.maximum(lo, hi)


def violations(act, name: str, params: dict, lo, hi, relax: Relaxation, points: int = 32) -> list[tuple]:
    """Where (interval index, p) a line of the relaxation or an interval bound misses f(p), in exact arithmetic.
    Points are screened in float first; those within the float evaluation's round-off of a line or bound (16 ulps of
    the magnitudes involved) are checked to 200 bits."""
    t = np.concatenate([[0.0, 1.0], np.linspace(0.0, 1.0, points), [1e-9, 1 - 1e-9]])
    p = np.clip(lo[None] + t[:, None] * (hi - lo)[None], lo, hi)  # every p a float in [lo, hi]
    k_up, b_up, k_lo = relax.upper_slope, relax.upper_intercept, relax.lower_slope
    b_lo = np.zeros_like(lo) if relax.lower_intercept is None else relax.lower_intercept
    i_lo, i_hi = act.interval(lo, hi)
    y = act(p)
    scale = 1.0 + np.abs(y) + np.abs(k_up * p) + np.abs(k_lo * p) + np.abs(b_up) + np.abs(b_lo)
    close = (
        np.minimum.reduce([k_up * p + b_up - y, y - (k_lo * p + b_lo), y - i_lo, i_hi - y])
        <= 16 * np.finfo(float).eps * scale
    )
    bad = []
    for r, i in zip(*np.nonzero(close), strict=True):
        f, x = exact(name, params, p[r, i]), mpmath.mpf(p[r, i])
        up = mpmath.mpf(k_up[i]) * x + mpmath.mpf(b_up[i])
        low = mpmath.mpf(k_lo[i]) * x + mpmath.mpf(b_lo[i])
        if f > up or f < low or f < mpmath.mpf(i_lo[i]) or f > mpmath.mpf(i_hi[i]):
            bad.append((i, lo[i], hi[i], p[r, i]))
    return bad


@pytest.mark.parametrize(
    ("name", "params", "lower_slope"),
    [(n, p, s) for n, p in ACTIVATIONS for s in (LOWER_SLOPES if n != "hardtanh" else ("adaptive",))],
)
def test_relaxations_and_intervals_hold_exactly_on_dense_grids(name, params, lower_slope):
    rng = np.random.default_rng(7)
    lo, hi = intervals(rng)
    act = activation(name, **params)
    bad = violations(act, name, params, lo, hi, act.relaxation(lo, hi, lower_slope))
    assert not bad, f"{len(bad)} violations, first {bad[:3]}"


@pytest.mark.parametrize("name", ["tanh", "sigmoid"])
def test_s_shaped_relaxations_are_tight_where_they_should_be(name):
    """On a tiny interval both lines are within a few ulps of f; the tangent of a one-sided interval touches f at
    its midpoint and the chord at both ends."""
    act = activation(name)
    lo, hi = np.array([0.3, -2.0, -1e-9]), np.array([0.3 + 1e-9, -1.0, 1e-9])
    r = act.relaxation(lo, hi, "adaptive")
    mid = (lo + hi) / 2
    for p in (lo, mid, hi):
        gap = (r.upper_slope - r.lower_slope) * p + r.upper_intercept - r.lower_intercept
        assert np.all(gap[[0, 2]] < 1e-13)
    # [-2, -1]: convex, the upper chord meets f at both ends, the lower tangent at the midpoint
    assert abs(r.upper_slope[1] * -2.0 + r.upper_intercept[1] - act(np.array(-2.0))) < 1e-13
    assert abs(r.lower_slope[1] * -1.5 + r.lower_intercept[1] - act(np.array(-1.5))) < 1e-13


class _SecantEverywhere(Tanh):
    """Broken: the chord as the upper line on every interval, also where f is concave (a tangent is needed)."""

    def upper(self, lo, hi):
        w = np.where(hi > lo, hi - lo, 1.0)
        k = (self(hi) - self(lo)) / w
        return k, np.maximum(self(lo) - k * lo, self(hi) - k * hi)


class _UnsoundTangentEnd(Tanh):
    """Broken: the straddling tangent point taken from the end of the bisection bracket where the tangent passes
    below (lo, f(lo)) (the tangent condition fails there), intercept from the tangent point only."""

    def upper(self, lo, hi):
        k, b = super().upper(lo, hi)
        straddle = (lo < 0) & (hi > 0) & (self._above(hi, lo) >= 0)
        a, c = np.zeros_like(lo), hi.copy()
        for _ in range(6):
            m = (a + c) / 2
            ok = self._above(m, lo) >= 0
            a, c = np.where(ok, a, m), np.where(ok, m, c)
        k_bad = self.slope(a)
        return np.where(straddle, k_bad, k), np.where(straddle, self(a) - k_bad * a, b)


class _Unpadded(Tanh):
    """Broken in the last bits: the upper intercept computed at the touching points without the round-off pad."""

    def upper(self, lo, hi):
        k, b = super().upper(lo, hi)
        return k, b - _pad(lo, hi, k)


@pytest.mark.parametrize("broken", [_SecantEverywhere, _UnsoundTangentEnd, _Unpadded])
def test_broken_s_shaped_relaxations_are_caught(broken):
    rng = np.random.default_rng(7)
    lo, hi = intervals(rng)
    act = broken()
    assert violations(act, "tanh", {}, lo, hi, act.relaxation(lo, hi, "adaptive"))


class _EndsOnly(Tanh):
    """Broken: the parallel lines' offsets from the interval's ends only (the stationary point of f - k p inside a
    concave part, where the line must touch f, ignored)."""

    def max_offset(self, lo, hi, k):
        return np.maximum(self(lo) - k * lo, self(hi) - k * hi)


class _TangentPointOnly(Tanh):
    """Broken: the offset is g(q) at a slightly misplaced stationary point q, without the tangent's slope term that
    makes any q sound."""

    def slope_point(self, k):
        return super().slope_point(k) * 1.01

    def max_offset(self, lo, hi, k):
        a = np.maximum(lo, 0.0)
        q = np.clip(self.slope_point(k), a, np.maximum(hi, a))
        ends = np.maximum(self(lo) - k * lo, self(hi) - k * hi)
        return np.where(hi > 0, np.maximum(ends, self(q) - k * q), ends) + _pad(lo, hi, k)


class _UnpaddedParallel(Tanh):
    """Broken in the last bits: the parallel lines' offsets without the round-off pad."""

    def max_offset(self, lo, hi, k):
        return super().max_offset(lo, hi, k) - _pad(lo, hi, k + self.slope(np.clip(self.slope_point(k), lo, hi)))


@pytest.mark.parametrize("broken", [_EndsOnly, _TangentPointOnly, _UnpaddedParallel])
def test_broken_parallel_s_shaped_relaxations_are_caught(broken):
    rng = np.random.default_rng(7)
    lo, hi = intervals(rng)
    act = broken()
    assert violations(act, "tanh", {}, lo, hi, act.relaxation(lo, hi, "parallel"))


@pytest.mark.parametrize("name", ["tanh", "sigmoid"])
def test_parallel_s_shaped_lines_touch_f(name):
    """The parallel lines have the chord's slope and each touches f somewhere in [lo, hi] (within round-off): on a
    concave interval the upper one at the point where f' equals the chord slope, the lower one at both ends."""
    act = activation(name)
    lo, hi = np.array([0.5, -3.0, -1.0]), np.array([2.0, -0.5, 2.5])
    r = act.relaxation(lo, hi, "parallel")
    assert np.array_equal(r.upper_slope, r.lower_slope)
    p = np.linspace(lo, hi, 20001)
    y = act(p)
    assert np.all(np.abs((r.upper_slope * p + r.upper_intercept - y).min(axis=0)) < 1e-8)
    assert np.all(np.abs((y - r.lower_slope * p - r.lower_intercept).min(axis=0)) < 1e-8)
