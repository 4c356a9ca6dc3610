"""One Reach-SDP step as a compiled, parameterised cvxpy problem, and its a-posteriori certificate.

S-procedure: with F(v) = sum_i v_i G_i (input QC + network QCs, z^T F z >= 0 for every true
z = [x; y; 1]), the reach condition holds for every true z when
    facet c:    F(v) + sym(T^T c e^T) - b e e^T  <= 0     (then c^T x+ <= b)
    ellipsoid:  [[F(v) - e e^T, G^T], [G, -I]]   <= 0     (G = A_E T + b_E e^T; then |A_E x+ + b_E| <= 1)
where x+ = T z is the successor state. The problem is built once per (network, input kind,
output kind); bounds, input data and T are Parameters. After each solve the multipliers are
projected onto their sign constraints, the matrix is re-evaluated in float64 and its largest
eigenvalue lam is used to pad the result: z^T M z <= lam |z|^2 <= lam R^2 on the input's z box.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from nnltl.reach.backend import NUMERICAL_ERRORS, ReachFailure
from nnltl_plugins.reach.crown import require_finite
from nnltl_plugins.reach.sdp_ipm import LMI
from nnltl_plugins.reach.sdp_network import LiftedNetwork
from nnltl_plugins.reach.sdp_qc import QCBuilder, add_network_qcs, add_polytope_input_qcs, network_sources
from nnltl_plugins.reach.sdp_solvers import solve_with_clarabel, solve_with_cvxopt

# Relative float error allowed for evaluating the certificate matrix and its eigenvalues
# (D * eps * number of summed terms is far below this for the sizes handled here).
_EIG_MARGIN = 1e-10


@dataclass(frozen=True)
class InputData:
    """This step's input set: polytope offsets h (for fixed facets) or an ellipsoid |A x + b| <= 1, and its box."""

    lo: np.ndarray
    hi: np.ndarray
    offsets: np.ndarray | None = None
    ell_A: np.ndarray | None = None
    ell_b: np.ndarray | None = None
    y_hi: np.ndarray | None = None  # upper bounds of the ReLU coordinates of z (None: LiftedNetwork.coordinate_bounds)

    def scaled(self, facets: np.ndarray | None, S: np.ndarray, y_hi: np.ndarray) -> tuple[np.ndarray | None, InputData]:
        """The same input set in coordinates z' with z = S z' (S from scaling_matrix: x = c + diag(r) x',
        y = diag(s) y'); y_hi bounds the ReLU coordinates y, so y' <= y_hi / s.

        Facets H x <= h become (H diag r) x' <= h - H c, each row normalised (a box stays [I; -I]
        with offsets 1); an ellipsoid |A x + b| <= 1 becomes |(A diag r) x' + (A c + b)| <= 1.
        """
        n = self.lo.size
        r, c, y = np.diag(S)[:n], S[:n, -1], np.diag(S)[n:-1]
        lo, hi, y_hi = (self.lo - c) / r, (self.hi - c) / r, np.maximum(y_hi, 0.0) / y
        if facets is not None:
            H = facets * r
            norm = np.linalg.norm(H, axis=1)
            norm = np.where(norm > 0, norm, 1.0)
            return H / norm[:, None], InputData(lo, hi, offsets=(self.offsets - facets @ c) / norm, y_hi=y_hi)
        return None, InputData(lo, hi, ell_A=self.ell_A * r, ell_b=self.ell_A @ c + self.ell_b, y_hi=y_hi)


