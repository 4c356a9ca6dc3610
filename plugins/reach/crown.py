"""CROWN: linear bounds of a ReLU network (with its output clipping) over batches of input sets.

The input of partition p is x = c_p + G_p xi + M_p z, xi in [-1, 1]^q, z in conv(V_p) (the
vertices of a polytope initial set; absent for zonotope inputs, n0 = 0), so every bound is an
affine function of (xi, z) and its extreme is closed form: |a|_1 over the box, max over the
vertices for z (exact for the polytope; the vertex list replaces Reach-LP's LPs). Intermediate
pre-activation bounds come from CROWN itself, layer by layer (back-substitution to the input).
All arrays carry the partition batch as their first axis.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from nnltl.errors import ConfigError
from nnltl.problem.layers import Dense
from nnltl.problem.network import NNController, nonfinite_summary
from nnltl.reach.backend import ReachFailure, require_finite

Layer = Dense
# Outward slack of intermediate bounds (relative and absolute), so that a relaxation built from
# bounds carrying float round-off still encloses the true pre-activations.
_BOUND_SLACK = 1e-12


@dataclass
class AffineBounds:
    """lower_A xi + lower_Z z + lower_b <= y <= upper_A xi + upper_Z z + upper_b on the input set, per partition."""

    lower_A: np.ndarray  # (P, o, q)
    lower_Z: np.ndarray  # (P, o, n0)
    lower_b: np.ndarray  # (P, o)
    upper_A: np.ndarray
    upper_Z: np.ndarray
    upper_b: np.ndarray
    V: np.ndarray  # (P, nv, n0): vertices of the z-polytopes

    def concrete(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form extremes over the input set: (lower, upper), each (P, o)."""
        lo = self.lower_b - np.abs(self.lower_A).sum(-1) + np.einsum("pon,pvn->pov", self.lower_Z, self.V).min(-1)
        hi = self.upper_b + np.abs(self.upper_A).sum(-1) + np.einsum("pon,pvn->pov", self.upper_Z, self.V).max(-1)
        return lo, hi


def require_finite_controller(controller: NNController) -> None:
    """ReachFailure if a weight or bias of the controller is NaN or Inf (the loader refuses such files;
    this covers controllers built in memory)."""
    bad = nonfinite_summary(controller.layers())
    if bad:
        raise ReachFailure(f"controller {controller.name} has non-finite weights or biases: {bad}")


def clipped_layers(layers: list[Layer], u_lo: np.ndarray, u_hi: np.ndarray) -> list[Layer]:
    """The network followed by clip(u, lo, hi) = hi - relu(hi - lo - relu(u - lo)) as two ReLU layers."""
    m = len(u_lo)
    eye = np.eye(m)
    out = list(layers)
    last = out[-1]
    if last.linear:
        out[-1] = Dense.of(last.W, last.b - u_lo, "relu")
    else:
        out.append(Dense.of(eye, -u_lo, "relu"))
    return [*out, Dense.of(-eye, u_hi - u_lo, "relu"), Dense.of(-eye, u_hi)]


