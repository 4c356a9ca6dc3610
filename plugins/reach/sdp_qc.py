"""Quadratic constraints (QCs) in the lifted coordinates z, assembled as one sparse affine map.

Every QC is a quadratic form z^T G z that is >= 0 (or == 0) for every true z, scaled by a
multiplier v_i (>= 0, or free for an equality). A coefficient may depend on data that changes
from step to step (pre-activation bounds, the offsets of the input polytope); it is then
G_i = G_i^0 + sum_k w_k[i] G_i^k with a few scalar "channels" w_k. The sum sum_i v_i G_i is
vec(K^0 v + sum_k K^k (w_k * v)): affine in v with each w_k a cvxpy Parameter (DPP), so a
problem is compiled once and re-solved with new data.

Coefficients are stored unsymmetrised (a b^T for the form (a.z)(b.z)); the LMI constrains
the symmetric part, and the numerical certificate check symmetrises.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import scipy.sparse as sp

from nnltl.errors import ConfigError
from nnltl_plugins.reach.sdp_network import LiftedNetwork
from nnltl_plugins.reach.settings import INPUT_PAIRS


@dataclass
class AffineQC:
    """sum_i v_i G_i as sparse maps: vec = K0 @ v + sum_k K[k] @ (w_k * v), row-major D x D."""

    dim: int
    K0: sp.csr_matrix
    K: dict[str, sp.csr_matrix]
    nonneg: np.ndarray  # (nv,) bool: multiplier sign constraint
    unit: np.ndarray  # (nv,) bool: the form is scaled to unit norm at every step (see QCBuilder.slot)
    bindings: dict[str, tuple[str, np.ndarray, np.ndarray]]  # channel -> (source, slots, source index)

    @property
    def size(self) -> int:
        return self.nonneg.size

    def scales(self, channels: dict[str, np.ndarray]) -> np.ndarray:
        """Per multiplier: 1 / |G_i| (Frobenius norm of the symmetric part) for unit slots, else 1."""
        G = self.K0 + sum((K @ sp.diags(channels[name]) for name, K in self.K.items()), sp.csr_matrix(self.K0.shape))
        perm = np.arange(self.dim * self.dim).reshape(self.dim, self.dim).T.ravel()  # row-major index of the transpose
        norm = np.sqrt(np.asarray(((G + G[perm]) / 2).power(2).sum(axis=0))).ravel()
        return np.where(self.unit & (norm > 0), 1.0 / np.where(norm > 0, norm, 1.0), 1.0)

    def channel_values(self, sources: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The value of every channel's parameter vector from this step's data."""
        out = {}
        for name, (source, slots, index) in self.bindings.items():
            w = np.zeros(self.size)
            w[slots] = sources[source][index]
            out[name] = w
        return out


