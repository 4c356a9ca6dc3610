"""A primal-dual interior-point method for one LMI whose coefficient matrices have low rank (reach.solver=LOWRANK).

Problem (the Reach-SDP facet SDP: F_i are the QC forms, each a product of two linear forms of z):

    minimize c^T y  subject to  F0 + sum_i y_i F_i <= 0 (one D x D block),  y_i >= 0 for i in N.

It is solved as the dual of a standard-form SDP, max b^T y s.t. S = C - sum_i y_i A_i >= 0 with
C = -F0, A_i = F_i, b = -c and the sign constraints as a diagonal block, by the infeasible-start
HKM path-following method with Mehrotra's predictor-corrector (as SDPT3 and SDPA do). The cost of
an interior-point iteration is in its Schur complement M_ij = tr(A_i X A_j S^-1): with every F_i
factored once as U_i diag(lam_i) U_i^T (rank r_i, 2 for a product of two forms), M is
E^T ((lam lam^T) o (U^T X U) o (U^T S^-1 U)) E for the stacked factors U (D x R, R = sum r_i) and E
the indicator of whose factor each column is: O(D^2 R + D R^2) instead of O(m D^3 + m^2 D^2) for
dense coefficients, the cost of general-purpose solvers' Schur complements.

Soundness does not rest on this solver: the caller re-checks the certificate of whatever multipliers
it returns in float64 and pads the bound by what it finds (sdp_problem.StepSDP). The status is
"optimal" only when the relative residuals and gap are within tolerance, else "max_iterations" or
"stalled" (a step too short to make progress), which the caller treats as any other failed solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs
from scipy.linalg.lapack import dsyevx as _dsyevx
from scipy.linalg.lapack import dtrtri as _dtrtri

# The Reach-SDP programs come scaled (coordinates in [-1, 1], unit-norm forms), and SDPT3's starting point sits
# far out for them: scaled by 1/30 it took 18 % fewer iterations on 44 of case I's facet SDPs (694 against 850),
# and 621 on 36 of case III's with all input pairs plus one that had stalled from SDPT3's point, against 692 on
# the 36 alone; every one OPTIMAL (1/10 and 1/100 saved less).
_START_SCALE = 1.0 / 30.0
_PROBES = 8  # random probes per form in _eigen_factors: forms of lower rank are factored without an eigendecomposition


@dataclass(frozen=True)
class LMIResult:
    status: str  # "optimal" | "max_iterations" | "stalled"
    y: np.ndarray
    iterations: int
    primal_objective: float  # c^T y
    gap: float  # relative duality gap at the end
    residual: float  # largest relative infeasibility at the end


class LMI:
    """The coefficient matrices F_i of min c^T y s.t. F0 + sum_i y_i F_i <= 0, y[nonneg] >= 0, prepared once for
    several (F0, c): one step's facet SDPs share them. Each symmetric F_i is eigen-factored as U_i diag(lam_i) U_i^T,
    eigenvalues below `rel_tol` times its largest dropped (this only perturbs the search directions: the caller
    certifies the multipliers against the exact matrices)."""

    def __init__(self, F: np.ndarray, nonneg: np.ndarray, rel_tol: float = 1e-13):
        m, D = F.shape[0], F.shape[1]
        self.m, self.D = m, D
        self.norm_F = np.linalg.norm(F.reshape(m, D * D), axis=1)  # Frobenius norms (SDPT3's starting point reads them)
        self.idx = np.flatnonzero(nonneg)
        owner, lam, U, slot = _eigen_factors(F, rel_tol)
        # Columns grouped by slot (the k-th factor of each form), so that the Schur complement is a sum of blocks: a
        # slot that most forms fill is padded to all m (zero factors), its block then a slice of M, not a scatter. The
        # columns of the other slots form one last group, summed into their forms by an indicator matrix.
        padded, rest = [], []
        for k in range(int(slot.max(initial=-1)) + 1):
            sel = np.flatnonzero(slot == k)
            (padded if 2 * sel.size >= m else rest).append(sel)
        rest = np.concatenate(rest) if rest else np.zeros(0, dtype=int)
        owners, factors, values = [], [], []
        for sel in padded:
            block_U, block_lam = np.zeros((D, m)), np.zeros(m)
            block_U[:, owner[sel]], block_lam[owner[sel]] = U[:, sel], lam[sel]
            owners.append(np.arange(m)), factors.append(block_U), values.append(block_lam)
        owners.append(owner[rest]), factors.append(U[:, rest]), values.append(lam[rest])
        self.col_owner = np.concatenate(owners)  # column r belongs to F[col_owner[r]]
        self.U = np.ascontiguousarray(np.hstack(factors))
        self.lam = np.concatenate(values)
        self.U_lam = self.U * self.lam
        self._padded = [(k * m, (k + 1) * m) for k in range(len(padded))]  # column ranges of the padded slots
        self._rest_start = len(padded) * m
        self._rest_owners, rest_index = np.unique(owner[rest], return_inverse=True)
        self._rest_sum = np.zeros((rest.size, self._rest_owners.size))  # column -> its form, for the last group
        self._rest_sum[np.arange(rest.size), rest_index] = 1.0

    def apply(self, X: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The primal map (X, x) -> (tr(F_i X))_i - x placed at the sign-constrained i (from the factors)."""
        quad = np.einsum("dr,dr->r", self.U, X @ self.U)  # u_r^T X u_r
        out = np.bincount(self.col_owner, weights=self.lam * quad, minlength=self.m)
        out[self.idx] -= x
        return out

    def adjoint(self, y: np.ndarray) -> np.ndarray:
        """sum_i y_i F_i (from the factors)."""
        return (self.U * (self.lam * y[self.col_owner])) @ self.U.T

    def schur(self, X_half: np.ndarray, S_inv_half: np.ndarray) -> np.ndarray:
        """M_ij = tr(F_i X F_j S^-1) for X = X_half^T X_half, S^-1 = S_inv_half^T S_inv_half, from the factors:
        E^T ((lam lam^T) o (U^T X U) o (U^T S^-1 U)) E (E: the sums over each F_i's columns), each Gram matrix as
        B^T B with B = half U (a symmetric product: half the work of U^T X U), lam folded into the first."""
        B = X_half @ self.U_lam
        T = B.T @ B
        B = S_inv_half @ self.U
        T *= B.T @ B
        M = np.zeros((self.m, self.m))
        r0, E, own = self._rest_start, self._rest_sum, self._rest_owners
        for a0, a1 in self._padded:
            for b0, b1 in self._padded:
                M += T[a0:a1, b0:b1]
            if own.size:
                part = T[a0:a1, r0:] @ E  # (m, forms of the last group)
                M[:, own] += part
                M[own, :] += part.T
        if own.size:
            M[np.ix_(own, own)] += E.T @ T[r0:, r0:] @ E
        return M

    def project(self, X: np.ndarray, x: np.ndarray, rp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X, x) moved to remove the primal residual rp = b - apply(X, x) by the least change in X's own metric,
        X + X A*(w) X (and x - x^2 w on the sign block): it stays inside the cone when the residual is small."""
        half = _cholesky(X, lower=False)  # X = half^T half
        M = self.schur(half, half)
        M[self.idx, self.idx] += x * x
        w = _solver(M)(rp)
        return X + X @ self.adjoint(w) @ X, x - x * x * w[self.idx]

    def solve(
        self,
        F0: np.ndarray,
        c: np.ndarray,
        *,
        feastol: float = 1e-7,
        gaptol: float = 1e-7,
        max_iters: int = 100,
        step_fraction: float = 0.9,
    ) -> LMIResult:
        """min c^T y s.t. F0 + sum_i y_i F_i <= 0 and y[nonneg] >= 0 (F0 symmetric)."""
        D, idx = self.D, self.idx
        C, b = -F0, -np.asarray(c, dtype=float)
        n_cone = D + idx.size
        norm_b, norm_C = np.linalg.norm(b), np.linalg.norm(C)
        norm_A = self.norm_F
        # SDPT3's starting point X = xi I, S = eta I, both scaled by _START_SCALE
        xi = _START_SCALE * max(10.0, np.sqrt(D), D * float(np.max((1.0 + np.abs(b)) / (1.0 + norm_A))))
        eta = _START_SCALE * max(10.0, np.sqrt(D), float(norm_A.max(initial=0.0)), norm_C)
        X, S = xi * np.eye(D), eta * np.eye(D)
        x, s = np.full(idx.size, xi), np.full(idx.size, eta)
        y = np.zeros(self.m)

        def measures(X: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float, float]:
            """Primal residual, its relative norm and the relative gap <X, S> (pobj - dobj once feasible)."""
            rp = b - self.apply(X, x)
            scale = 1.0 + abs(float(np.sum(C * X))) + abs(float(b @ y))
            return rp, np.linalg.norm(rp) / (1.0 + norm_b), (float(np.sum(X * S)) + float(x @ s)) / scale

        gap = residual = np.inf
        for it in range(max_iters + 1):
            Rd = C - S - self.adjoint(y)
            rd = y[idx] - s
            dual_res = (np.linalg.norm(Rd) + np.linalg.norm(rd)) / (1.0 + norm_C)
            rp, primal_res, gap = measures(X, x)
            if (
                dual_res <= feastol and gap <= gaptol < primal_res
            ):  # X's round-off drift: its projection, if still interior
                Xp, xp = self.project(X, x, rp)
                if np.all(xp > 0) and _is_pd(Xp):
                    _, primal_p, gap_p = measures(Xp, xp)
                    if primal_p <= feastol and gap_p <= gaptol:
                        return LMIResult("optimal", y, it, float(c @ y), gap_p, max(primal_p, dual_res))
            residual = max(primal_res, dual_res)
            if residual <= feastol and gap <= gaptol:
                return LMIResult("optimal", y, it, float(c @ y), gap, residual)
            if it == max_iters:
                break
            mu = (float(np.sum(X * S)) + float(x @ s)) / n_cone
            try:
                X_half = _cholesky(X, lower=False)  # X = X_half^T X_half
                X_root, S_root = _inverse_root(X_half.T), _inverse_root(_cholesky(S, lower=True))
            except la.LinAlgError:  # an iterate on the boundary to round-off
                return LMIResult("stalled", y, it, float(c @ y), gap, residual)
            S_inv = S_root.T @ S_root  # S = L L^T: S^-1 = L^-T L^-1
            M = self.schur(X_half, S_root)
            M[idx, idx] += x / s
            solve_M = _solver(M)
            base = rp + self.apply(X @ Rd @ S_inv, x * rd / s)

            def direction(
                RcS: np.ndarray,
                rcs: np.ndarray,
                applied: np.ndarray | None = None,
                *,
                solve_M=solve_M,
                base=base,
                Rd=Rd,
                rd=rd,
                X=X,
                S_inv=S_inv,
                x=x,
                s=s,
            ):
                """The HKM direction for the complementarity target Rc (X S -> X S + Rc), given as RcS = Rc S^-1 and,
                for the sign block, rcs = rc / s; applied: apply(RcS, rcs), when known (the iterate bound as keywords:
                the directions of this iteration)."""
                dy = solve_M(base - (self.apply(RcS, rcs) if applied is None else applied))
                dS = Rd - self.adjoint(dy)
                ds = rd + dy[idx]
                dX = RcS - X @ dS @ S_inv
                return dy, (dX + dX.T) / 2, rcs - x * ds / s, dS, ds

            dy, dX, dx, dS, ds = direction(-X, -x, rp - b)  # predictor: Rc = -X S, and apply(X, x) = b - rp
            ap, ad = min(1.0, _max_step(X_root, dX, x, dx)), min(1.0, _max_step(S_root, dS, s, ds))
            mu_aff = (float(np.sum((X + ap * dX) * (S + ad * dS))) + float((x + ap * dx) @ (s + ad * ds))) / n_cone
            sigma = min(1.0, (mu_aff / mu) ** 3) if mu > 0 else 0.0
            fraction = step_fraction + (1.0 - step_fraction) * 0.9 * min(
                ap, ad
            )  # SDPT3's: bolder as the predictor's steps grow
            targets = [
                (sigma * mu * S_inv - X - dX @ dS @ S_inv, (sigma * mu - dx * ds) / s - x),  # Mehrotra's corrector
                (mu * S_inv - X, mu / s - x),
            ]  # if its steps collapse: a centring step
            for Rc, rc in targets:
                dy, dX, dx, dS, ds = direction(Rc, rc)
                ap = min(1.0, fraction * _max_step(X_root, dX, x, dx))
                ad = min(1.0, fraction * _max_step(S_root, dS, s, ds))
                if max(ap, ad) >= 1e-10:
                    break
            else:
                return LMIResult("stalled", y, it, float(c @ y), gap, residual)
            X, x = X + ap * dX, x + ap * dx
            X = (X + X.T) / 2
            y, S, s = y + ad * dy, S + ad * dS, s + ad * ds
            S = (S + S.T) / 2
        return LMIResult("max_iterations", y, max_iters, float(c @ y), gap, residual)


def _eigen_factors(F: np.ndarray, rel_tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each symmetric F_i as sum_k lam_k u_k u_k^T: (owner i, lam, u as columns of U, slot k) per kept factor, eigenvalues
    below rel_tol times F_i's largest dropped. Forms of rank below _PROBES (the QCs': 2) from their range, sketched by
    random probes (O(D^2) per form; the result checked), the others by a full eigendecomposition."""
    m, D = F.shape[:2]
    k = min(_PROBES, D)
    basis = np.linalg.qr(F @ np.random.default_rng(0).standard_normal((D, k)))[
        0
    ]  # (m, D, k): F_i's range if its rank <= k
    w, V = np.linalg.eigh(basis.transpose(0, 2, 1) @ F @ basis)
    vectors = basis @ V
    error = np.linalg.norm(F - (vectors * w[:, None, :]) @ vectors.transpose(0, 2, 1), axis=(1, 2))
    full = np.flatnonzero(~(error <= 1e-10 * np.linalg.norm(F, axis=(1, 2))))
    if full.size:
        w = np.concatenate([w, np.zeros((m, D - k))], axis=1) if k < D else w
        vectors = np.concatenate([vectors, np.zeros((m, D, D - k))], axis=2) if k < D else vectors
        w[full], vectors[full] = np.linalg.eigh(F[full])
    order = np.argsort(-np.abs(w), axis=1, kind="stable")  # the kept factors of each form first
    w, vectors = np.take_along_axis(w, order, axis=1), np.take_along_axis(vectors, order[:, None, :], axis=2)
    keep = np.abs(w) > rel_tol * np.maximum(np.abs(w[:, :1]), 1e-300)
    owner, slot = np.nonzero(keep)
    return owner, w[owner, slot], vectors[owner, :, slot].T, slot


