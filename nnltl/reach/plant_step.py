"""The plant's one-step map x+ = A_t x + B_t u + c_t, written once per set representation.

Every backend pushes its sets through the plant here: boxes in centre/radius form (interval arithmetic), affine
forms c + G xi + M z (zonotopes with a polytope part), a set known only by its support function, and the lifted
rows of Reach-SDP. The box and affine-form images take an optional additive box term (centre, radius), e.g. a
disturbance or a linearisation remainder, added to the image soundly; with none, nothing is added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from nnltl.problem.plant import LinearSystem
from nnltl.reach.backend import require_finite
from nnltl.sets import ConvexSet

Extra = tuple[
    npt.NDArray[np.float64], npt.NDArray[np.float64]
]  # an additive box term: (centre, radius), each (n,) or per piece (P, n)


@dataclass(frozen=True)
class PlantStep:
    """The plant at one time step: x+ = A x + B u + c (A, B, c finite)."""

    A: npt.NDArray[np.float64]
    B: npt.NDArray[np.float64]
    c: npt.NDArray[np.float64]

    @classmethod
    def at(cls, system: LinearSystem, t: int) -> PlantStep:
        """The plant at absolute time t; ReachFailure if a matrix entry is NaN or Inf."""
        A, B, c = system.matrices(t)
        require_finite(f"system matrices A, B, c at time {t}", A, B, c)
        return cls(A, B, c)

    def box(
        self,
        x_mid: npt.NDArray[np.float64],
        x_rad: npt.NDArray[np.float64],
        u_mid: npt.NDArray[np.float64],
        u_rad: npt.NDArray[np.float64],
        extra: Extra | None = None,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Centre and radius of the box of A x + B u + c (+ the extra box) for x and u in boxes (centre, radius;
        (n,), (m,) or a batch (P, n), (P, m)), by interval matrix products (not padded for round-off)."""
        mid = x_mid @ self.A.T + u_mid @ self.B.T + self.c
        rad = x_rad @ np.abs(self.A).T + u_rad @ np.abs(self.B).T
        if extra is not None:
            mid, rad = mid + extra[0], rad + extra[1]
        return mid, rad

    def input_radius(self, u_rad: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The radius of B I for an input box I of radius u_rad."""
        return u_rad @ np.abs(self.B).T

    def support_box(
        self, known: ConvexSet, u_mid: npt.NDArray[np.float64], u_rad: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The box of A S (+) B I (+) c for a convex set S (by its exact support along the rows of A) and an input
        box I (centre, radius)."""
        centre, b_rad = u_mid @ self.B.T + self.c, self.input_radius(u_rad)
        return centre - known.support(-self.A) - b_rad, centre + known.support(self.A) + b_rad

    def support(
        self,
        known: ConvexSet,
        directions: npt.NDArray[np.float64],
        u_lo: npt.NDArray[np.float64],
        u_hi: npt.NDArray[np.float64],
    ) -> npt.NDArray[np.float64]:
        """The support of A S (+) B I (+) c along each row of `directions` (k, n), S a convex set and I = [u_lo, u_hi]."""
        DB = directions @ self.B
        values: npt.NDArray[np.float64] = known.support(directions @ self.A) + np.maximum(DB * u_lo, DB * u_hi).sum(
            axis=1
        )
        return values + directions @ self.c

    def affine(
        self,
        x: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]],
        u: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, npt.NDArray[np.float64] | None],
        extra: Extra | None = None,
    ) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64] | None
    ]:
        """The image of the affine forms x = c + G xi + M z ((P, n), (P, n, q), (P, n, n0)) and u = k + K xi + L z
        ((P, m), (P, m, q) or None for 0, (P, m, n0) or None): (c', G', M', pad), x+ = c' + G' xi + M' z + w with
        w in the box of radius pad (the extra box's; None without one)."""
        (x_c, x_G, x_M), (u_k, u_K, u_L) = x, u
        c_new = x_c @ self.A.T + u_k @ self.B.T + self.c
        G_new = self.A @ x_G if u_K is None else self.A @ x_G + self.B @ u_K
        M_new = self.A @ x_M if u_L is None else self.A @ x_M + self.B @ u_L
        if extra is None:
            return c_new, G_new, M_new, None
        return c_new + extra[0], G_new, M_new, np.broadcast_to(extra[1], c_new.shape)

    def lifted(self, control: npt.NDArray[np.float64], n: int) -> npt.NDArray[np.float64]:
        """Rows T over z = [x; ...; 1] with x+ = T z, given the rows `control` of the input over z (x: z's first n)."""
        T = self.B @ control
        T[:, :n] += self.A
        T[:, -1] += self.c
        return T

    def layer(
        self, W_u: npt.NDArray[np.float64], b_u: npt.NDArray[np.float64], shift: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """x+ as an affine map of [v; p] for u = W_u v + b_u and x = p + shift: (W, b) with x+ = W [v; p] + b."""
        return np.hstack([self.B @ W_u, self.A]), self.B @ b_u + self.A @ shift + self.c