class QCBuilder:
    """Collects multipliers and their coefficient forms."""

    def __init__(self, dim: int):
        self.dim = dim
        self._nonneg: list[bool] = []
        self._unit: list[bool] = []
        self._entries: dict[str | None, tuple[list, list, list]] = defaultdict(lambda: ([], [], []))
        self._bind: dict[str, tuple[str, list[int], list[int]]] = {}

    def slot(self, nonneg: bool = True, unit: bool = False) -> int:
        """A new multiplier (>= 0, or free). unit: its form is rescaled to unit norm (a positive rescaling of the
        multiplier: the same certificates), only for forms whose every term is computed without cancellation,
        so that their round-off stays relative to their norm and is not magnified."""
        self._nonneg.append(nonneg)
        self._unit.append(unit)
        return len(self._nonneg) - 1

    def add(self, slot: int, a: np.ndarray, b: np.ndarray, channel: str | None = None) -> None:
        """Add the form (a.z)(b.z) to the slot's coefficient (of `channel`, if given)."""
        ia, ib = np.flatnonzero(a), np.flatnonzero(b)
        rows, cols, vals = self._entries[channel]
        rows.append((ia[:, None] * self.dim + ib[None, :]).ravel())
        cols.append(np.full(ia.size * ib.size, slot))
        vals.append((a[ia][:, None] * b[ib][None, :]).ravel())

    def bind(self, slot: int, channel: str, source: str, index: int) -> None:
        """w_channel[slot] = sources[source][index] at every step."""
        src, slots, idx = self._bind.setdefault(channel, (source, [], []))
        if src != source:
            raise ValueError(f"channel {channel} is bound to source {src}, not {source}")
        slots.append(slot)
        idx.append(index)

    def build(self) -> AffineQC:
        nv, D2 = len(self._nonneg), self.dim * self.dim

        def matrix(channel):
            rows, cols, vals = self._entries.get(channel, ([], [], []))
            if not rows:
                return sp.csr_matrix((D2, nv))
            return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(D2, nv))

        channels = [c for c in self._entries if c is not None]
        missing = set(channels) ^ set(self._bind)
        if missing:
            raise ValueError(f"channels without both forms and bindings: {sorted(missing)}")
        bindings = {c: (s, np.array(sl, dtype=int), np.array(ix, dtype=int)) for c, (s, sl, ix) in self._bind.items()}
        flags = np.array(self._nonneg, dtype=bool), np.array(self._unit, dtype=bool)
        return AffineQC(self.dim, matrix(None), {c: matrix(c) for c in channels}, *flags, bindings)


def add_network_qcs(qc: QCBuilder, net: LiftedNetwork, coupling: str) -> None:
    """ReLU QCs y = relu(p) of every unstable (free or flipped) neuron, tightened by its bounds [lo, hi].

    Per free neuron: y (y - p) = 0 and the products of the chord sigma p + tau - y >= 0 with y
    and with y - p. Between unstable neurons (coupling): ((p_j - y_j) - (p_k - y_k)) (y_j - y_k) >= 0,
    the repeated-ReLU QC (both factors are monotone in p), over all pairs or pairs within one
    layer. Fixed neurons (inactive: y = 0, active: y = p) are exact in z (see LiftedNetwork.reduce).
    Left out: the product (p - lo)(hi - p) >= 0 (did not tighten the double-integrator benchmark;
    its dense coefficient slows the solver) and the linear forms y >= 0, y - p >= 0, the chord,
    p - lo >= 0, hi - p >= 0. Those are 5 forms per neuron in the D-dimensional space of linear
    forms of z (p - lo and hi - p are even non-negative combinations of the other three): mostly
    linearly dependent multipliers, a degenerate problem on which Clarabel stalled at
    OPTIMAL_INACCURATE (dual residual 1e-6..1e-8) on the quadrotor. Without them the
    double-integrator error (83.49 at t = 5) and the quadrotor's step-2 bounds are unchanged.
    A flipped neuron (mostly active: y = p + e, e = relu(-p) a coordinate; see LiftedNetwork.reduce)
    has the same QCs written in e, every factor computed without cancellation (no difference of terms
    larger than itself): y e = 0 and the products of (sigma - 1) p + tau - e >= 0 (the chord minus y;
    sigma - 1 = lo / (hi - lo)) with y and with e. Their norms scale with -lo and lo^2 (tiny for an almost
    always active ReLU), so they are rescaled to unit norm every step (else the solver needs multipliers of
    order 1 / lo^2); without cancellation their round-off stays relative to that norm. In the coupling its
    p - y is -e.
    """
    if coupling not in ("all", "layer", "none"):
        raise ConfigError(f"reach.coupling must be all, layer or none, not {coupling!r}")
    e = np.zeros(net.dim)
    e[-1] = 1.0
    for j in np.flatnonzero(net.free):
        R, S = net.pre[j], net.post[j]
        _form(qc, qc.slot(nonneg=False), j, [(S, S - R)])  # y (y - p) = 0
        for a in (S, S - R):  # (a . z) (sigma p + tau - y) >= 0
            _form(qc, qc.slot(), j, [(a, -S)], sigma=[(a, R)], tau=[(a, e)])
    for k, j in enumerate(net.coordinates):
        if not net.flipped[j]:
            continue
        E, R, Y = net.coord[k], net.pre[j], net.post[j]
        _form(qc, qc.slot(nonneg=False, unit=True), j, [(Y, E)])  # y e = 0
        for a in (Y, E):  # (a . z) ((sigma - 1) p + tau - e) >= 0
            _form(qc, qc.slot(unit=True), j, [(a, -E)], sigma1=[(a, R)], tau=[(a, e)])
    if coupling == "none":
        return
    minus_e = {j: -net.coord[k] for k, j in enumerate(net.coordinates) if net.flipped[j]}  # p - y of flipped neurons
    for j, k in combinations(net.coordinates, 2):
        if coupling == "layer" and net.layer_of[j] != net.layer_of[k]:
            continue
        gap = minus_e.get(j, net.pre[j] - net.post[j]) - minus_e.get(k, net.pre[k] - net.post[k])
        qc.add(qc.slot(), gap, net.post[j] - net.post[k])