# LAPACK is called directly below: at these sizes (D and m up to a few hundred) scipy.linalg's argument checks and
# array-API dispatch cost about as much as the factorisations themselves.


def _cholesky(X: np.ndarray, lower: bool) -> np.ndarray:
    """X's Cholesky factor, the other triangle zero (lower: X = L L^T, else X = R^T R); LinAlgError if X is not
    positive definite."""
    factor, info = _dpotrf(X, lower=lower, clean=1)
    if info != 0:
        raise la.LinAlgError(f"Cholesky factorisation failed (LAPACK info {info})")
    return factor


def _is_pd(X: np.ndarray) -> bool:
    return _dpotrf(X, lower=1, clean=0)[1] == 0


def _inverse_root(L: np.ndarray) -> np.ndarray:
    """L^-1 of a lower-triangular Cholesky factor (X = L L^T: X + a dX = L (I + a L^-1 dX L^-T) L^T)."""
    inverse, info = _dtrtri(L, lower=1)
    if info != 0:
        raise la.LinAlgError(f"triangular inverse failed (LAPACK info {info})")
    return inverse


def _solver(M: np.ndarray, refinements: int = 3):
    """Solve M d = r for the Schur complement (symmetric PSD, badly conditioned: the input QCs' forms are many in a
    small space). Cholesky of M scaled to a unit diagonal (regularised by 1e-15; eigenvalues below 1e-15 dropped
    if it fails), then `refinements` steps of iterative refinement: without the scaling and refinement, the primal
    residual stalled near 1e-7 on the quadrotor's SDPs."""
    scale = np.sqrt(np.maximum(np.diag(M), 1e-300))
    Ms = M / scale[:, None] / scale[None, :]
    try:
        factor = _cholesky(Ms + 1e-15 * np.eye(M.shape[0]), lower=True)

        def base(r: np.ndarray) -> np.ndarray:
            return _dpotrs(factor, r / scale, lower=1)[0] / scale
    except la.LinAlgError:  # dependent multipliers: the minimum-norm step
        w, V = np.linalg.eigh(Ms)
        inv = np.where(w > 1e-15, 1.0 / np.where(w > 1e-15, w, 1.0), 0.0)

        def base(r: np.ndarray) -> np.ndarray:
            return V @ (inv * (V.T @ (r / scale))) / scale

    def solve(r: np.ndarray) -> np.ndarray:
        d = base(r)
        for _ in range(refinements):
            d = d + base(r - M @ d)
        return d

    return solve


def _max_step(root: np.ndarray, dX: np.ndarray, x: np.ndarray, dx: np.ndarray) -> float:
    """The largest a with X + a dX >= 0 (root: X's _inverse_root) and x + a dx >= 0 (inf if every a is)."""
    # X + a dX = L (I + a L^-1 dX L^-T) L^T; only its smallest eigenvalue, by LAPACK's dsyevx called directly (half the
    # time of numpy's eigvalsh on the quadrotor's D = 65: scipy.linalg.eigh's checks cost as much as the bisection)
    w, _, found, _, info = _dsyevx(root @ dX @ root.T, compute_v=0, range="I", il=1, iu=1)
    lam = float(w[0]) if info == 0 and found == 1 else float(np.linalg.eigvalsh(root @ dX @ root.T)[0])
    step = -1.0 / lam if lam < 0 else np.inf
    neg = dx < 0
    if np.any(neg):
        step = min(step, float(np.min(-x[neg] / dx[neg])))
    return step