def finite_clip(
    u_lo: np.ndarray, u_hi: np.ndarray, raw_lo: np.ndarray, raw_hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Replace infinite input limits by finite ones beyond the raw output bounds (clipping there is the identity)."""
    span = np.abs(raw_lo) + np.abs(raw_hi) + 1.0
    return np.where(np.isfinite(u_lo), u_lo, raw_lo - span), np.where(np.isfinite(u_hi), u_hi, raw_hi + span)


def _relaxation(lo: np.ndarray, hi: np.ndarray, layer: Layer, lower_slope: str):
    """(upper slope, upper intercept, lower slope, lower intercept or None for 0) of the layer's activation on
    [lo, hi] (the activation registry's relaxation)."""
    require_finite("CROWN pre-activation bounds", lo, hi)
    r = layer.activation.relaxation(lo, hi, lower_slope)
    return r.upper_slope, r.upper_intercept, r.lower_slope, r.lower_intercept


def _unstable_rows(unstable: np.ndarray) -> np.ndarray:
    """Per piece, the indices of the neurons marked unstable (P, h) (relaxation not exact), (P, r) with r the largest
    count over the pieces; a piece with fewer repeats its first such index (or 0), so every row names a neuron of it."""
    order = np.argsort(~unstable, axis=1, kind="stable")[:, : int(unstable.sum(axis=1).max(initial=0))]
    count = unstable.sum(axis=1, keepdims=True)
    return np.where(np.arange(order.shape[1]) < count, order, order[:, :1])


# skip_stable: the pieces are bounded in this many groups of similar unstable-neuron counts (each group's rows are
# padded only to its own largest count), when there are at least 16 pieces per group
_ROW_GROUPS = 4


# Lower-slope choices whose intermediate bounds are intersected with CROWN's (intermediate="best")
_EXTRA_SLOPES = ("parallel", "zero", "one")


class Crown:
    """Bounds of every layer of `layers` over the input sets (c, G, M, V) of a batch of partitions."""

    def __init__(
        self,
        layers: list[Layer],
        c: np.ndarray,
        G: np.ndarray,
        M: np.ndarray,
        V: np.ndarray,
        intermediate: str = "adaptive",
        alpha: Alpha | None = None,
        alpha_from: int | None = None,
        skip_stable: bool = False,
    ):
        """alpha: alpha-CROWN settings (None or 0 steps: plain CROWN); the pre-activation bounds of layers alpha_from..
        (default: only the last layer's) are optimised. skip_stable: a hidden neuron that interval arithmetic from the
        layer below already shows stable on a piece keeps that interval bound (its relaxation is exact either way), so
        CROWN back-substitutes only the other rows, whose bounds are CROWN's intersected with the interval ones. Each
        neuron's relaxation is then CROWN's or tighter; the output bounds usually are too, but not always (CROWN's
        bounds are not monotone in the intermediate ones: one output of the 4x256 UAV controller at step 0 came out
        1.6 % wider, another 3.6 % narrower)."""
        W0, b0 = layers[0].W, layers[0].b
        self.layers, self.V, self.intermediate, self.skip_stable = layers, V, intermediate, skip_stable
        self.alpha = alpha if alpha is not None and alpha.steps > 0 else None
        other = sorted(
            {layer.activation.name for layer in layers if not layer.linear and not layer.activation.lower_slopes}
        )
        if self.alpha is not None and other:  # it optimises lower lines through a kink (relu: slopes in [0, 1])
            raise ConfigError(
                f"alpha-CROWN (reach.alpha_steps > 0) optimises relu and leaky_relu slopes only, not {', '.join(other)}"
            )
        self.alpha_from = len(layers) - 1 if alpha_from is None else max(1, alpha_from)
        self.first_A = np.einsum("hn,pnq->phq", W0, G)  # z_0 = first_A xi + first_Z z + first_b
        self.first_Z = np.einsum("hn,pnq->phq", W0, M)
        self.first_b = c @ W0.T + b0
        self.relax: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # adaptive relaxations of a_0..a_{k-1}
        self.bounds: list[tuple[np.ndarray, np.ndarray]] = []
        # skip_stable: sound bounds known from elsewhere for some layers' pre-activations (layer index -> (lo, hi)),
        # intersected with the interval ones before the unstable rows are picked
        self.prior: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def add_layer_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bound the next layer's pre-activation (see _crown_bounds, and skip_stable) and store its (adaptive) relaxation."""
        k = len(self.bounds)
        P, h = self.first_b.shape[0], self.layers[k].W.shape[0]
        if self.skip_stable and k > 0 and not self.layers[k].linear:
            lo, hi = self._interval_bounds(k)
            if k in self.prior:
                lo, hi = np.maximum(lo, self.prior[k][0]), np.minimum(hi, self.prior[k][1])
            unstable = self.layers[k].activation.inexact(lo, hi)
            groups = [np.arange(P)]
            if _ROW_GROUPS > 1 and P >= _ROW_GROUPS * 16:  # pieces of similar counts together: little padding
                groups = np.array_split(np.argsort(unstable.sum(axis=1), kind="stable"), _ROW_GROUPS)
            for pieces in groups:
                rows = _unstable_rows(unstable[pieces])
                if rows.shape[1]:
                    C = np.zeros((len(pieces), rows.shape[1], h))
                    np.put_along_axis(C, rows[:, :, None], 1.0, axis=2)
                    r_lo, r_hi = (self if len(groups) == 1 else self._pieces(pieces))._crown_bounds(k, C, rows)
                    p_lo, p_hi = lo[pieces], hi[pieces]
                    np.put_along_axis(p_lo, rows, np.maximum(np.take_along_axis(p_lo, rows, 1), r_lo), axis=1)
                    np.put_along_axis(p_hi, rows, np.minimum(np.take_along_axis(p_hi, rows, 1), r_hi), axis=1)
                    lo[pieces], hi[pieces] = p_lo, p_hi
        else:
            lo, hi = self._crown_bounds(k, np.broadcast_to(np.eye(h), (P, h, h)))
        slack = _BOUND_SLACK * (np.abs(lo) + np.abs(hi) + 1.0)
        lo, hi = lo - slack, hi + slack
        self.bounds.append((lo, hi))
        self.relax.append(_relaxation(lo, hi, self.layers[k], "adaptive"))
        return lo, hi

    def _pieces(self, pieces: np.ndarray) -> Crown:
        """The same bounds computation restricted to those pieces (the per-piece arrays sliced, the layers shared)."""
        part = copy.copy(self)
        part.first_A, part.first_Z, part.first_b, part.V = (
            self.first_A[pieces],
            self.first_Z[pieces],
            self.first_b[pieces],
            self.V[pieces],
        )
        part.relax = [tuple(None if a is None else a[pieces] for a in r) for r in self.relax]
        part.bounds = [(lo[pieces], hi[pieces]) for lo, hi in self.bounds]
        return part

    def _crown_bounds(self, k: int, C: np.ndarray, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Concrete bounds of C z_k (C: (P, o, h_k); rows: see backward) by CROWN; intermediate="best": intersected
        with those of the earlier layers relaxed with every lower slope of _EXTRA_SLOPES (each a valid bound, so
        their intersection is one); alpha from alpha_from on: also with the optimised slopes'."""
        lo, hi = self.backward(k, C, self.relax, rows).concrete()
        if self.intermediate == "best" and k > 0:
            for slope in _EXTRA_SLOPES:
                relax = [
                    _relaxation(l, u, layer, slope) for (l, u), layer in zip(self.bounds, self.layers, strict=False)
                ]  # the layers bounded so far: a prefix of the layers
                other_lo, other_hi = self.backward(k, C, relax, rows).concrete()
                lo, hi = np.maximum(lo, other_lo), np.minimum(hi, other_hi)
        if self.alpha is not None and k >= self.alpha_from:  # any slope in [0, 1] is valid: intersect
            a_lo, a_hi = optimise(self, k, C, self.relax, concrete_objective, self.alpha).concrete()
            lo, hi = np.maximum(lo, a_lo), np.minimum(hi, a_hi)
        return lo, hi

    def _interval_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Interval arithmetic of layer k from the bounds of layer k - 1 (P, h_k), widened by a bound on the
        float round-off of the products (2 h eps of the magnitudes summed)."""
        lo, hi = self.bounds[k - 1]
        lo, hi = self.layers[k - 1].activation.interval(lo, hi)
        W, b = self.layers[k].W, self.layers[k].b
        mid, rad = (lo + hi) / 2, (hi - lo) / 2
        centre, spread = mid @ W.T + b, rad @ np.abs(W).T
        round_off = 2 * W.shape[1] * np.finfo(float).eps * ((np.abs(mid) + rad) @ np.abs(W).T + np.abs(b))
        return centre - spread - round_off, centre + spread + round_off

    def output(self, lower_slope: str, objective=None) -> AffineBounds:
        """Affine bounds of the last layer, whose intermediate relaxations use `lower_slope` (with alpha: as the
        start of the optimisation of `objective`, by default the concrete bounds' widths; see optimise)."""
        while len(self.bounds) < len(self.layers) - 1:
            self.add_layer_bounds()
        relax = [
            _relaxation(lo, hi, layer, lower_slope) for (lo, hi), layer in zip(self.bounds, self.layers, strict=False)
        ]  # every hidden layer is bounded: all layers but the last
        k = len(self.layers) - 1
        P, h = self.first_b.shape[0], self.layers[k].W.shape[0]
        C = np.broadcast_to(np.eye(h), (P, h, h))
        if self.alpha is not None and not (
            isinstance(objective, str) and objective == "none"
        ):  # "none": only the intermediate bounds
            return optimise(self, k, C, relax, objective or concrete_objective, self.alpha)
        return self.backward(k, C, relax)

    def backward(self, k: int, C: np.ndarray, relax, rows: np.ndarray | None = None) -> AffineBounds:
        """Back-substitute the objective C z_k (C: (P, o, h_k)) to an affine function of xi; rows (P, o): C is the
        selection of those neurons of z_k, taken from the layer's weights directly (C is then not read)."""
        for j in range(k, 0, -1):
            W, b = self.layers[j].W, self.layers[j].b
            if j == k and rows is not None:
                up = lw = W[rows]  # coefficients on a_{k-1}
                up_b = lw_b = b[rows]
            elif j == k:
                up = lw = C @ W
                up_b = lw_b = C @ b
            else:
                up_b, lw_b = up_b + up @ b, lw_b + lw @ b
                up, lw = up @ W, lw @ W  # coefficients on a_{j-1}
            su, tu, sl, tl = relax[j - 1]
            up_pos, lw_neg = np.maximum(up, 0.0), np.minimum(lw, 0.0)
            up_b = up_b + (up_pos @ tu[:, :, None])[..., 0]
            lw_b = lw_b + (lw_neg @ tu[:, :, None])[..., 0]
            if tl is not None:  # the lower relaxation's intercept, on the other sign of each coefficient
                up_b = up_b + ((up - up_pos) @ tl[:, :, None])[..., 0]
                lw_b = lw_b + ((lw - lw_neg) @ tl[:, :, None])[..., 0]
            up_pos *= (su - sl)[:, None, :]  # up_pos su + up_neg sl = up sl + up_pos (su - sl)
            lw_neg *= (su - sl)[:, None, :]  # lw_pos sl + lw_neg su = lw sl + lw_neg (su - sl)
            up, lw = up * sl[:, None, :] + up_pos, lw * sl[:, None, :] + lw_neg
        if k == 0:
            up = lw = C
            up_b = lw_b = np.zeros(C.shape[:2])
        up_b = up_b + np.einsum("poh,ph->po", up, self.first_b)
        lw_b = lw_b + np.einsum("poh,ph->po", lw, self.first_b)
        return AffineBounds(
            lw @ self.first_A, lw @ self.first_Z, lw_b, up @ self.first_A, up @ self.first_Z, up_b, self.V
        )


def controller_bounds(
    layers: list[Layer],
    u_lo: np.ndarray,
    u_hi: np.ndarray,
    inputs: tuple[np.ndarray, ...],
    lower_slope: str,
    intermediate: str = "adaptive",
    alpha: Alpha | None = None,
    objective=None,
) -> AffineBounds:
    """Affine bounds, in (xi, z), of clip(net(c + G xi + M z), u_lo, u_hi); inputs = (c, G, M, V); intermediate:
    "adaptive" (CROWN's pre-activation bounds) or "best" (intersected over several lower slopes, see Crown);
    alpha: alpha-CROWN on the layers alpha.layers names, the output's slopes minimising `objective` (see optimise;
    default: the concrete bounds' widths)."""
    if np.any(np.isnan(u_lo)) or np.any(np.isnan(u_hi)):  # an infinite limit is no limit; NaN is not one of those
        raise ReachFailure("the input limits u_lo, u_hi contain NaN")

    def crown(net: list[Layer]) -> Crown:
        start = {"output": len(net) - 1, "clip": len(net) - 3, "all": 1}[alpha.layers] if alpha is not None else None
        return Crown(net, *inputs, intermediate, alpha, start, skip_stable=True)

    if np.all(np.isfinite(u_lo)) and np.all(np.isfinite(u_hi)):
        return crown(clipped_layers(layers, u_lo, u_hi)).output(lower_slope, objective)
    raw = Crown(layers, *inputs, intermediate, skip_stable=True)
    while len(raw.bounds) < len(layers):
        raw_lo, raw_hi = raw.add_layer_bounds()
    lo, hi = finite_clip(u_lo, u_hi, raw_lo.min(axis=0), raw_hi.max(axis=0))
    return crown(clipped_layers(layers, lo, hi)).output(lower_slope, objective)


# ---- alpha-CROWN: lower slopes optimised by projected gradient (numpy, analytic gradient) ---------------------
# Any lower slope in [0, 1] of an unstable ReLU (in [alpha, 1] of a leaky ReLU) gives a valid lower relaxation, so every iterate is a sound bound
# and the optimisation only decides which sound bound is kept. Slopes are per piece, per bounded row (output or
# neuron) and per bound direction (upper / lower path), as in alpha-CROWN (Xu et al. 2021); the gradient is that
# of the affine bounds' closed-form objective with the ReLU sign patterns held fixed (exact almost everywhere).


@dataclass
class Alpha:
    """alpha-CROWN settings: `steps` Adam iterations of step size `lr` (0: off); `layers`: which bounds are
    optimised, "output" (the clipped controller output only), "clip" (also the raw output and the clip layers'
    pre-activations), "all" (also every hidden layer's pre-activation bounds)."""

    steps: int = 0
    lr: float = 0.2
    layers: str = "clip"


def concrete_objective(bnd: AffineBounds):
    """Sum of (upper - lower) concrete bounds per row: value (P, o) and gradients (gA_u, gb_u, gA_l, gb_l)."""
    lo, hi = bnd.concrete()
    one = np.ones_like(lo)
    return hi - lo, (np.sign(bnd.upper_A), one, np.sign(bnd.lower_A), -one)


def _path(crown: Crown, k: int, C: np.ndarray, relax, slopes, upper: bool):
    """One direction of the back-substitution of C z_k with lower slopes `slopes` ((P, o, h) per layer):
    (coefficients on z_0, bias, the coefficients w_j on a_{j-1} of every layer j = k..1)."""
    v, bias, ws = C, np.zeros(C.shape[:2]), []
    for j in range(k, 0, -1):
        W, b = crown.layers[j].W, crown.layers[j].b
        bias = bias + v @ b
        w = v @ W
        su, tu, _, _ = relax[j - 1]
        pos, neg = np.maximum(w, 0.0), np.minimum(w, 0.0)
        if upper:
            bias = bias + (pos * tu[:, None, :]).sum(-1)
            v = pos * su[:, None, :] + neg * slopes[j - 1]
        else:
            bias = bias + (neg * tu[:, None, :]).sum(-1)
            v = pos * slopes[j - 1] + neg * su[:, None, :]
        ws.append(w)
    return v, bias, ws[::-1]  # ws[j - 1]: layer j


def _path_gradient(crown: Crown, k: int, relax, slopes, upper: bool, ws, gA: np.ndarray, gb: np.ndarray):
    """Gradient of <gA, A> + <gb, b> (A = v_0 first_A, b = bias + v_0 first_b) with respect to every layer's slopes."""
    g_v = np.einsum("poq,phq->poh", gA, crown.first_A) + gb[:, :, None] * crown.first_b[:, None, :]
    grads = []
    for j in range(1, k + 1):
        w, (su, tu, _, _), sl = ws[j - 1], relax[j - 1], slopes[j - 1]
        pos = w > 0
        if upper:
            grads.append(g_v * np.minimum(w, 0.0))
            g_w = g_v * np.where(pos, su[:, None, :], sl) + gb[:, :, None] * np.where(pos, tu[:, None, :], 0.0)
        else:
            grads.append(g_v * np.maximum(w, 0.0))
            g_w = g_v * np.where(pos, sl, su[:, None, :]) + gb[:, :, None] * np.where(pos, 0.0, tu[:, None, :])
        W, b = crown.layers[j].W, crown.layers[j].b
        g_v = g_w @ W.T + gb[:, :, None] * b
    return grads


def optimise(crown: Crown, k: int, C: np.ndarray, relax, objective, alpha: Alpha) -> AffineBounds:
    """Bounds of C z_k after alpha.steps projected Adam steps on the lower slopes of the unstable ReLUs, starting
    from relax's; the best iterate per piece and row (by objective's value, which may be (P, o) or (P, 1)) is kept,
    the start included, so the result is never worse than the start by that measure. objective(bnd) -> (value,
    (gA_u, gb_u, gA_l, gb_l)): the value and its gradients with respect to the bounds' A and b."""
    P, o = C.shape[:2]
    free = [
        layer.activation.inexact(lo, hi)[:, None, :] & np.ones((1, o, 1), bool)
        if not layer.linear
        else np.zeros((P, o, lo.shape[1]), bool)
        for (lo, hi), layer in zip(crown.bounds[:k], crown.layers[:k], strict=True)
    ]
    ranges = [layer.activation.lower_slopes or (1.0, 1.0) for layer in crown.layers[:k]]  # (1, 1): not free
    start = [np.broadcast_to(sl[:, None, :], (P, o, sl.shape[1])).copy() for _, _, sl, _ in relax]
    slopes = {True: [s.copy() for s in start], False: [s.copy() for s in start]}
    moments = {d: [(np.zeros_like(s), np.zeros_like(s)) for s in start] for d in (True, False)}
    best, best_val = None, None
    for it in range(alpha.steps + 1):
        (vu, bu, wu), (vl, bl, wl) = (_path(crown, k, C, relax, slopes[d], d) for d in (True, False))
        bnd = AffineBounds(
            vl @ crown.first_A,
            vl @ crown.first_Z,
            bl + np.einsum("poh,ph->po", vl, crown.first_b),
            vu @ crown.first_A,
            vu @ crown.first_Z,
            bu + np.einsum("poh,ph->po", vu, crown.first_b),
            crown.V,
        )
        val, (gAu, gbu, gAl, gbl) = objective(bnd)
        val = np.broadcast_to(val, (P, o)) if val.ndim == 2 else np.broadcast_to(val[:, None], (P, o))
        if best is None:
            best, best_val = bnd, val.copy()
        else:
            better = val < best_val
            best_val = np.where(better, val, best_val)
            best = AffineBounds(
                *(
                    np.where(better[..., None], new, old)
                    for new, old in ((bnd.lower_A, best.lower_A), (bnd.lower_Z, best.lower_Z))
                ),
                np.where(better, bnd.lower_b, best.lower_b),
                *(
                    np.where(better[..., None], new, old)
                    for new, old in ((bnd.upper_A, best.upper_A), (bnd.upper_Z, best.upper_Z))
                ),
                np.where(better, bnd.upper_b, best.upper_b),
                crown.V,
            )
        if it == alpha.steps:
            break
        for d, ws, gA, gb in ((True, wu, gAu, gbu), (False, wl, gAl, gbl)):
            for j, g in enumerate(_path_gradient(crown, k, relax, slopes[d], d, ws, gA, gb)):
                m, v2 = moments[d][j]
                m *= 0.9
                m += 0.1 * g
                v2 *= 0.999
                v2 += 0.001 * g * g
                m_hat, v_hat = m / (1 - 0.9 ** (it + 1)), v2 / (1 - 0.999 ** (it + 1))
                step_ = alpha.lr * m_hat / (np.sqrt(v_hat) + 1e-12)
                slopes[d][j] = np.where(free[j], np.clip(slopes[d][j] - step_, *ranges[j]), slopes[d][j])
    return best