class StepSDP:
    """min b (per facet) or max log det A_E, subject to the Reach-SDP LMI for one step."""

    def __init__(
        self,
        net: LiftedNetwork,
        facets: np.ndarray | None,
        output: str,
        coupling: str,
        solver: str,
        options: dict[str, Any],
        retries: list[dict[str, Any]] | tuple = (),
        input_pairs: str = "all",
    ):
        self.net, self.facets, self.output = net, facets, output
        self.solver, self.options = solver, dict(options)
        self.retries = [dict(r) for r in retries]  # each merged over options, tried in turn when a solve is not OPTIMAL
        D, n = net.dim, net.n
        qc = QCBuilder(D)
        add_network_qcs(qc, net, coupling)
        if facets is not None:
            add_polytope_input_qcs(qc, facets, input_pairs)
        self.qc = qc.build()
        self.v = cp.Variable(self.qc.size)
        self.scale = cp.Parameter(self.qc.size, nonneg=True, name="scale")  # per multiplier (AffineQC.scales)
        self.w = {name: cp.Parameter(self.qc.size, name=name) for name in self.qc.K}  # channel values times scale
        vec = self.qc.K0 @ cp.multiply(self.scale, self.v)
        for name, K in self.qc.K.items():
            vec = vec + K @ cp.multiply(self.w[name], self.v)
        F = cp.reshape(vec, (D, D), order="C")
        cons = [self.v[np.flatnonzero(self.qc.nonneg)] >= 0]
        if facets is None:  # ellipsoid input: mu (1 - |A x + b|^2) >= 0
            self.mu = cp.Variable(nonneg=True)
            self.P_in = cp.Parameter((D, D), name="P_in")
            F = F + self.mu * self.P_in
        self.F = F
        self.E = np.zeros((D, D))
        self.E[-1, -1] = 1.0
        if output == "ellipsoid":
            self.T = cp.Parameter((n, D), name="T")
            self.A_E = cp.Variable((n, n), symmetric=True)
            self.b_E = cp.Variable(n)
            self.G = self.A_E @ self.T + cp.reshape(self.b_E, (n, 1), order="C") @ self.E[-1:, :]
            cons.append(cp.bmat([[F - self.E, self.G.T], [self.G, -np.eye(n)]]) << 0)
            self.problem = cp.Problem(cp.Maximize(cp.log_det(self.A_E)), cons)
        else:
            self.L = cp.Parameter((D, D), name="L")
            self.b = cp.Variable()
            cons.append(F + self.L - self.b * self.E << 0)
            self.problem = cp.Problem(cp.Minimize(self.b), cons)
        assert self.problem.is_dpp()

    # ---- data -------------------------------------------------------------------------------
    def set_step(self, data: InputData, p_lo: np.ndarray, p_hi: np.ndarray, sigma: np.ndarray, tau: np.ndarray) -> None:
        """Load this step's input set and pre-activation bounds into the parameters."""
        sources = network_sources(self.net, p_lo, p_hi, sigma, tau)
        if self.facets is not None:
            sources["h"] = data.offsets
            sources["hh"] = np.outer(data.offsets, data.offsets).ravel()
        else:
            n, D = self.net.n, self.net.dim
            A, b = data.ell_A, data.ell_b
            P = np.zeros((D, D))
            P[:n, :n] = -A.T @ A
            P[:n, -1] = P[-1, :n] = -A.T @ b
            P[-1, -1] = 1.0 - b @ b
            self.P_in.value = P
        channels = self.qc.channel_values(sources)
        scale = self.qc.scales(channels)
        self.scale.value = scale
        for name, value in channels.items():
            self.w[name].value = value * scale
        x_rad = np.maximum(np.abs(data.lo), np.abs(data.hi))
        y_hi = self.net.coordinate_bounds(p_lo, p_hi) if data.y_hi is None else data.y_hi  # the other coordinates of z
        self.radius2 = float(x_rad @ x_rad + y_hi @ y_hi + 1.0)
        self._lmi = None  # the low-rank solver's forms of this step (built on its first solve)

    # ---- solves -----------------------------------------------------------------------------
    def facet_bound(self, T: np.ndarray, c: np.ndarray) -> float:
        """A certified b with c^T x+ <= b for every successor of the input set."""
        self.L.value = self.facet_term(T, c)
        self._solve()
        return self.certified_facet()

    def prepare(self) -> None:
        """Build what every facet's solve of this step shares (LOWRANK: the factored forms), before the problem is
        shipped to worker processes."""
        if self.solver == "LOWRANK":
            self._low_rank_lmi()

    def facet_term(self, T: np.ndarray, c: np.ndarray) -> np.ndarray:
        """The output form z -> c^T x+ = c^T T z as a matrix (unsymmetrised: T^T c e^T)."""
        L = np.zeros_like(self.E)
        L[:, -1] = T.T @ c
        return L

    def certified_facet(self) -> float:
        """b + lam R^2 for the current multipliers and b (valid for any sign-feasible multipliers)."""
        b = float(self.b.value)
        M = self._sym(self.F.value + self.L.value - b * self.E)
        return b + self._excess(M) * self.radius2

    def ellipsoid(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(A, b, rho) with |A x+ + b| <= rho for every successor (rho >= 1 covers the certificate's slack)."""
        self.T.value = T
        self._solve()
        A, b = self.A_E.value, self.b_E.value
        require_finite("SDP ellipsoid parameters", A, b)
        G = A @ T
        G[:, -1] += b
        M = self._sym(self.F.value) - self.E + G.T @ G
        return A, b, float(np.sqrt(1.0 + self._excess(M) * self.radius2))

    def _solve(self) -> None:
        """Solve with the options, then with each retry's options until one ends OPTIMAL; else ReachFailure."""
        reasons = []
        for extra in [{}, *self.retries]:
            try:
                with warnings.catch_warnings():  # cvxpy warns of inaccurate solutions: they are failures here
                    warnings.simplefilter("ignore", UserWarning)
                    status, iterations = self._solve_once({**self.options, **extra})
            except (
                cp.error.SolverError,
                *NUMERICAL_ERRORS,
            ) as exc:  # e.g. LOWRANK's Cholesky of an iterate off the cone
                reasons.append(
                    f"failed: {exc}"
                    if isinstance(exc, cp.error.SolverError)
                    else f"failed: {type(exc).__name__}: {exc}"
                )
                continue
            if status == cp.OPTIMAL:
                break
            its = f" after {iterations} iterations" if iterations is not None else ""
            reasons.append(f"returned status {status}{its}")
        else:
            tried = f" (and {len(self.retries)} retries: {'; '.join(reasons[1:])})" if self.retries else ""
            raise ReachFailure(f"SDP solver {self.solver} {reasons[0]}{tried}")
        self.v.value = np.where(self.qc.nonneg, np.maximum(self.v.value, 0.0), self.v.value)
        if self.facets is None:
            self.mu.value = max(float(self.mu.value), 0.0)

    def _solve_once(self, options: dict[str, Any]) -> tuple[str, int | None]:
        """One solve (sdp_solvers: Clarabel stoppable mid-solve, CVXOPT without cvxpy's interface; sdp_ipm: LOWRANK);
        (status, iterations)."""
        if self.solver == "LOWRANK":
            return self._solve_low_rank(options)
        if self.solver == cp.CLARABEL:
            solve_with_clarabel(self.problem, options)
        elif self.solver == cp.CVXOPT:
            solve_with_cvxopt(self.problem, options)
        else:
            self.problem.solve(solver=self.solver, warm_start=False, **options)
        stats = self.problem.solver_stats
        return self.problem.status, None if stats is None else stats.num_iters

    def _solve_low_rank(self, options: dict[str, Any]) -> tuple[str, int]:
        """min b s.t. F(v) (+ mu P_in) + sym(L) - b E <= 0 by sdp_ipm, the variables written back into the cvxpy ones."""
        if self.output == "ellipsoid":
            raise ValueError("the LOWRANK solver solves facet SDPs only")  # SDPReach refuses this configuration
        lmi = self._low_rank_lmi()
        c = np.zeros(lmi.m)
        c[-1] = 1.0
        result = lmi.solve(self._sym(self.L.value), c, **options)
        nv = self.qc.size
        self.v.value = result.y[:nv]
        if self.facets is None:
            self.mu.value = max(float(result.y[nv]), 0.0)
        self.b.value = float(result.y[-1])
        return (cp.OPTIMAL if result.status == "optimal" else result.status), result.iterations

    def _low_rank_lmi(self) -> LMI:
        """This step's LMI for sdp_ipm: the forms of v (and mu), then -E for b (built on first use)."""
        if self._lmi is None:
            D = self.net.dim
            cols = self.qc.K0 @ sp.diags(self.scale.value)
            for name, K in self.qc.K.items():
                cols = cols + K @ sp.diags(self.w[name].value)
            forms = np.asarray(cols.todense()).T.reshape(-1, D, D)
            extra = [] if self.facets is not None else [self.P_in.value]
            F = np.concatenate([forms, np.array(extra).reshape(-1, D, D), -self.E[None]])
            F = (F + F.transpose(0, 2, 1)) / 2
            nonneg = np.r_[self.qc.nonneg, np.ones(len(extra), dtype=bool), False]
            self._lmi = LMI(F, nonneg)
        return self._lmi

    @staticmethod
    def _sym(M: np.ndarray) -> np.ndarray:
        return (M + M.T) / 2

    @staticmethod
    def _excess(M: np.ndarray) -> float:
        """A sound upper bound on max(0, lambda_max(M))."""
        require_finite("SDP certificate matrix entries", M)  # eigvalsh sorts a NaN eigenvalue anywhere
        try:
            lam = float(np.linalg.eigvalsh(M)[-1])
        except np.linalg.LinAlgError as exc:
            raise ReachFailure(f"SDP certificate: the eigenvalues of its matrix did not converge ({exc})") from None
        bound = lam + _EIG_MARGIN * max(1.0, float(np.linalg.norm(M)))
        require_finite("SDP certificate bound", np.array(bound))
        return max(bound, 0.0)
