"""The activation registry: per activation, its value, interval bounds and linear relaxation.

Every backend bounds a network's activations through this registry, so another activation is one entry here
(its `interval` and `relaxation`); a backend that needs more of an activation than these (Reach-SDP's quadratic
constraints) says which activations it takes. Registered: relu, identity, leaky_relu (alpha), tanh, sigmoid,
hardtanh (lo, hi). An activation with parameters is known by its name and parameters (`spec`): two instances with
the same spec are equal and hash alike.

Round-off: the bounds returned here hold for the exact activation. Where evaluating it rounds (tanh, sigmoid, the
product alpha p of leaky_relu), interval bounds are stepped outward by a few ulps and relaxation intercepts are
padded by a bound on the error of the values they are computed from (docs/semantics.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.special import expit

from nnltl.errors import ConfigError

Array = npt.NDArray[np.float64]
LOWER_SLOPES = ("parallel", "adaptive", "zero", "one")  # relaxation's lower_slope choices
_EPS = float(np.finfo(float).eps)
_ULPS = 4  # outward steps of a rounded activation value (numpy's tanh/exp are within 1-2 ulps)
_PAD = 8 * _EPS  # relative pad of an S-shaped relaxation's intercept (see _pad)
TANGENT_STEPS = 20  # bisection steps for the tangent point of a straddling S-shaped relaxation


@dataclass(frozen=True)
class Relaxation:
    """lower_slope p + lower_intercept <= f(p) <= upper_slope p + upper_intercept for every p in [lo, hi]
    (elementwise); lower_intercept None stands for 0."""

    upper_slope: Array
    upper_intercept: Array
    lower_slope: Array
    lower_intercept: Array | None = None


class Activation(ABC):
    """An elementwise activation f, known by its registry name and parameters."""

    name: str = "abstract"
    linear: bool = False  # f(p) = p: no relaxation gap, nothing to bound
    idempotent: bool = False  # f(f(p)) = f(p)
    # every lower line k p through the kink at 0 with k in this range is valid on any interval (alpha-CROWN's
    # slopes); None: the lower bound is not such a line
    lower_slopes: tuple[float, float] | None = None

    def __init__(self, **params: float) -> None:
        self._params = tuple(sorted(params.items()))

    @property
    def params(self) -> dict[str, float]:
        return dict(self._params)

    def spec(self) -> dict[str, Any]:
        """{'name': ..., **params}: what a saved network or a fingerprint records of this activation."""
        return {"name": self.name, **self.params}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Activation) and (self.name, self._params) == (other.name, other._params)

    def __hash__(self) -> int:
        return hash((self.name, self._params))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._params)
        return f"{self.name}({args})"

    @abstractmethod
    def __call__(self, p: Array) -> Array:
        """f(p), elementwise."""

    @abstractmethod
    def interval(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        """Bounds of f(p) for p in [lo, hi]."""

    @abstractmethod
    def relaxation(self, lo: Array, hi: Array, lower_slope: str) -> Relaxation:
        """Linear bounds of f on [lo, hi]; lower_slope (LOWER_SLOPES): parallel (the upper bound's slope), adaptive
        (CROWN's choice per neuron), zero or one (that slope where the bounds are not exact); tanh and sigmoid take
        parallel (two lines of the chord's slope) or CROWN's lines for every other choice; hardtanh has one
        relaxation for every choice."""

    def inexact(self, lo: Array, hi: Array) -> npt.NDArray[np.bool_]:
        """Where the relaxation on [lo, hi] is not exact (the neurons worth bounding tighter)."""
        return np.zeros(np.shape(lo), dtype=bool) if self.linear else np.ones(np.shape(lo), dtype=bool)


def _outward(lo: Array, hi: Array, steps: int = _ULPS) -> tuple[Array, Array]:
    """[lo, hi] stepped outward by `steps` ulps (bounds of values computed with a few ulps of round-off)."""
    for _ in range(steps):
        lo, hi = np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)
    return lo, hi


def _kinked_lower(lo: Array, hi: Array, chord: Array, low: float, lower_slope: str) -> Array:
    """The lower slope, in [low, 1], of a line through the kink at 0 of max(p, low p) (relu: low = 0) on the
    unstable neurons (lo < 0 < hi), and the exact slope on the stable ones (see Activation.relaxation)."""
    active, unstable = lo >= 0, (lo < 0) & (hi > 0)
    stable = np.where(active, 1.0, low)
    if lower_slope == "parallel":
        return np.where(unstable, chord, stable)
    if lower_slope == "adaptive":  # CROWN: the better of the slopes low and 1 for this neuron
        return np.where(unstable, np.where(hi >= -lo, 1.0, low), stable)
    return np.where(unstable, 1.0 if lower_slope == "one" else low, stable)  # "zero" or "one"


def _kink_intercept(f: Activation, lo: Array, hi: Array, k: Array, kinks: tuple[float, ...], upper: bool) -> Array:
    """The intercept of the line of slope k above (upper) or below f on [lo, hi], f piecewise linear with those
    kinks: the max (min) of f(q) - k q over q in {lo, hi} and the kinks in [lo, hi] (f - k p is piecewise linear,
    so this is exact for any k), padded outward by a few ulps of the values it comes from."""
    points = [lo, hi, *(np.clip(np.full_like(lo, q), lo, hi) for q in kinks)]
    values = [f(q) - k * q for q in points]
    scale = np.maximum.reduce([np.abs(f(q)) + np.abs(k * q) for q in points])
    out = np.maximum.reduce(values) + 4 * _EPS * scale if upper else np.minimum.reduce(values) - 4 * _EPS * scale
    return np.asarray(out, dtype=float)


class ReLU(Activation):
    name = "relu"
    idempotent = True
    lower_slopes = (0.0, 1.0)

    def __call__(self, p: Array) -> Array:
        return np.maximum(p, 0.0)

    def interval(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        return np.maximum(lo, 0.0), np.maximum(hi, 0.0)

    def relaxation(self, lo: Array, hi: Array, lower_slope: str) -> Relaxation:
        """Upper: the chord of an unstable neuron (lo < 0 < hi), its intercept the exact one for that slope
        (_kink_intercept); lower: a line through 0 of slope in [0, 1]."""
        active, unstable = lo >= 0, (lo < 0) & (hi > 0)
        chord = np.where(unstable, hi / np.where(unstable, hi - lo, 1.0), active.astype(float))
        intercept = np.where(unstable, _kink_intercept(self, lo, hi, chord, (0.0,), upper=True), 0.0)
        return Relaxation(chord, intercept, _kinked_lower(lo, hi, chord, 0.0, lower_slope))

    def inexact(self, lo: Array, hi: Array) -> npt.NDArray[np.bool_]:
        return (lo < 0) & (hi > 0)


class LeakyReLU(Activation):
    """max(p, alpha p), 0 <= alpha <= 1 (convex and increasing)."""

    name = "leaky_relu"

    def __init__(self, alpha: float = 0.01) -> None:
        super().__init__(alpha=alpha)
        self.alpha = alpha
        self.lower_slopes = (alpha, 1.0)

    def __call__(self, p: Array) -> Array:
        return np.where(p >= 0, p, self.alpha * p)

    def interval(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        return _outward(self(lo), self(hi), 1)  # alpha p rounds by half an ulp

    def relaxation(self, lo: Array, hi: Array, lower_slope: str) -> Relaxation:
        """Upper: the chord of an unstable neuron, its intercept the exact one for that slope (_kink_intercept);
        lower: a line through 0 of slope in [alpha, 1]."""
        active, unstable = lo >= 0, (lo < 0) & (hi > 0)
        chord = (hi - self.alpha * lo) / np.where(unstable, hi - lo, 1.0)
        chord = np.where(unstable, np.clip(chord, self.alpha, 1.0), np.where(active, 1.0, self.alpha))
        intercept = np.where(unstable, _kink_intercept(self, lo, hi, chord, (0.0,), upper=True), 0.0)
        return Relaxation(chord, intercept, _kinked_lower(lo, hi, chord, self.alpha, lower_slope))

    def inexact(self, lo: Array, hi: Array) -> npt.NDArray[np.bool_]:
        return (lo < 0) & (hi > 0)


class HardTanh(Activation):
    """clip(p, lo, hi) (hard tanh; lo < hi): linear pieces, constant outside [lo, hi]."""

    name = "hardtanh"
    idempotent = True

    def __init__(self, lo: float = -1.0, hi: float = 1.0) -> None:
        super().__init__(lo=lo, hi=hi)
        self.lo, self.hi = lo, hi

    def __call__(self, p: Array) -> Array:
        return np.clip(p, self.lo, self.hi)

    def interval(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        return self(lo), self(hi)

    def relaxation(self, lo: Array, hi: Array, lower_slope: str) -> Relaxation:
        """Slopes per neuron by where [lo, hi] lies against the kinks a < c: 0 or 1 where exact; kink a inside: the
        chord above and below the flat piece or the identity, whichever leaves the smaller area; kink c inside: the
        mirror image; both inside: above the line from (lo, a) through (c, c) or the constant c, below the line from
        (hi, c) through (a, a) or the constant a, by the smaller area. Each intercept is the exact one for its slope,
        the extreme of f(q) - k q over q in {lo, hi, a, c} in [lo, hi] (f - k p is piecewise linear), padded by a
        few ulps of the values it comes from."""
        a, c = self.lo, self.hi
        w = np.where(hi > lo, hi - lo, 1.0)
        chord = (self(hi) - self(lo)) / w
        convex = (lo < a) & (hi > a) & (hi <= c)  # kink a inside
        concave = (lo >= a) & (lo < c) & (hi > c)  # kink c inside
        both = (lo < a) & (hi > c)
        exact = np.where((lo >= a) & (hi <= c), 1.0, 0.0)
        s_up = (c - a) / np.where(both, c - lo, 1.0)  # the line from (lo, a) through (c, c)
        s_low = (c - a) / np.where(both, hi - a, 1.0)  # and from (hi, c) through (a, a)
        up_line = (c - a) * (a - lo) / 2 + s_up * (hi - c) ** 2 / 2 < (c - a) * (a - lo) + (c - a) ** 2 / 2
        low_line = (c - a) * (hi - c) / 2 + s_low * (a - lo) ** 2 / 2 < (c - a) * (hi - c) + (c - a) ** 2 / 2
        up = np.select([convex, concave, both], [chord, (hi - c < c - lo).astype(float), s_up * up_line], exact)
        low = np.select([convex, concave, both], [(a - lo < hi - a).astype(float), chord, s_low * low_line], exact)
        return Relaxation(
            up,
            _kink_intercept(self, lo, hi, up, (a, c), upper=True),
            low,
            _kink_intercept(self, lo, hi, low, (a, c), upper=False),
        )

    def inexact(self, lo: Array, hi: Array) -> npt.NDArray[np.bool_]:
        return ~((hi <= self.lo) | (lo >= self.hi) | ((lo >= self.lo) & (hi <= self.hi)))


class Identity(Activation):
    name = "identity"
    linear = True
    idempotent = True

    def __call__(self, p: Array) -> Array:
        return p

    def interval(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        return lo, hi

    def relaxation(self, lo: Array, hi: Array, lower_slope: str) -> Relaxation:
        one = np.ones_like(lo)
        return Relaxation(one, np.zeros_like(lo), one)


class SShaped(Activation):
    """An increasing f, convex below 0 and concave above, point-symmetric about (0, f(0)): f(p) = 2 f(0) - f(-p)."""

    centre: float = 0.0  # f(0)

    @abstractmethod
    def slope(self, p: Array) -> Array:
        """f'(p), elementwise (to a few ulps relative)."""

    def interval(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        return _outward(self(lo), self(hi))

    @abstractmethod
    def slope_point(self, k: Array) -> Array:
        """The p >= 0 at which f'(p) = k (0 where k >= f'(0), inf where k = 0), to round-off: where it lands matters
        for tightness only (see max_offset)."""

    def relaxation(self, lo: Array, hi: Array, lower_slope: str) -> Relaxation:
        """lower_slope "parallel": two lines of the chord's slope (parallel); any other choice: CROWN's bounds for
        general activations (Zhang et al. 2018), per neuron by where [lo, hi] lies. In both, the lower bound is the
        upper bound of the point-symmetric image [-hi, -lo] reflected (see upper, max_offset)."""
        if lower_slope == "parallel":
            k = self._chord(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
            low_b = 2 * self.centre - self.max_offset(-hi, -lo, k)
            return Relaxation(k, self.max_offset(lo, hi, k), k, low_b - 2 * _EPS * np.abs(low_b))
        up_k, up_b = self.upper(lo, hi)
        low_k, low_b = self.upper(-hi, -lo)
        low_b = 2 * self.centre - low_b
        return Relaxation(up_k, up_b, low_k, low_b - 2 * _EPS * np.abs(low_b))

    def upper(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        """(slope, intercept) of a line above f on [lo, hi]: hi <= 0 (convex): the chord; lo >= 0 (concave): the
        tangent at the midpoint; lo < 0 < hi: the chord where it stays above f (its slope at most f'(hi)), else the
        tangent at a d in [0, hi] through a point above (lo, f(lo)), d found by TANGENT_STEPS bisection steps on
        that condition keeping the end where it holds. The intercept is the max of f(q) - k q over q in {lo, d, hi}
        (for k = f'(d), d >= 0, or any k on a convex piece, the max over [lo, hi]: sound for any d in [0, hi], the
        bisection only makes it tight), padded by _pad."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        chord = self._chord(lo, hi)
        d = np.where(lo >= 0, (lo + hi) / 2, hi)
        tangent = (lo >= 0) | ((lo < 0) & (hi > 0) & (self._above(hi, lo) >= 0))
        straddle = tangent & (lo < 0)
        if straddle.any():
            a, b, left = np.zeros(int(straddle.sum())), hi[straddle], lo[straddle]
            for _ in range(TANGENT_STEPS):
                m = (a + b) / 2
                ok = self._above(m, left) >= 0
                a, b = np.where(ok, a, m), np.where(ok, m, b)
            d = d.copy()
            d[straddle] = b
        k = np.where(tangent, self.slope(d), chord)
        touch = np.where(tangent, d, lo)
        b = np.maximum.reduce([self(lo) - k * lo, self(hi) - k * hi, self(touch) - k * touch])
        return k, b + _pad(lo, hi, k)

    def max_offset(self, lo: Array, hi: Array, k: Array) -> Array:
        """An upper bound of g(p) = f(p) - k p over [lo, hi] (k >= 0), exact up to round-off (padded by _pad): on the
        convex part [lo, min(hi, 0)] (where lo <= 0) the larger end value; on the concave part [max(lo, 0), hi]
        (where hi > 0) the tangent of g at q, the point where f'(q) = k clipped into that part, at its higher end: g
        is concave there, so that tangent lies above g on all of it (sound for any q in the part, exact at f'(q) =
        k)."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        left, a = np.minimum(hi, 0.0), np.maximum(lo, 0.0)
        convex = np.where(lo <= 0, np.maximum(self(lo) - k * lo, self(left) - k * left), -np.inf)
        q = np.clip(self.slope_point(k), a, np.maximum(hi, a))
        s = self.slope(q) - k
        concave = np.where(hi > 0, self(q) - k * q + np.maximum(s * (a - q), s * (hi - q)), -np.inf)
        return np.maximum(convex, concave) + _pad(lo, hi, k + self.slope(q))

    def _chord(self, lo: Array, hi: Array) -> Array:
        """The chord's slope on [lo, hi] (f'(lo) on a point interval)."""
        w = hi - lo
        return np.where(w > 0, (self(hi) - self(lo)) / np.where(w > 0, w, 1.0), self.slope(lo))

    def _above(self, d: Array, lo: Array) -> Array:
        """How far the tangent at d passes above (lo, f(lo)): f(d) + f'(d) (lo - d) - f(lo)."""
        return self(d) + self.slope(d) * (lo - d) - self(lo)


def _pad(lo: Array, hi: Array, k: Array) -> Array:
    """A bound on the round-off of an S-shaped upper intercept: f's values (|f| <= 1, a few ulps each), the products
    k q and the sum, and the slope's own error (a few ulps of k) times the interval's width, which bounds how far
    the exact line of the computed slope can rise above the intercept computed at the touching point."""
    return np.asarray(_PAD * (1.0 + np.abs(k) * (np.abs(lo) + np.abs(hi) + (hi - lo))), dtype=float)


class Tanh(SShaped):
    name = "tanh"

    def __call__(self, p: Array) -> Array:
        return np.tanh(p)

    def slope(self, p: Array) -> Array:
        with np.errstate(over="ignore"):
            return np.asarray(1.0 / np.cosh(p) ** 2, dtype=float)

    def slope_point(self, k: Array) -> Array:
        with np.errstate(divide="ignore"):  # k = 0: inf
            return np.asarray(np.arctanh(np.sqrt(np.clip(1.0 - k, 0.0, 1.0))), dtype=float)


class Sigmoid(SShaped):
    name = "sigmoid"
    centre = 0.5

    def __call__(self, p: Array) -> Array:
        return np.asarray(expit(p), dtype=float)

    def slope(self, p: Array) -> Array:
        return np.asarray(expit(p) * expit(-p), dtype=float)

    def slope_point(self, k: Array) -> Array:
        with np.errstate(divide="ignore"):  # f' = s (1 - s) = k at s = (1 + r) / 2, r = sqrt(1 - 4k): p = 2 atanh(r)
            return np.asarray(2.0 * np.arctanh(np.sqrt(np.clip(1.0 - 4.0 * k, 0.0, 1.0))), dtype=float)


def _check_leaky(alpha: float) -> str:
    return "" if 0.0 <= alpha <= 1.0 else "alpha must be in [0, 1]"


def _check_hardtanh(lo: float, hi: float) -> str:
    return "" if lo < hi else "lo must be below hi"


# name -> (class, default parameters, check of the parameters: '' when they are fine, else what is wrong)
_KINDS: dict[str, tuple[type[Activation], dict[str, float], Callable[..., str] | None]] = {
    "relu": (ReLU, {}, None),
    "identity": (Identity, {}, None),
    "leaky_relu": (LeakyReLU, {"alpha": 0.01}, _check_leaky),
    "tanh": (Tanh, {}, None),
    "sigmoid": (Sigmoid, {}, None),
    "hardtanh": (HardTanh, {"lo": -1.0, "hi": 1.0}, _check_hardtanh),
}
REGISTRY: tuple[str, ...] = tuple(_KINDS)  # the registered names


def activation(name: str, **params: float) -> Activation:
    """The registered activation `name` with those parameters (the others at their defaults); ConfigError naming
    the name or the parameter otherwise."""
    if name not in _KINDS:
        raise ConfigError(f"activation {name!r} is not registered (registered: {', '.join(sorted(_KINDS))})")
    kind, defaults, check = _KINDS[name]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        takes = f"takes {', '.join(defaults)}" if defaults else "takes no parameters"
        raise ConfigError(f"activation {name}: unknown parameter {', '.join(unknown)} ({name} {takes})")
    values = {**defaults}
    for key, value in params.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ConfigError(f"activation {name}: parameter {key} = {value!r} is not a number")
        if not np.isfinite(value):
            raise ConfigError(f"activation {name}: parameter {key} = {value!r} is not finite")
        values[key] = float(value)
    problem = check(**values) if check is not None else ""
    if problem:
        raise ConfigError(f"activation {name}: {problem} ({', '.join(f'{k}={v}' for k, v in values.items())})")
    return kind(**values)


def from_spec(spec: dict[str, Any]) -> Activation:
    """The activation a spec() describes (ConfigError if it names none)."""
    if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
        raise ConfigError(f"activation spec {spec!r} has no name")
    return activation(spec["name"], **{k: v for k, v in spec.items() if k != "name"})
