"""The clipped controller in Reach-SDP's lifted coordinates, and its pre-activation bounds.

z = [x; y; 1] stacks the state x (n), the output y of every ReLU (the hidden layers, then the
ReLUs that model the input clipping) and a constant 1. Every pre-activation p_j and every ReLU
output y_j is a linear function of z, and so is the clipped control:
    clip(u, lo, hi) = lo + relu(u - lo) - relu(u - hi)
(one ReLU per finite limit: an infinite side needs none).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from nnltl.errors import ConfigError
from nnltl.problem.layers import Dense
from nnltl.problem.network import NNController
from nnltl.reach.backend import ReachFailure
from nnltl_plugins.reach.crown import Crown, require_finite

Layer = Dense
# Outward slack of the interval pre-activation bounds (relative to |bound|, and absolute), so that
# bounds carrying float round-off still enclose the true pre-activations (as CROWN's own slack).
_BOUND_SLACK = 1e-12


def merge_affine(layers: list[Layer]) -> list[Layer]:
    """Fold affine layers that have no ReLU after them into the next layer (the last one stays)."""
    out: list[Layer] = []
    for layer in layers:
        W, b = layer.W, layer.b
        if out and out[-1].linear:
            before = out.pop()
            W, b = W @ before.W, W @ before.b + b
        out.append(Dense(W, b, layer.activation))
    return out


@dataclass(frozen=True)
class LiftedNetwork:
    """Rows over z of every pre-activation (`pre`), ReLU output (`post`), clipped control (`control`) and
    coordinate of z that stands for a ReLU (`coord`: y_j of a `free` neuron, e_j of a `flipped` one)."""

    layers: list[Layer]  # merged affine layers of the raw network (no clipping)
    n: int  # states
    pre: np.ndarray  # (N, D)
    post: np.ndarray  # (N, D)
    control: np.ndarray  # (m, D)
    layer_of: np.ndarray  # (N,) index of the ReLU layer of each neuron (clip ReLUs: one layer after the last)
    clip_input: np.ndarray  # (k,) the control component of each clip ReLU
    clip_offset: np.ndarray  # (k,) its limit: pre-activation = u_i - offset
    free: np.ndarray  # (N,) bool: y_j is a coordinate of z (else an affine function of earlier ones)
    flipped: np.ndarray  # (N,) bool: y_j = p_j + e_j with e_j = relu(-p_j) a coordinate of z (mostly active)
    coord: np.ndarray  # (K, D): the coordinates of free and flipped neurons, in neuron order (unit rows before scaling)

    @property
    def dim(self) -> int:
        """D = n + N + 1."""
        return self.pre.shape[1]

    @property
    def n_neurons(self) -> int:
        return self.pre.shape[0]

    @property
    def coordinates(self) -> np.ndarray:
        """The neurons that have a coordinate in z (free and flipped), in the order of the rows of `coord`."""
        return np.flatnonzero(self.free | self.flipped)

    def coordinate_bounds(self, p_lo: np.ndarray, p_hi: np.ndarray) -> np.ndarray:
        """Upper bounds of those coordinates (all are >= 0): y_j <= max(p_hi, 0), e_j <= -p_lo."""
        return np.where(self.flipped, -p_lo, np.maximum(p_hi, 0.0))[self.coordinates]

    @classmethod
    def build(cls, controller: NNController, u_lo: np.ndarray, u_hi: np.ndarray) -> LiftedNetwork:
        if np.any(np.isnan(u_lo)) or np.any(np.isnan(u_hi)):  # an infinite limit needs no ReLU; NaN is no such limit
            raise ReachFailure("the input limits u_lo, u_hi contain NaN")
        layers = merge_affine(controller.layers())
        other = sorted({layer.activation.name for layer in layers if not layer.linear} - {"relu"})
        if other:  # the QCs model y = relu(p)
            raise ConfigError(f"reach=sdp models ReLU activations only, not {', '.join(other)}")
        n = controller.in_dim
        relu_layers = layers if not layers[-1].linear else layers[:-1]
        finite_lo, finite_hi = np.flatnonzero(np.isfinite(u_lo)), np.flatnonzero(np.isfinite(u_hi))
        n_hidden = sum(layer.W.shape[0] for layer in relu_layers)
        N = n_hidden + finite_lo.size + finite_hi.size
        D = n + N + 1
        const = D - 1
        pre, post = np.zeros((N, D)), np.zeros((N, D))
        layer_of = np.zeros(N, dtype=int)
        prev = np.arange(n)  # columns of the current layer's input
        row = 0
        for k, layer in enumerate(relu_layers):
            W, b = layer.W, layer.b
            h = W.shape[0]
            rows = np.arange(row, row + h)
            pre[np.ix_(rows, prev)] = W
            pre[rows, const] = b
            cols = n + rows
            post[rows, cols] = 1.0
            layer_of[rows] = k
            prev, row = cols, row + h
        u_rows = np.zeros((controller.out_dim, D))
        if not layers[-1].linear:
            u_rows[:, prev] = np.eye(prev.size)
        else:
            u_rows[:, prev] = layers[-1].W
            u_rows[:, const] = layers[-1].b
        control = u_rows.copy()
        clip_input, clip_offset = [], []
        for i in finite_lo:  # + relu(u_i - lo_i), and the constant lo_i replaces u_i
            pre[row] = u_rows[i]
            pre[row, const] -= u_lo[i]
            post[row, n + row] = 1.0
            control[i] = 0.0
            control[i, const] = u_lo[i]
            control[i, n + row] = 1.0
            clip_input.append(i), clip_offset.append(u_lo[i])
            row += 1
        for i in finite_hi:  # - relu(u_i - hi_i)
            pre[row] = u_rows[i]
            pre[row, const] -= u_hi[i]
            post[row, n + row] = 1.0
            control[i, n + row] -= 1.0
            clip_input.append(i), clip_offset.append(u_hi[i])
            row += 1
        layer_of[n_hidden:] = len(relu_layers)
        clip = (np.array(clip_input, dtype=int), np.array(clip_offset))
        return cls(
            layers, n, pre, post, control, layer_of, *clip, np.ones(N, dtype=bool), np.zeros(N, dtype=bool), post.copy()
        )

    def reduce(self, p_lo: np.ndarray, p_hi: np.ndarray) -> LiftedNetwork:
        """The same network in z' = [x; a coordinate per unstable ReLU; 1], given pre-activation bounds.

        An inactive ReLU (p_hi <= 0) outputs 0 and an active one (p_lo >= 0) outputs p: exactly,
        so they leave z (Reach-SDP's I- and I+ sets). This also keeps the SDP well posed: a
        coordinate that is identically 0 has no strictly feasible moment matrix. For the same reason an
        unstable ReLU gets the coordinate of the smaller range: its output y in [0, p_hi] (`free`), or, if it
        is mostly active (-p_lo < p_hi: `flipped`), e = relu(-p) in [0, -p_lo] with y = p + e (QCs: see
        add_network_qcs). A ReLU that is almost always active is nearly linear, and y / p_hi is then p / p_hi
        up to -p_lo / p_hi: a nearly dependent coordinate, on which Clarabel ended OPTIMAL_INACCURATE (the paper
        example at xi2's step 2: bounds [-1.2e-8, 0.2]); e is not. Flipping is exact (the same relaxation).
        """
        require_finite("pre-activation bounds", p_lo, p_hi)  # a NaN bound is neither active nor unstable
        unstable = (p_lo < 0) & (p_hi > 0)
        flipped = unstable & (-p_lo < p_hi)
        free = unstable & ~flipped
        N, n, D = self.n_neurons, self.n, self.dim
        D_red = n + int(unstable.sum()) + 1
        phi = np.zeros((D, D_red))  # z = phi z'
        phi[:n, :n] = np.eye(n)
        phi[-1, -1] = 1.0
        col = n
        for j in range(N):  # neurons are in layer order: pre_j only reads rows of phi set before
            row = n + j
            if p_lo[j] >= 0 or flipped[j]:
                phi[row] = self.pre[j] @ phi
            if unstable[j]:
                phi[row, col] = 1.0  # y = e (free) or y = p + e (flipped); column col of phi is still 0 here
                col += 1
        coord = np.eye(D_red)[n:-1]
        return LiftedNetwork(
            self.layers,
            n,
            self.pre @ phi,
            self.post @ phi,
            self.control @ phi,
            self.layer_of,
            self.clip_input,
            self.clip_offset,
            free,
            flipped,
            coord,
        )

    def transform(self, S: np.ndarray) -> LiftedNetwork:
        """The same network in coordinates z' with z = S z' (every row r.z becomes (r S).z')."""
        return replace(self, pre=self.pre @ S, post=self.post @ S, control=self.control @ S, coord=self.coord @ S)

    def neuron_bounds(
        self, lo: np.ndarray, hi: np.ndarray, method: str, zonotopes: list[tuple[np.ndarray, np.ndarray]] = ()
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sound bounds of every pre-activation p_j for x in the box [lo, hi] (interval or CROWN/LP) and in each of the
        `zonotopes` (c, G), {c + G xi : |xi|_inf <= 1}: with lp, CROWN's bounds over each, intersected."""
        if method == "interval":
            per_layer = _interval_layers(self.layers, lo, hi)
        elif method == "lp":
            per_layer = _crown_layers(self.layers, (lo + hi) / 2, np.diag((hi - lo) / 2))
            for zonotope in zonotopes:
                other = _crown_layers(self.layers, *zonotope)
                per_layer = [
                    (np.maximum(a, c), np.minimum(b, d)) for (a, b), (c, d) in zip(per_layer, other, strict=True)
                ]
        else:
            raise ConfigError(f"reach.bounds must be interval or lp, not {method!r}")
        pieces = per_layer if not self.layers[-1].linear else per_layer[:-1]
        u_lo, u_hi = self.layers[-1].activation.interval(*per_layer[-1])
        p_lo = np.concatenate([p[0] for p in pieces] + [u_lo[self.clip_input] - self.clip_offset])
        p_hi = np.concatenate([p[1] for p in pieces] + [u_hi[self.clip_input] - self.clip_offset])
        slack = _BOUND_SLACK * (np.abs(p_lo) + np.abs(p_hi) + 1.0)
        p_lo, p_hi = p_lo - slack, p_hi + slack
        require_finite(f"{method} pre-activation bounds", p_lo, p_hi)
        if np.any(p_lo > p_hi):  # the sets share no point: one of them does not contain the states it stands for
            raise ReachFailure("pre-activation bounds over the box and the zonotopes are disjoint")
        return p_lo, p_hi


def _crown_layers(layers: list[Layer], c: np.ndarray, G: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """CROWN's pre-activation bounds of every layer over the zonotope {c + G xi : |xi|_inf <= 1}."""
    n = c.size
    crown = Crown(layers, c[None], G[None], np.zeros((1, n, 0)), np.zeros((1, 1, 0)))
    return [tuple(a[0] for a in crown.add_layer_bounds()) for _ in layers]


def parallelotope_zonotope(W: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """A zonotope (c, G) that contains {x : lo <= W x <= hi} (W square), or None if W is too ill-conditioned.

    With Gt ~ W^-1 (computed) and W Gt = I + E, every such x is Gt w' with w' = (I + E)^-1 W x, and
    |w' - W x|_inf <= e / (1 - e) |W x|_inf for e >= |E|_inf (E's own round-off included). The generators
    Gt diag(r + delta) are followed by an axis-aligned pad covering the round-off of forming c and G.
    """
    n = W.shape[0]
    eps = np.finfo(float).eps
    try:
        Gt = np.linalg.inv(W)
    except np.linalg.LinAlgError:
        return None
    E = W @ Gt - np.eye(n)
    e = float(np.abs(E).sum(axis=1).max() + (n + 2) * eps * (np.abs(W) @ np.abs(Gt)).sum(axis=1).max())
    if not (np.all(np.isfinite(Gt)) and e < 0.5):
        return None
    m = (lo + hi) / 2
    r = (hi - lo) / 2 + eps * (np.abs(lo) + np.abs(hi))
    delta = 2.0 * e / (1.0 - e) * float(np.maximum(np.abs(lo), np.abs(hi)).max())
    c, G = Gt @ m, Gt * (r + delta)
    pad = (n + 2) * eps * (np.abs(Gt) @ (np.abs(m) + r + delta)) + np.finfo(float).tiny
    return c, np.hstack([G, np.diag(pad)])


def scaling_matrix(x_lo: np.ndarray, x_hi: np.ndarray, y_hi: np.ndarray) -> np.ndarray:
    """S with z = S z' for z = [x; y; 1] (y: the ReLU coordinates, y_hi their upper bounds from
    coordinate_bounds): x = c + diag(r) x' (c, r: centre and half-widths of the box [x_lo, x_hi]) and
    y = diag(y_hi) y', so that x' lies in [-1, 1]^n and y' in [0, 1] on the box.

    A congruence of the LMI, so the SDP is the same problem with O(1) entries (better conditioned).
    A side of zero width keeps its unit scale (r = 1): any invertible S is exact.
    """
    n, k = x_lo.size, y_hi.size
    c, r = (x_lo + x_hi) / 2, (x_hi - x_lo) / 2
    r = np.where(r > 0, r, 1.0)
    y = np.where(y_hi > 0, y_hi, 1.0)
    S = np.zeros((n + k + 1, n + k + 1))
    S[:n, :n] = np.diag(r)
    S[:n, -1] = c
    S[n:-1, n:-1] = np.diag(y)
    S[-1, -1] = 1.0
    return S


def _interval_layers(layers: list[Layer], lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Interval pre-activation bounds of every layer (padded outward for round-off)."""
    out = []
    for layer in layers:
        mid, rad = layer.W @ ((lo + hi) / 2) + layer.b, np.abs(layer.W) @ ((hi - lo) / 2)
        slack = _BOUND_SLACK * (np.abs(mid) + rad + 1.0)
        lo, hi = mid - rad - slack, mid + rad + slack
        out.append((lo, hi))
        lo, hi = layer.activation.interval(lo, hi)
    return out


def chord(p_lo: np.ndarray, p_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, tau) with relu(p) <= sigma p + tau on [p_lo, p_hi]: 0 if inactive, p if active, else the chord."""
    require_finite("pre-activation bounds", p_lo, p_hi)
    unstable = (p_lo < 0) & (p_hi > 0)
    width = np.where(unstable, p_hi - p_lo, 1.0)
    sigma = np.where(unstable, p_hi / width, (p_lo >= 0).astype(float))
    tau = np.where(unstable, -sigma * p_lo, 0.0)
    tau = np.where(unstable, tau + 1e-12 * (np.abs(p_lo) + np.abs(p_hi)), tau)  # round the intercept up
    return sigma, tau
