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

from nnltl.systems import LinearSystem
from nnltl_plugins.reach.crown import Alpha, Layer, concrete_objective, controller_bounds, require_finite
from nnltl_plugins.reach.timesplit import split_controller_bounds


@dataclass
class ZonotopeBatch:
    """Centres (P, n), generators (P, n, q), pad-box radii (P, n), polytope maps (P, n, n0) and vertices (P, nv, n0)."""

    c: np.ndarray
    G: np.ndarray
    pad: np.ndarray
    M: np.ndarray
    V: np.ndarray

    @staticmethod
    def zonotopes(c: np.ndarray, G: np.ndarray) -> "ZonotopeBatch":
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
        return self.c[:, dims] - rad - self.polytope_support(-eye), self.c[:, dims] + rad + self.polytope_support(eye)

    def full_generators(self) -> np.ndarray:
        """Generators with the pad box appended as n axis-aligned columns: (P, n, q + n)."""
        return np.concatenate([self.G, self.pad[:, :, None] * np.eye(self.c.shape[1])], axis=2)

    def take(self, rows: np.ndarray) -> "ZonotopeBatch":
        return ZonotopeBatch(self.c[rows], self.G[rows], self.pad[rows], self.M[rows], self.V[rows])

    @staticmethod
    def concat(batches: list["ZonotopeBatch"]) -> "ZonotopeBatch":
        nv = max(b.V.shape[1] for b in batches)
        padded = [np.concatenate([b.V, np.repeat(b.V[:, :1], nv - b.V.shape[1], axis=1)], axis=1) for b in batches]
        fields = [np.concatenate([getattr(b, f) for b in batches]) for f in ("c", "G", "pad", "M")]
        return ZonotopeBatch(*fields, np.concatenate(padded))


ALPHA_OBJECTIVES = ("width", "gap", "concrete", "none")


def width_objective(A: np.ndarray, B: np.ndarray, G_in: np.ndarray, V: np.ndarray, kind: str):
    """alpha-CROWN's objective for the controller output's slopes (crown.optimise): "width", the next state's box
    widths sum_i w_i (|A G + B K|_1 + |B| e)_i, each dim weighted by 1 / its current width (scale-free); "gap",
    only the relaxation-gap part sum_i w_i (|B| e)_i; "concrete", the concrete output bounds' widths; "none", no
    optimisation of the output's slopes (crown.Crown.output)."""
    if kind in ("concrete", "none"):  # "none": the output keeps lower_slope's slopes (only intermediate bounds optimised)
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
    z: ZonotopeBatch, layers: list[Layer], system: LinearSystem, t: int, lower_slope: str, round_off: tuple[float, float],
    intermediate: str = "adaptive", alpha: Alpha | None = None, alpha_objective: str = "width", time_splits: int = 0,
) -> ZonotopeBatch:
    """The batch one step later (sound: every successor of every point of Z_p lies in the new Z_p); intermediate:
    how CROWN bounds the hidden pre-activations, alpha: alpha-CROWN's settings (crown.controller_bounds), its output
    slopes minimising alpha_objective (width_objective); time_splits > 0: the controller bounded on the 2^time_splits
    children of each piece and merged back (timesplit)."""
    A, B, c_sys = system.matrices(t)
    require_finite(f"system matrices A, B, c at time {t}", A, B, c_sys)
    n, q = z.c.shape[1], z.G.shape[2]
    G_in = z.full_generators()
    optimised = alpha is not None and alpha.steps > 0
    if time_splits > 0:
        objective_for = (lambda G, V: width_objective(A, B, G, V, alpha_objective)) if optimised else None
        bnd = split_controller_bounds(layers, system.u_lo, system.u_hi, (z.c, G_in, z.M, z.V), lower_slope, intermediate, alpha,
                                      objective_for, time_splits)
    else:
        objective = width_objective(A, B, G_in, z.V, alpha_objective) if optimised else None
        bnd = controller_bounds(layers, system.u_lo, system.u_hi, (z.c, G_in, z.M, z.V), lower_slope, intermediate, alpha, objective)
    K, L = (bnd.lower_A + bnd.upper_A) / 2, (bnd.lower_Z + bnd.upper_Z) / 2
    k = (bnd.lower_b + bnd.upper_b) / 2
    gap_z = np.einsum("pon,pvn->pov", bnd.upper_Z - bnd.lower_Z, z.V).max(-1)
    e = (bnd.upper_b - bnd.lower_b + np.abs(bnd.upper_A - bnd.lower_A).sum(-1) + gap_z) / 2
    c_new = z.c @ A.T + k @ B.T + c_sys
    G_img = A @ G_in + B @ K  # (P, n, q + n)
    M_new = A @ z.M + B @ L
    err = B[None] * e[:, None, :]  # (P, n, m): the relaxation gap along the input directions
    r_abs, r_rel = round_off
    v_abs = np.abs(z.V).max(axis=1)[:, :, None]  # (P, n0, 1)
    magnitude = (
        np.abs(z.c) @ np.abs(A).T + np.abs(k) @ np.abs(B).T + np.abs(c_sys)
        + (np.abs(A) @ np.abs(G_in) + np.abs(B) @ np.abs(K)).sum(-1) + e @ np.abs(B).T
        + ((np.abs(A) @ np.abs(z.M) + np.abs(B) @ np.abs(L)) @ v_abs)[..., 0]
    )
    pad = r_abs + r_rel * magnitude  # round-off; the old pad's exact image becomes n generators (not re-boxed)
    require_finite(f"zonotope bounds at time {t + 1}", c_new, G_img, err, pad, M_new)
    return ZonotopeBatch(c_new, np.concatenate([G_img[:, :, :q], err, G_img[:, :, q:]], axis=2), pad, M_new, z.V)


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
    return ZonotopeBatch(z.c, z.G.transpose(0, 2, 1)[rows, kept].transpose(0, 2, 1), pad, z.M, z.V)
