"""Replay a verified event-triggered strategy in closed loop and plot the runs.

    python experiments/event/replay.py PATH [--x0 X0 ...] [--runs N] [--seed S] [--png FILE]

PATH is a run directory of `composition=event` (result.json + .hydra/config.yaml) or a bundle written
by `python -m nnltl.deploy.export RUN_DIR OUT`. The supervisor is the deployed one (nnltl.compose.supervisor.Supervisor
.load); each run calls `u = supervisor.step(x)` on the state the system reaches, as a robot would.
Initial states: every --x0 (comma-separated coordinates; write --x0=-0.5,1 when the first is
negative), else --runs samples of X0 (both a run directory and a bundle hold it); a state outside X0
ends its run at once (`outside_x0`). Prints each run's DFA state changes and how it ended, and
writes the figure (default PATH/replay.png): the runs over the regions, coloured by DFA state.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from nnltl.compose.supervisor import Status, SupervisedRun, Supervisor
from nnltl.deploy.export import load_supervisor
from nnltl.errors import ConfigError, run_command
from nnltl.figures.plots import plot_supervised


def replay(supervisor: Supervisor, x0: np.ndarray) -> tuple[list[np.ndarray], list[str], Status]:
    """One closed-loop run from x0: the states and DFA states read, and how the run ended."""
    xs, qs = [np.asarray(x0, dtype=float)], []
    u = supervisor.reset(xs[0])
    qs.append(supervisor.state)
    while u is not None:
        xs.append(supervisor.system.step(xs[-1][None], u[None], supervisor.t)[0])
        u = supervisor.step(xs[-1])
        qs.append(supervisor.state)
    return xs, qs, supervisor.status


def changes(supervisor: Supervisor, xs: list[np.ndarray], qs: list[str], status: Status) -> list[str]:
    """The lines printed for one run: its start, every DFA state change, its end."""

    def mode(q: str) -> str:
        return supervisor.mode.get(q, "done: a good prefix" if q in supervisor.good else "no controller")

    lines = [f"  t=0: DFA state {qs[0]} ({mode(qs[0])}) at x = {np.round(xs[0], 3).tolist()}"]
    lines += [
        f"  t={t}: DFA state {qs[t - 1]} -> {qs[t]} ({mode(qs[t])}) at x = {np.round(xs[t], 3).tolist()}"
        for t in range(1, len(qs))
        if qs[t] != qs[t - 1]
    ]
    lines.append(f"  {status.value} after reading x_{len(qs) - 1}")
    return lines


def initial_states(supervisor: Supervisor, given: list[str], runs: int, seed: int) -> np.ndarray:
    """The --x0 states, else `runs` samples of the supervisor's X0 (a run directory's or a bundle's)."""
    n = supervisor.system.n_states
    if given:
        x0 = np.array([[float(v) for v in s.split(",")] for s in given])
        if x0.shape[1] != n:
            raise ConfigError(f"--x0 has {x0.shape[1]} coordinates, the system has {n} states")
        return x0
    return supervisor.initial_set.sample(runs, np.random.default_rng(seed))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", type=Path, help="a composition=event run directory or an export bundle")
    parser.add_argument("--x0", action="append", default=[], help="an initial state, comma-separated (repeatable)")
    parser.add_argument("--runs", type=int, default=5, help="samples of the run's X0 when no --x0 is given")
    parser.add_argument("--seed", type=int, default=0, help="seeds those samples")
    parser.add_argument("--png", type=Path, help="the figure (default PATH/replay.png)")
    args = parser.parse_args(argv)
    supervisor = load_supervisor(args.path)
    x0 = initial_states(supervisor, args.x0, args.runs, args.seed)
    runs = [replay(supervisor, x) for x in x0]
    for k, (xs, qs, status) in enumerate(runs):
        print(f"run {k}:")
        print("\n".join(changes(supervisor, xs, qs, status)))
    length = max(len(xs) for xs, _, _ in runs)
    states = np.full((length, len(runs), supervisor.system.n_states), np.nan)
    dfa_states = np.full((length, len(runs)), None, dtype=object)
    for k, (xs, qs, _) in enumerate(runs):
        states[: len(xs), k], dfa_states[: len(qs), k] = xs, qs
    record = SupervisedRun(
        states, dfa_states, [status for _, _, status in runs], np.array([len(xs) - 1 for xs, _, _ in runs])
    )
    png = args.png or args.path / "replay.png"
    plot_supervised(png, supervisor, record, f"{len(runs)} closed-loop runs of the supervisor of {args.path.name}")
    print(f"figure: {png}")


if __name__ == "__main__":
    run_command(main)
