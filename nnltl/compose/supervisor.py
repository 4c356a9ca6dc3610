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
`simulate` runs a batch through the very same two methods (`_read`, `_control`, vectorised over runs: one
DFA step per distinct (state, label), one controller call per mode), so validation checks exactly what is
deployed. `nnltl.deploy.export.load_supervisor` reads an export bundle or a run directory.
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
        self._states = list(dfa.states)
        self._index = {q: i for i, q in enumerate(self._states)}
        self._next: dict[tuple[str, bytes], int] = {}
        self._mode_of = np.array([self.mode.get(q) for q in self._states], dtype=object)
        # per DFA state, the status of a run that has just entered it (before the cap and the tube)
        self._fate = np.array(
            [
                _CODE[Status.REJECTED if q in self.sinks else Status.DONE if q in self.good else Status.NO_MODE]
                if q in self.sinks or q in self.good or q not in self.mode
                else _RUNNING
                for q in self._states
            ]
        )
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
        q, status = self._read(np.array([self._index[self.state]]), row, self.t)
        self.state, self.status = self._states[q[0]], _STATUSES[status[0]]
        return self._control(q, row)[0] if self.status is Status.RUNNING else None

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
        q = np.full(k, self._index[self.dfa.initial])
        running = np.arange(k)
        names = np.array(self._states, dtype=object)
        status = np.full(k, _RUNNING)
        for t in range(self.horizon_cap + 1):
            x_run = x[running]
            new_q, new_status = self._read(q[running], x_run, t)
            states_out[t, running], dfa_out[t, running], end[running] = x_run, names[new_q], t
            q[running], status[running] = new_q, new_status
            running = running[new_status == _RUNNING]
            if not running.size:
                break
            x[running] = self.system.step(x[running], self._control(q[running], x[running]), t)
        last = end.max() + 1
        return SupervisedRun(states_out[:last], dfa_out[:last], [_STATUSES[s] for s in status], end)

    # ---- the logic shared by both --------------------------------------------------------------
    def _read(self, q: np.ndarray, x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        """The DFA states (indices into dfa.states) and statuses (indices into Status) of running runs in DFA
        states q after reading x (one row per run) at step t (t = 0: the starts)."""
        status = np.full(len(x), _RUNNING)
        ok = np.isfinite(x).all(axis=1)
        status[~ok] = _CODE[Status.INVALID_STATE]
        if t == 0 and self.initial_set is not None:
            out = ok & ~self.initial_set.contains_points(x)
            status[out], ok = _CODE[Status.OUTSIDE_X0], ok & ~out
        out = ok & ~self.labeller.in_workspace(x)
        status[out], ok = _CODE[Status.LEFT_WORKSPACE], ok & ~out
        q = q.copy()
        q[ok] = self._transitions(q[ok], self.labeller.label_matrix(x[ok]))
        fate = self._fate[q]
        if self.horizon_cap is not None and t >= self.horizon_cap:  # the cap comes before a missing mode
            fate = np.where(np.isin(fate, [_RUNNING, _CODE[Status.NO_MODE]]), _CODE[Status.HORIZON_CAP], fate)
        status[ok] = fate[ok]
        for s in np.unique(q[status == _RUNNING]):
            rows = np.flatnonzero((status == _RUNNING) & (q == s))
            status[rows[~self._in_tube(t, self._states[s], x[rows])]] = _CODE[Status.OUTSIDE_TUBE]
        return q, status

    def _transitions(self, q: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """delta(q_i, L_i) per run (label rows `labels`), one DFA step per distinct (state, label row)."""
        if not len(q):
            return q
        n = labels.shape[1]
        if n + len(self._states).bit_length() < 63:  # (state, label row) as one integer
            keys = (q.astype(np.int64) << n) | (labels.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64)))
            _, first, back = np.unique(keys, return_index=True, return_inverse=True)
        else:
            _, first, back = np.unique(np.c_[q, labels], axis=0, return_index=True, return_inverse=True)
        nxt = np.empty(len(first), dtype=int)
        for j, i in enumerate(first):
            key = (self._states[q[i]], labels[i].tobytes())
            if key not in self._next:
                symbol = frozenset(name for name, hit in zip(self.labeller.names, labels[i], strict=True) if hit)
                self._next[key] = self._index[self.dfa.step(key[0], symbol)]
            nxt[j] = self._next[key]
        return nxt[back.ravel()]

    def _in_tube(self, t: int, q: str, x: np.ndarray) -> np.ndarray:
        """Per row of x: it lies in the tube's box of DFA state q at step t (all True when no tube is given)."""
        if self.tube is None:
            return np.ones(len(x), dtype=bool)
        box = self.tube[t].get(q) if t < len(self.tube) else None
        if box is None:
            return np.zeros(len(x), dtype=bool)
        inside: np.ndarray = np.all((box[0] <= x) & (x <= box[1]), axis=1)
        return inside

    def _control(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """mode[q_i] applied to row i of x (all rows of one controller at once), clipped to the system's input
        box (when the system is known)."""
        modes = self._mode_of[q]
        u = np.empty((len(x), self.controllers[modes[0]].out_dim))
        for name in dict.fromkeys(modes):
            rows = modes == name
            u[rows] = self.controllers[name](x[rows])
        return self.system.clip(u) if self.system is not None else u


_STATUSES = list(Status)
_CODE = {s: i for i, s in enumerate(_STATUSES)}
_RUNNING = _CODE[Status.RUNNING]
