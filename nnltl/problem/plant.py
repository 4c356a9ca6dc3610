"""Linear (time-varying) systems x_{t+1} = A_t x_t + B_t Proj_U(u_t) + c_t, and their simulation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from nnltl.checks import integer, number
from nnltl.errors import ConfigError

if TYPE_CHECKING:
    from nnltl.problem.network import NNController


def _stack(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> npt.NDArray[np.float64]:
    """A constant matrix becomes a stack of one; a per-step list stays a stack."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == shape:
        return arr[None]
    if arr.ndim == len(shape) + 1 and arr.shape[1:] == shape:
        return arr
    raise ConfigError(f"system.{name} must have shape {shape} or (steps, *{shape}), got {arr.shape}")


@dataclass(frozen=True)
class LinearSystem:
    """Dynamics with an input box U = [u_lo, u_hi]; the controller output is clipped to U.

    A, B, c are either constant or given per step (a stack of T matrices); a time-varying system
    is defined for T steps and asking for step t >= T is an error.
    """

    A: npt.NDArray[np.float64]
    B: npt.NDArray[np.float64]
    c: npt.NDArray[np.float64]
    u_lo: npt.NDArray[np.float64]
    u_hi: npt.NDArray[np.float64]

    @classmethod
    def create(
        cls,
        A: npt.ArrayLike,
        B: npt.ArrayLike,
        u_lo: npt.ArrayLike,
        u_hi: npt.ArrayLike,
        c: npt.ArrayLike | None = None,
    ) -> LinearSystem:
        a0 = np.asarray(A, dtype=float)
        n = a0.shape[-1]
        b0 = np.asarray(B, dtype=float)
        if b0.ndim not in (2, 3) or b0.shape[-2] != n:
            raise ConfigError(f"system.B must have {n} rows (one per state), got shape {b0.shape}")
        m = b0.shape[-1]
        A_ = _stack(A, (n, n), "A")
        B_ = _stack(B, (n, m), "B")
        c_ = _stack(np.zeros(n) if c is None else c, (n,), "c")
        lo = np.asarray(u_lo, dtype=float).reshape(-1)
        hi = np.asarray(u_hi, dtype=float).reshape(-1)
        if lo.shape != (m,) or hi.shape != (m,):
            raise ConfigError(f"system.u_lo and system.u_hi must have {m} entries (one per input)")
        for key, arr in (("A", A_), ("B", B_), ("c", c_)):
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"system.{key} must be finite (no NaN or Inf), got {arr.tolist()}")
        # an input limit may be infinite (that input is not clipped on that side), never NaN or the wrong infinity
        for key, arr, wrong in (("u_lo", lo, np.inf), ("u_hi", hi, -np.inf)):
            if np.any(np.isnan(arr)) or np.any(arr == wrong):
                raise ConfigError(
                    f"system.{key} must be a number or {'-' if wrong > 0 else '+'}inf (no NaN), got {arr.tolist()}"
                )
        if np.any(lo > hi):
            raise ConfigError("system input box is empty: u_lo exceeds u_hi")
        return cls(A_, B_, c_, lo, hi)

    @property
    def n_states(self) -> int:
        return int(self.A.shape[-1])

    @property
    def n_inputs(self) -> int:
        return int(self.B.shape[-1])

    @property
    def steps_defined(self) -> int | None:
        """Number of steps a time-varying system is defined for (None: time-invariant)."""
        lengths = [len(m) for m in (self.A, self.B, self.c) if len(m) > 1]
        return min(lengths) if lengths else None

    def matrices(self, t: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(A_t, B_t, c_t) at absolute time t."""
        limit = self.steps_defined
        if limit is not None and t >= limit:
            raise ConfigError(f"the time-varying system is defined for {limit} steps; step {t} was asked for")

        def pick(m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            at_t: npt.NDArray[np.float64] = m[0] if len(m) == 1 else m[t]
            return at_t

        return pick(self.A), pick(self.B), pick(self.c)

    def clip(self, u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.clip(u, self.u_lo, self.u_hi)

    def step(self, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64], t: int) -> npt.NDArray[np.float64]:
        """Next states of a batch x (k, n) under raw controller outputs u (k, m), clipped to U."""
        A, B, c = self.matrices(t)
        return x @ A.T + self.clip(u) @ B.T + c

    def simulate(
        self, controller: NNController, x0: npt.NDArray[np.float64], steps: int, t0: int = 0
    ) -> npt.NDArray[np.float64]:
        """Trajectories of the closed loop from a batch x0 (k, n): array (steps + 1, k, n)."""
        traj = np.empty((steps + 1, *np.atleast_2d(x0).shape))
        traj[0] = np.atleast_2d(x0)
        for k in range(steps):
            traj[k + 1] = self.step(traj[k], controller(traj[k]), t0 + k)
        return traj


def make_system(
    A: npt.ArrayLike, B: npt.ArrayLike, u_lo: npt.ArrayLike, u_hi: npt.ArrayLike, c: npt.ArrayLike | None = None
) -> LinearSystem:
    """Hydra entry point (conf/system/*.yaml): lists from YAML become arrays."""
    return LinearSystem.create(A, B, u_lo, u_hi, c)


def quadrotor(
    dt: float = 0.1, g: float = 9.8, tilt_max: float | None = None, thrust_max: float | None = None
) -> LinearSystem:
    """The 6-D quadrotor of Reach-SDP: state [p, v], input [tan(theta), tan(phi), tau]."""
    dt, g = number("system.dt", dt, positive=True), number("system.g", g)
    tilt_max = None if tilt_max is None else number("system.tilt_max", tilt_max, least=0.0)
    thrust_max = None if thrust_max is None else number("system.thrust_max", thrust_max, least=0.0)
    tilt = float(np.tan(np.pi / 9)) if tilt_max is None else tilt_max
    thrust = 2 * g if thrust_max is None else thrust_max
    A = np.eye(6)
    A[:3, 3:] = dt * np.eye(3)
    B = np.zeros((6, 3))
    B[3:, :] = dt * np.diag([g, -g, 1.0])
    c = np.zeros(6)
    c[5] = -dt * g
    return LinearSystem.create(A, B, [-tilt, -tilt, 0.0], [tilt, tilt, thrust], c)


def check_compatible(system: LinearSystem, names_and_shapes: Sequence[tuple[str, int, int]]) -> None:
    """Every controller maps n_states inputs to n_inputs outputs."""
    for name, n_in, n_out in names_and_shapes:
        if n_in != system.n_states or n_out != system.n_inputs:
            raise ConfigError(
                f"controller {name} maps {n_in} -> {n_out}, but the system has {system.n_states} states and {system.n_inputs} inputs"
            )


def single_integrator(n: int, dt: float, u_max: float) -> LinearSystem:
    """x_{t+1} = x_t + dt * u_t in R^n with |u_i| <= u_max (velocity-controlled point)."""
    n, dt, u_max = (
        integer("system.n", n, least=1),
        number("system.dt", dt, positive=True),
        number("system.u_max", u_max, least=0.0),
    )
    return LinearSystem.create(np.eye(n), dt * np.eye(n), [-u_max] * n, [u_max] * n)
