"""Batched zonotope states of the closed loop, carried step to step (no re-boxing).

A state of partition p is S_p = {c_p + G_p xi + M_p z : xi in [-1, 1]^q, z in conv(V_p)} (+)
box(pad_p): the generators carry the correlation between steps, M z the exact image of a
polytope initial set (n0 = 0 columns for zonotope inputs), the pad box the outward round-off
cover and what order reduction boxed. One step maps it through the CROWN relaxation of the
clipped controller and the exact linear dynamics (the pad's image becomes n generators, so a
box is never re-boxed unless order reduction picks those generators again):
  u = K xi + L z + k + diag(e) eta,  x' = A x + B u + c_sys,
where (K, L, k) is the mid affine form of the lower and upper CROWN bounds and e its worst gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnltl.problem.layers import interval_network
from nnltl.problem.plant import LinearSystem
from nnltl.reach.plant_step import PlantStep
from nnltl.sets import Box, ConvexSet
from nnltl_plugins.reach.crown import Alpha, Layer, concrete_objective, controller_bounds, require_finite
from nnltl_plugins.reach.timesplit import split_controller_bounds


@dataclass
class ZonotopeBatch:
    """Centres (P, n), generators (P, n, q), pad-box radii (P, n), polytope maps (P, n, n0) and vertices (P, nv, n0);
    hull (P, 2, n) or None: per piece a box [hull[:, 0], hull[:, 1]] that also holds every state of the piece
    (InputBox), so each piece's states lie in its zonotope and that box."""

    c: np.ndarray
    G: np.ndarray
    pad: np.ndarray
    M: np.ndarray
    V: np.ndarray
    hull: np.ndarray | None = None

    @staticmethod
    def zonotopes(c: np.ndarray, G: np.ndarray) -> ZonotopeBatch:
        """Zonotope pieces {c_p + G_p xi} (no polytope part)."""
        P, n = c.shape
        return ZonotopeBatch(c, G, np.zeros_like(c), np.zeros((P, n, 0)), np.zeros((P, 1, 0)))

    def polytope_support(self, d: np.ndarray) -> np.ndarray:
        """max over z of d.(M_p z) for the rows of d (k, n): (P, k)."""
        return np.einsum("kn,pnj,pvj->pkv", d, self.M, self.V).max(-1)

    def bounds(self, dims: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per-piece bounds on dims (default: all), each (P, len(dims))."""
        dims = np.arange(self.c.shape[1]) if dims is None else dims
        eye = np.eye(self.c.shape[1])[dims]
        rad = np.abs(self.G[:, dims]).sum(-1) + self.pad[:, dims]
        if self.M.shape[2] == 0:  # no polytope part
            return self.c[:, dims] - rad, self.c[:, dims] + rad
        return self.c[:, dims] - rad - self.polytope_support(-eye), self.c[:, dims] + rad + self.polytope_support(eye)

    def full_generators(self) -> np.ndarray:
        """Generators with the pad box appended as n axis-aligned columns: (P, n, q + n)."""
        return np.concatenate([self.G, self.pad[:, :, None] * np.eye(self.c.shape[1])], axis=2)

    def take(self, rows: np.ndarray) -> ZonotopeBatch:
        return ZonotopeBatch(
            self.c[rows],
            self.G[rows],
            self.pad[rows],
            self.M[rows],
            self.V[rows],
            None if self.hull is None else self.hull[rows],
        )

    def hull_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-piece bounds of what the piece holds: its zonotope's box met with its hull box, each (P, n)."""
        lo, hi = self.bounds()
        return (lo, hi) if self.hull is None else _meet(lo, hi, self.hull[:, 0], self.hull[:, 1])

    def settled(self, round_off: tuple[float, float]) -> ZonotopeBatch:
        """The pieces as sets: each zonotope whose box lies in its hull box (up to round-off: where the zonotope is the
        tightest bound, the hull box is its box, summed in another order after order reduction), the others replaced by
        the meet of both boxes (a box piece, padded for the round-off of its centre and half-widths)."""
        plain = ZonotopeBatch(self.c, self.G, self.pad, self.M, self.V)
        if self.hull is None:
            return plain
        lo, hi = self.bounds()
        h_lo, h_hi = _meet(lo, hi, self.hull[:, 0], self.hull[:, 1])
        r_abs, r_rel = round_off
        tol = r_abs + r_rel * (np.abs(h_lo) + np.abs(h_hi))
        out = ~np.all((lo >= h_lo - tol) & (hi <= h_hi + tol), axis=1)
        if not out.any():
            return plain
        P, n, q = self.G.shape
        G = np.concatenate([self.G, np.zeros((P, n, max(n - q, 0)))], axis=2)
        box_G = np.zeros_like(G)
        box_G[:, :, :n] = ((h_hi - h_lo) / 2)[:, :, None] * np.eye(n)
        box_pad = tol
        pick = lambda a, b: np.where(out.reshape(-1, *([1] * (a.ndim - 1))), b, a)  # noqa: E731
        return ZonotopeBatch(
            pick(self.c, (h_lo + h_hi) / 2),
            pick(G, box_G),
            pick(self.pad, box_pad),
            pick(self.M, np.zeros_like(self.M)),
            self.V,
        )

    @staticmethod
    def concat(batches: list[ZonotopeBatch]) -> ZonotopeBatch:
        nv = max(b.V.shape[1] for b in batches)
        padded = [np.concatenate([b.V, np.repeat(b.V[:, :1], nv - b.V.shape[1], axis=1)], axis=1) for b in batches]
        fields = [np.concatenate([getattr(b, f) for b in batches]) for f in ("c", "G", "pad", "M")]
        hull = None  # pieces without a hull box get their zonotope's
        if any(b.hull is not None for b in batches):
            hull = np.concatenate([np.stack(b.hull_bounds(), axis=1) for b in batches])
        return ZonotopeBatch(*fields, np.concatenate(padded), hull)


def width_objective(A: np.ndarray, B: np.ndarray, G_in: np.ndarray, V: np.ndarray, kind: str):
    """alpha-CROWN's objective for the controller output's slopes (crown.optimise): "width", the next state's box
    widths sum_i w_i (|A G + B K|_1 + |B| e)_i, each dim weighted by 1 / its current width (scale-free); "gap",
    only the relaxation-gap part sum_i w_i (|B| e)_i; "concrete", the concrete output bounds' widths; "none", no
    optimisation of the output's slopes (crown.Crown.output)."""
    if kind in (
        "concrete",
        "none",
    ):  # "none": the output keeps lower_slope's slopes (only intermediate bounds optimised)
        return concrete_objective if kind == "concrete" else "none"
    width = 2.0 * np.abs(G_in).sum(-1)  # (P, n)
    w = 1.0 / (width + 1e-9 * (1.0 + width.max(axis=1, keepdims=True)))
    beta = np.einsum("pn,nm->pm", w, np.abs(B))  # (P, m): weight of each output's gap

    def objective(bnd):
        K, D = (bnd.lower_A + bnd.upper_A) / 2, bnd.upper_A - bnd.lower_A
        gap_z = np.einsum("pon,pvn->pov", bnd.upper_Z - bnd.lower_Z, V).max(-1)
        e = (bnd.upper_b - bnd.lower_b + np.abs(D).sum(-1) + gap_z) / 2
        val = (beta * e).sum(-1)
        g_gap = 0.5 * beta[:, :, None] * np.sign(D)
        gK = np.zeros_like(K)
        if kind == "width":
            img = A @ G_in + B @ K
            val = val + (w * np.abs(img).sum(-1)).sum(-1)
            gK = np.einsum("nm,pnq->pmq", B, np.sign(img) * w[:, :, None])
        return val, (0.5 * gK + g_gap, 0.5 * beta, 0.5 * gK - g_gap, -0.5 * beta)

    return objective


def step(
    z: ZonotopeBatch,
    layers: list[Layer],
    system: LinearSystem,
    t: int,
    lower_slope: str,
    round_off: tuple[float, float],
    intermediate: str = "adaptive",
    alpha: Alpha | None = None,
    alpha_objective: str = "width",
    time_splits: int = 0,
    known: ConvexSet | None = None,
) -> ZonotopeBatch:
    """The batch one step later (sound: every successor of every point of Z_p lies in the new Z_p); intermediate:
    how CROWN bounds the hidden pre-activations, alpha: alpha-CROWN's settings (crown.controller_bounds), its output
    slopes minimising alpha_objective (width_objective); time_splits > 0: the controller bounded on the 2^time_splits
    children of each piece and merged back (timesplit). Each piece also gets its hull box (InputBox.hull: never wider
    than what the input box allows); known: a set that holds every state at t (X0, the whole set's box), or None."""
    plant = PlantStep.at(system, t)
    A, B = plant.A, plant.B
    G_in = z.full_generators()
    optimised = alpha is not None and alpha.steps > 0
    if time_splits > 0:
        objective_for = (lambda G, V: width_objective(A, B, G, V, alpha_objective)) if optimised else None
        bnd = split_controller_bounds(
            layers,
            system.u_lo,
            system.u_hi,
            (z.c, G_in, z.M, z.V),
            lower_slope,
            intermediate,
            alpha,
            objective_for,
            time_splits,
        )
    else:
        objective = width_objective(A, B, G_in, z.V, alpha_objective) if optimised else None
        bnd = controller_bounds(
            layers, system.u_lo, system.u_hi, (z.c, G_in, z.M, z.V), lower_slope, intermediate, alpha, objective
        )
    K, L = (bnd.lower_A + bnd.upper_A) / 2, (bnd.lower_Z + bnd.upper_Z) / 2
    k = (bnd.lower_b + bnd.upper_b) / 2
    gap_z = np.einsum("pon,pvn->pov", bnd.upper_Z - bnd.lower_Z, z.V).max(-1)
    e = (bnd.upper_b - bnd.lower_b + np.abs(bnd.upper_A - bnd.lower_A).sum(-1) + gap_z) / 2
    nxt = successor(z, plant, K, L, k, e, round_off, t)
    box = InputBox(layers, system, t, z, known, round_off)
    box.narrow(*bnd.concrete())
    nxt.hull = box.hull(z, nxt)
    return nxt


def successor(
    z: ZonotopeBatch,
    plant: PlantStep,
    K: np.ndarray,
    L: np.ndarray,
    k: np.ndarray,
    e: np.ndarray,
    round_off: tuple[float, float],
    t: int,
) -> ZonotopeBatch:
    """The image of the batch under the plant for the relaxed input u = K xi + L z + k + diag(e) eta,
    padded outward for round-off (the relaxation gap e becomes m new generators along B's columns)."""
    q = z.G.shape[2]
    G_in = z.full_generators()
    A, B, c_sys = plant.A, plant.B, plant.c
    c_new, G_img, M_new, _ = plant.affine((z.c, G_in, z.M), (k, K, L))  # G_img: (P, n, q + n)
    err = B[None] * e[:, None, :]  # (P, n, m): the relaxation gap along the input directions
    r_abs, r_rel = round_off
    v_abs = np.abs(z.V).max(axis=1)[:, :, None]  # (P, n0, 1)
    magnitude = (
        np.abs(z.c) @ np.abs(A).T
        + np.abs(k) @ np.abs(B).T
        + np.abs(c_sys)
        + (np.abs(A) @ np.abs(G_in) + np.abs(B) @ np.abs(K)).sum(-1)
        + e @ np.abs(B).T
        + ((np.abs(A) @ np.abs(z.M) + np.abs(B) @ np.abs(L)) @ v_abs)[..., 0]
    )
    pad = r_abs + r_rel * magnitude  # round-off; the old pad's exact image becomes n generators (not re-boxed)
    require_finite(f"zonotope bounds at time {t + 1}", c_new, G_img, err, pad, M_new)
    return ZonotopeBatch(c_new, np.concatenate([G_img[:, :, :q], err, G_img[:, :, q:]], axis=2), pad, M_new, z.V)


class InputBox:
    """What the input box U allows each piece's successors: with S the piece's box (its zonotope's box met with its
    hull box and with `known`'s box) and I (u_lo, u_hi, each (P, m)) an interval of the clipped controller output on
    S within U (interval arithmetic, narrowed by any other sound bound), they lie in A S (+) B I (+) c by interval
    products (within interval arithmetic's step from S, and within the controller-free bound of the hull box), in
    A Z (+) B I (+) c (within the controller-free bound A Z (+) B U (+) c) and, for a `known` other than a box (X0 at
    the first step, which an ellipsoid's pieces only enclose), in A known (+) B I (+) c. `hull` meets these boxes."""

    def __init__(
        self,
        layers: list[Layer],
        system: LinearSystem,
        t: int,
        z: ZonotopeBatch,
        known: ConvexSet | None,
        round_off: tuple[float, float],
    ):
        lo, hi = z.hull_bounds()
        if known is not None:  # both hold every state of the piece: so does their meet (empty only by round-off)
            lo, hi = _meet(lo, hi, *known.bounds())
        self.known = None if isinstance(known, Box) else known
        self.s_lo, self.s_hi = lo, hi
        u_lo, u_hi = interval_network(layers, lo, hi, widen=True)
        self.u_lo, self.u_hi = system.clip(u_lo), system.clip(u_hi)
        self.plant, self.round_off = PlantStep.at(system, t), round_off

    def narrow(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Intersect the input interval with another sound bound (P, m) of the clipped output."""
        self.u_lo, self.u_hi = _meet(self.u_lo, self.u_hi, lo, hi)

    def hull(self, z: ZonotopeBatch, nxt: ZonotopeBatch) -> np.ndarray:
        """The hull box (P, 2, n) of the successors nxt of z: nxt's box met with those of A S (+) B I (+) c and
        A Z (+) B I (+) c, each padded for round-off. Each holds every successor of the piece, so their meet does."""
        plant = self.plant
        A, B, c = plant.A, plant.B, plant.c
        r_abs, r_rel = self.round_off
        mid_u, rad_u = (self.u_lo + self.u_hi) / 2, (self.u_hi - self.u_lo) / 2
        mid, rad = plant.box((self.s_lo + self.s_hi) / 2, (self.s_hi - self.s_lo) / 2, mid_u, rad_u)
        i_lo, i_hi = mid - rad, mid + rad
        lo, hi = _meet(*nxt.bounds(), i_lo - r_abs - r_rel * np.abs(i_lo), i_hi + r_abs + r_rel * np.abs(i_hi))
        if self.known is not None:  # known's exact support along the rows of A
            k_lo, k_hi = plant.support_box(self.known, mid_u, rad_u)
            lo, hi = _meet(lo, hi, k_lo - r_abs - r_rel * np.abs(k_lo), k_hi + r_abs + r_rel * np.abs(k_hi))
        G_in = z.full_generators()
        v_abs = np.abs(z.V).max(axis=1)[:, :, None]
        magnitude = (
            (np.abs(z.c) + np.abs(G_in).sum(-1) + (np.abs(z.M) @ v_abs)[..., 0]) @ np.abs(A).T
            + (np.abs(mid_u) + rad_u) @ np.abs(B).T
            + np.abs(c)
        )
        pad = plant.input_radius(rad_u) + r_abs + r_rel * magnitude  # B I's radius as an axis-aligned pad
        f_c, f_G, f_M, _ = plant.affine((z.c, G_in, z.M), (mid_u, None, None))
        free = ZonotopeBatch(f_c, f_G, pad, f_M, z.V)  # A Z (+) B I (+) c
        return np.stack(_meet(lo, hi, *free.bounds()), axis=1)


def _meet(lo: np.ndarray, hi: np.ndarray, lo2: np.ndarray, hi2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The intersection of two boxes that both hold the same non-empty set (where they do not meet, the gap is
    round-off: the bounds are then taken in order)."""
    a, b = np.maximum(lo, lo2), np.minimum(hi, hi2)
    return np.minimum(a, b), np.maximum(a, b)


def reduce_order(z: ZonotopeBatch, max_generators: int) -> ZonotopeBatch:
    """Girard's reduction: keep the max_generators - n most non-box-like generators, box the rest into the pad."""
    n, q = z.c.shape[1], z.G.shape[2]
    keep = max_generators - n
    if q <= keep:
        return z
    absG = np.abs(z.G)
    score = absG.sum(1) - absG.max(1)  # |g|_1 - |g|_inf: small for short or axis-aligned generators
    order = np.argsort(score, axis=1)
    boxed, kept = order[:, : q - keep], np.sort(order[:, q - keep :], axis=1)
    rows = np.arange(len(z.c))[:, None]
    pad = z.pad + absG.transpose(0, 2, 1)[rows, boxed].sum(axis=1)
    return ZonotopeBatch(z.c, z.G.transpose(0, 2, 1)[rows, kept].transpose(0, 2, 1), pad, z.M, z.V, z.hull)
