"""The event-triggered supervisor: label x_t, step the DFA, apply mode[q_t] (clipped to the input box).

One run: `u0 = reset(x0)` reads L(x0) from the DFA's initial state and returns the input for x0;
`u = step(x)` reads the label of the next state x and returns its input. Either returns None once
the run is over; `status` says how: `done` (a good prefix of the task: an accepting state from which
every feasible word stays accepting), `rejected` (a rejecting sink), `left_workspace`,
`horizon_cap` (not done after reading x_cap), or `no_mode` (a state the mode map lacks). The
guarantee covers runs that start in X0 and follow the verified model, so the supervisor refuses to
act (returns None, the run is over) on a state it cannot vouch for: `outside_x0` (reset from a state
outside the bundle's X0), `outside_tube` (a state outside the verified reach tube's box for its step
and DFA state: the system does not behave as verified) and `invalid_state` (NaN or infinite
coordinates, or not one state of the system's dimension). While the status is `running` the
guarantee holds.
`simulate` runs a batch through the very same two methods (`_read`, `_control`), so validation
checks exactly what is deployed. `nnltl.deploy.export.load_supervisor` reads an export bundle or a run directory.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from nnltl.errors import ConfigError
from nnltl.problem.automaton import DFA, PrunedDFA, good_prefix_states
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.problem.regions import Labeller
from nnltl.sets import ConvexSet


class Status(StrEnum):
    RUNNING = "running"
    DONE = "done"
    REJECTED = "rejected"
    LEFT_WORKSPACE = "left_workspace"
    HORIZON_CAP = "horizon_cap"
    NO_MODE = "no_mode"
    OUTSIDE_X0 = "outside_x0"
    INVALID_STATE = "invalid_state"
    OUTSIDE_TUBE = "outside_tube"


@dataclass
class SupervisedRun:
    """A batch under the supervisor: states (T+1, k, n) and DFA states (T+1, k) up to each run's end
    (NaN / None after it), the final status and the step of the last reading of each run."""

    states: np.ndarray
    dfa_states: np.ndarray
    status: list[Status]
    end_step: np.ndarray


class Supervisor:
    """Runs the mode map `mode` (DFA state -> controller name) on `dfa` with `labeller`'s regions.

    With `initial_set` (X0), a run that starts outside it ends at once with status `outside_x0`; with `tube`
    (nnltl.compose.tube.Tube.boxes: per step, per DFA state, a box {lo, hi} containing the tube's pieces), a run
    whose state leaves its step's box ends with status `outside_tube`."""

    def __init__(
        self,
        dfa: DFA,
        labeller: Labeller,
        controllers: Mapping[str, NNController],
        mode: Mapping[str, str],
        system: LinearSystem | None = None,
        horizon_cap: int | None = None,
        initial_set: ConvexSet | None = None,
        tube: Sequence[Mapping[str, Mapping[str, Sequence[float]]]] | None = None,
    ):
        unknown = sorted({c for c in mode.values() if c not in controllers})
        if unknown:
            raise ConfigError(f"the mode map uses controller(s) {', '.join(unknown)}, which are not given")
        self.dfa, self.labeller, self.system = dfa, labeller, system
        self.controllers, self.mode = dict(controllers), dict(mode)
        self.horizon_cap = None if horizon_cap is None else int(horizon_cap)
        self.initial_set = initial_set
        self.tube = (
            None
            if tube is None
            else [
                {str(q): (np.asarray(b["lo"], float), np.asarray(b["hi"], float)) for q, b in layer.items()}
                for layer in tube
            ]
        )
        first = next(iter(self.controllers.values()), None)
        self.n_states = system.n_states if system is not None else (first.in_dim if first is not None else None)
        pruned = PrunedDFA(dfa, labeller.feasible)
        self.good = good_prefix_states(pruned)
        self.sinks = frozenset(q for q in dfa.states if pruned.is_rejecting_sink(q))
        self._next: dict[tuple[str, bytes], str] = {}
        self.state: str | None = None
        self.status = Status.RUNNING
        self.t = -1

    # ---- one run -------------------------------------------------------------------------------
    def reset(self, x0: np.ndarray) -> np.ndarray | None:
        """Start a run at x0: read L(x0) from the initial state; the input for x0, or None if the run is over."""
        self.state, self.status, self.t = self.dfa.initial, Status.RUNNING, -1
        return self.step(x0)

    def step(self, x: np.ndarray) -> np.ndarray | None:
        """Read the label of the next state x, step the DFA; the (clipped) input for x, or None if the run is over."""
        if self.state is None:
            raise RuntimeError("call reset(x0) before step(x)")
        if self.status is not Status.RUNNING:
            return None
        self.t += 1
        row = self._one_state(x)
        if row is None:
            self.status = Status.INVALID_STATE
            return None
        states, status = self._read([self.state], [self.status], row, self.t)
        self.state, self.status = states[0], status[0]
        return self._control(states, row)[0] if self.status is Status.RUNNING else None

    def _one_state(self, x: object) -> np.ndarray | None:
        """x as one row (1, n) of floats, or None when it is not one state of the system's dimension."""
        try:
            row = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            return None
        n = self.n_states
        return row.reshape(1, n) if n is not None and row.shape in ((n,), (1, n)) else None

    # ---- a batch -------------------------------------------------------------------------------
    def simulate(self, x0: np.ndarray) -> SupervisedRun:
        """Runs from every row of x0 under the supervisor until each is over (needs the system and a horizon cap)."""
        if self.system is None or self.horizon_cap is None:
            raise ConfigError("simulating the supervisor needs its system and horizon cap")
        x = np.atleast_2d(np.array(x0, dtype=float))  # a copy: the caller's x0 stays as it was
        if x.ndim != 2 or x.shape[1] != self.n_states:
            raise ConfigError(f"simulate takes initial states of shape (k, {self.n_states}), got {x.shape}")
        k = len(x)
        states_out = np.full((self.horizon_cap + 1, *x.shape), np.nan)
        dfa_out = np.full((self.horizon_cap + 1, k), None, dtype=object)
        end = np.zeros(k, dtype=int)
        q, status = [self.dfa.initial] * k, [Status.RUNNING] * k
        for t in range(self.horizon_cap + 1):
            running = np.flatnonzero([s is Status.RUNNING for s in status])
            x_run = x[running]
            new_q, new_status = self._read([q[i] for i in running], [status[i] for i in running], x_run, t)
            states_out[t, running], dfa_out[t, running], end[running] = x_run, new_q, t
            for j, i in enumerate(running):
                q[i], status[i] = new_q[j], new_status[j]
            keep = np.array([s is Status.RUNNING for s in new_status], dtype=bool)
            if not keep.any():
                break
            idx, on = running[keep], [new_q[j] for j in np.flatnonzero(keep)]
            x[idx] = self.system.step(x[idx], self._control(on, x[idx]), t)
        return SupervisedRun(states_out[: end.max() + 1], dfa_out[: end.max() + 1], status, end)

    # ---- the logic shared by both --------------------------------------------------------------
    def _read(self, states: list[str], status: list[Status], x: np.ndarray, t: int) -> tuple[list[str], list[Status]]:
        """The DFA states and statuses after reading x (one row per run) at step t (t = 0: the starts)."""
        finite = np.isfinite(x).all(axis=1)
        in_x0 = (
            self.initial_set.contains_points(x)
            if t == 0 and self.initial_set is not None
            else np.ones(len(x), dtype=bool)
        )
        inside = self.labeller.in_workspace(x)
        labels = self.labeller.label_matrix(x)
        names = self.labeller.names
        out_q, out_s = list(states), list(status)
        for i, (q, row) in enumerate(zip(states, labels, strict=True)):
            if not finite[i]:
                out_s[i] = Status.INVALID_STATE
                continue
            if not in_x0[i]:
                out_s[i] = Status.OUTSIDE_X0
                continue
            if not inside[i]:
                out_s[i] = Status.LEFT_WORKSPACE
                continue
            key = (q, row.tobytes())
            nxt = self._next.get(key)
            if nxt is None:
                nxt = self._next[key] = self.dfa.step(q, frozenset(n for n, hit in zip(names, row, strict=True) if hit))
            out_q[i] = nxt
            if nxt in self.sinks:
                out_s[i] = Status.REJECTED
            elif nxt in self.good:
                out_s[i] = Status.DONE
            elif self.horizon_cap is not None and t >= self.horizon_cap:
                out_s[i] = Status.HORIZON_CAP
            elif nxt not in self.mode:
                out_s[i] = Status.NO_MODE
            elif not self._in_tube(t, nxt, x[i]):
                out_s[i] = Status.OUTSIDE_TUBE
        return out_q, out_s

    def _in_tube(self, t: int, q: str, x: np.ndarray) -> bool:
        """x lies in the tube's box of DFA state q at step t (True when no tube is given)."""
        if self.tube is None:
            return True
        box = self.tube[t].get(q) if t < len(self.tube) else None
        return box is not None and bool(np.all((box[0] <= x) & (x <= box[1])))

    def _control(self, states: list[str], x: np.ndarray) -> np.ndarray:
        """mode[q] applied to each row of x, clipped to the system's input box (when the system is known)."""
        first = self.controllers[self.mode[states[0]]]
        u = np.empty((len(x), first.out_dim))
        for q in set(states):
            rows = np.array([s == q for s in states])
            u[rows] = self.controllers[self.mode[q]](x[rows])
        return self.system.clip(u) if self.system is not None else u