def network_sources(
    net: LiftedNetwork, p_lo: np.ndarray, p_hi: np.ndarray, sigma: np.ndarray, tau: np.ndarray
) -> dict[str, np.ndarray]:
    """The per-neuron data the network QCs read: bounds, chord (sigma, tau) and, for flipped neurons, sigma - 1."""
    sigma1 = np.divide(p_lo, p_hi - p_lo, out=np.zeros_like(p_lo), where=net.flipped)  # not 1 - sigma: no cancellation
    return {"sigma": sigma, "tau": tau, "lo": p_lo, "hi": p_hi, "sigma1": sigma1}


def _form(qc: QCBuilder, slot: int, neuron: int, base: list, **channels: list) -> None:
    """Add base forms and per-channel forms to a slot; every channel reads the neuron's own value."""
    for a, b in base:
        qc.add(slot, a, b)
    for name, pairs in channels.items():
        for a, b in pairs:
            qc.add(slot, a, b, name)
        qc.bind(slot, name, name, neuron)


def add_polytope_input_qcs(qc: QCBuilder, facets: np.ndarray, pairs: str = "all") -> None:
    """x in {H x <= h}: (h_i - H_i x) >= 0 and products (h_i - H_i x)(h_j - H_j x) >= 0 (h: parameter) of the pairs
    i < j: `all` (Reach-SDP's), or `opposite`, only the pairs of opposite facets H_j = -H_i (the slab of each
    direction: for a box, the diagonal box QC). Fewer multipliers (24 facets: 12 pairs instead of 276), a little
    looser: measured 1 % wider after 8 steps on the quadrotor."""
    if pairs not in INPUT_PAIRS:
        raise ConfigError(f"reach.input_pairs must be one of {', '.join(INPUT_PAIRS)}, not {pairs!r}")
    m, n = facets.shape
    e = np.zeros(qc.dim)
    e[-1] = 1.0
    rows = np.zeros((m, qc.dim))
    rows[:, :n] = facets
    for i in range(m):
        s = qc.slot()
        qc.add(s, -rows[i], e), qc.add(s, e, e, "h_a"), qc.bind(s, "h_a", "h", i)
        for j in range(i + 1, m):
            if pairs == "opposite" and not np.array_equal(facets[j], -facets[i]):
                continue
            s = qc.slot()
            qc.add(s, rows[i], rows[j])
            qc.add(s, -e, rows[j], "h_a"), qc.bind(s, "h_a", "h", i)
            qc.add(s, -rows[i], e, "h_b"), qc.bind(s, "h_b", "h", j)
            qc.add(s, e, e, "hh"), qc.bind(s, "hh", "hh", i * m + j)
