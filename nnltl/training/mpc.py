"""Linear MPC expert: one OSQP QP, built once, re-solved for each new initial state.

The QP is written in deviations from the target equilibrium (x_ref, u_eq) with c absorbed,
dx_{k+1} = A dx_k + B du_k, so only the equality bounds change between solves:

    min  sum_{k=1}^{N-1} dx_k' Q dx_k + dx_N' P dx_N + sum_{k=0}^{N-1} du_k' R du_k
    s.t. u_lo <= u_eq + du_k <= u_hi,  |v_k| <= v_max (k = 1..N),
with P the discrete-time LQR cost-to-go (terminal cost).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import osqp
import scipy.linalg
import scipy.sparse as sp

from nnltl.errors import ConfigError
from nnltl.problem.plant import LinearSystem


@dataclass(frozen=True)
class MPCSettings:
    """Horizon, weights (diagonals of Q and R), velocity bound and solver tolerances."""

    horizon: int
    q: tuple[float, ...]
    r: tuple[float, ...]
    v_max: float
    velocity_dims: tuple[int, ...] = (3, 4, 5)
    eps_abs: float = 1e-6
    eps_rel: float = 1e-6
    max_iter: int = 20000


def equilibrium_input(system: LinearSystem, x_ref: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The input u_eq with A x_ref + B u_eq + c = x_ref (least squares; must be exact and inside U)."""
    A, B, c = system.matrices(0)
    rhs = x_ref - A @ x_ref - c
    u_eq, *_ = np.linalg.lstsq(B, rhs, rcond=None)
    if not np.allclose(B @ u_eq, rhs, atol=1e-9):
        raise ConfigError(f"the MPC target {x_ref.tolist()} is not an equilibrium of the system")
    if np.any(u_eq < system.u_lo - 1e-12) or np.any(u_eq > system.u_hi + 1e-12):
        raise ConfigError(f"holding the MPC target needs input {u_eq.tolist()}, outside the input box")
    return np.asarray(u_eq, dtype=np.float64)


class MPCExpert:
    """u = MPC(x): the first input of the QP solution that drives x to rest at x_ref."""

    def __init__(self, system: LinearSystem, x_ref: npt.NDArray[np.float64], settings: MPCSettings):
        if system.steps_defined is not None:
            raise ConfigError("the MPC expert needs a time-invariant system")
        n, m = system.n_states, system.n_inputs
        if len(settings.q) != n or len(settings.r) != m:
            raise ConfigError(f"mpc.q needs {n} entries and mpc.r needs {m} entries")
        if settings.horizon < 1 or settings.v_max <= 0 or min(settings.q) < 0 or min(settings.r) <= 0:
            raise ConfigError("mpc needs horizon >= 1, v_max > 0, q >= 0 and r > 0")
        self.system, self.settings = system, settings
        self.x_ref = np.asarray(x_ref, dtype=float).reshape(n)
        self.u_eq = equilibrium_input(system, self.x_ref)
        A, B, _ = system.matrices(0)
        Q, R = np.diag(settings.q), np.diag(settings.r)
        self.P_terminal = scipy.linalg.solve_discrete_are(A, B, Q, R)
        self._n, self._m, self._N = n, m, settings.horizon
        self._A = A
        self._solver = self._build(A, B, Q, R)

    def _build(
        self,
        A: npt.NDArray[np.float64],
        B: npt.NDArray[np.float64],
        Q: npt.NDArray[np.float64],
        R: npt.NDArray[np.float64],
    ) -> osqp.OSQP:
        n, m, N, s = self._n, self._m, self._N, self.settings
        # variables z = [dx_1 .. dx_N, du_0 .. du_{N-1}]
        cost = sp.block_diag([sp.kron(sp.eye(N - 1), Q), self.P_terminal, sp.kron(sp.eye(N), R)], format="csc")
        Ax = sp.kron(sp.eye(N), -sp.eye(n)) + sp.kron(sp.eye(N, k=-1), A)
        Bu = sp.kron(sp.eye(N), B)
        Aeq = sp.hstack([Ax, Bu])
        vdims = list(s.velocity_dims)
        sel = sp.csr_matrix((np.ones(len(vdims)), (range(len(vdims)), vdims)), shape=(len(vdims), n))
        Avel = sp.hstack([sp.kron(sp.eye(N), sel), sp.csr_matrix((N * len(vdims), N * m))])
        Ain = sp.hstack([sp.csr_matrix((N * m, N * n)), sp.eye(N * m)])
        constraints = sp.vstack([Aeq, Avel, Ain], format="csc")
        v_bound = np.full(N * len(vdims), s.v_max)
        self._lo_fixed = np.concatenate([-v_bound, np.tile(self.system.u_lo - self.u_eq, N)])
        self._hi_fixed = np.concatenate([v_bound, np.tile(self.system.u_hi - self.u_eq, N)])
        leq = np.zeros(N * n)
        solver = osqp.OSQP()
        solver.setup(
            2 * cost,
            np.zeros(cost.shape[0]),
            constraints,
            np.concatenate([leq, self._lo_fixed]),
            np.concatenate([leq, self._hi_fixed]),
            eps_abs=s.eps_abs,
            eps_rel=s.eps_rel,
            max_iter=s.max_iter,
            polishing=True,
            verbose=False,
            warm_starting=True,
        )
        return solver

    def __call__(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The MPC input at state x (n,), clipped to the input box against solver round-off."""
        dx0 = np.asarray(x, dtype=float).reshape(self._n) - self.x_ref
        v = np.abs(dx0[list(self.settings.velocity_dims)])
        if np.any(v > self.settings.v_max + 1e-9):
            raise ConfigError(
                f"initial velocity {v.max():.3f} exceeds mpc.v_max = {self.settings.v_max}: the QP is infeasible"
            )
        beq = np.zeros(self._N * self._n)
        beq[: self._n] = -self._A @ dx0
        self._solver.update(l=np.concatenate([beq, self._lo_fixed]), u=np.concatenate([beq, self._hi_fixed]))
        res = self._solver.solve(raise_error=False)
        if res.info.status_val not in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
            raise RuntimeError(f"OSQP failed at x = {np.round(x, 4).tolist()}: {res.info.status}")
        du0 = res.x[self._N * self._n : self._N * self._n + self._m]
        return self.system.clip(self.u_eq + du0)
