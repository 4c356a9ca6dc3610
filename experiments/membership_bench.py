"""Point membership in the lp backend's reach sets: the LP path and the order of the union's tests.

The Monte-Carlo validation of a verified strategy asks, for every simulated state, whether it
lies in its reach set, a union of 6-D zonotopes of order 15-50. Such pieces have too many facets,
so a point that the cheap certificates leave undecided costs an LP. Measured side by side on the
same points (the states of case I's X0 under xi2 against the lp reach sets), with equal answers
checked: (1) a fresh LP per point against one warm-started HiGHS model per piece; (2) the union
asking its pieces one after another against cheap certificates of every piece first.

Run: python experiments/membership_bench.py [--samples K] [--steps T]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from hydra import compose, initialize_config_dir
from scipy.optimize import linprog

from nnltl.config.stages import instantiate_stage
from nnltl.run.app import CONF_DIR
from nnltl.run.orchestrator import build_problem
from nnltl.sets import zonotope as zmod


def fresh_lp(z: zmod.Zonotope, x: np.ndarray) -> bool:
    """The previous path: min t s.t. G xi = x - c, |xi| <= t, one scipy/HiGHS LP per point."""
    G = z.generators
    n, q = G.shape
    A_ub = np.block([[np.eye(q), -np.ones((q, 1))], [-np.eye(q), -np.ones((q, 1))]])
    res = linprog(
        np.r_[np.zeros(q), 1.0],
        A_ub=A_ub,
        b_ub=np.zeros(2 * q),
        A_eq=np.c_[G, np.zeros(n)],
        b_eq=x - z.center,
        bounds=[(None, None)] * q + [(0, None)],
        method="highs",
    )
    return bool(res.status == 0 and res.x[-1] <= 1.0 + 1e-9)


def pieces_one_after_another(s, points: np.ndarray) -> np.ndarray:
    """The previous union order: each piece's exact test on the points no earlier piece contains."""
    inside = np.zeros(len(points), dtype=bool)
    for piece in getattr(s, "pieces", [s]):
        lo, hi = piece.bounds()
        todo = np.flatnonzero(~inside & np.all((points >= lo) & (points <= hi), axis=1))
        if todo.size:
            inside[todo] = piece.contains_points(points[todo])
    return inside


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=500)
    parser.add_argument("--steps", type=int, default=18)
    args = parser.parse_args()
    if args.samples < 1 or args.steps < 1:
        parser.error("--samples and --steps must be >= 1")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+experiment=case1", "tracking=none"])
    problem = build_problem(cfg)
    backend = instantiate_stage(cfg.reach, "reach")
    stream = backend.reach(problem.system, problem.controllers["xi2"], problem.initial_set)
    sets = [next(stream) for _ in range(args.steps)]
    traj = problem.system.simulate(
        problem.controllers["xi2"], problem.initial_set.sample(args.samples, np.random.default_rng(0)), args.steps
    )
    pairs = []  # (piece, undecided points in it)
    for t, s in enumerate(sets, start=1):
        for piece in getattr(s, "pieces", [s]):
            lo, hi = piece.bounds()
            pts = traj[t][np.all((traj[t] >= lo) & (traj[t] <= hi), axis=1)]
            if len(pts):
                proved_in, proved_out = zmod.cheap_membership(piece, pts)
                pairs.append((piece, pts[~(proved_in | proved_out)]))
    count = sum(len(p) for _, p in pairs)
    if count == 0:
        parser.error("the cheap certificates decided every point: nothing for the LPs to measure (try more --samples)")
    tick = time.perf_counter()
    new = [zmod._lp_contains(z, p) for z, p in pairs]
    warm = time.perf_counter() - tick
    tick = time.perf_counter()
    old = [np.array([fresh_lp(z, x) for x in p], dtype=bool) for z, p in pairs]
    fresh = time.perf_counter() - tick
    same = all(np.array_equal(a, b) for a, b in zip(new, old, strict=True))
    orders = sorted({z.order for z, _ in pairs})
    print(
        f"{count} undecided point-piece pairs over {len(pairs)} zonotopes (orders {orders[0]}-{orders[-1]}), "
        f"{sum(int(a.sum()) for a in new)} inside"
    )
    print(
        f"fresh LP per point: {fresh:.2f} s ({1e3 * fresh / count:.2f} ms each); warm-started model: {warm:.2f} s "
        f"({1e3 * warm / count:.2f} ms each); ratio {fresh / warm:.1f}; same answers: {same}"
    )
    tick = time.perf_counter()
    by_union = [s.contains_points(traj[t]) for t, s in enumerate(sets, start=1)]
    union = time.perf_counter() - tick
    tick = time.perf_counter()
    by_piece = [pieces_one_after_another(s, traj[t]) for t, s in enumerate(sets, start=1)]
    one_by_one = time.perf_counter() - tick
    same = all(np.array_equal(a, b) for a, b in zip(by_union, by_piece, strict=True))
    print(
        f"union membership of {args.samples} x {args.steps} states (warm-started LPs in both): pieces one after another "
        f"{one_by_one:.2f} s; cheap certificates of every piece first {union:.2f} s; ratio {one_by_one / union:.1f}; "
        f"same answers: {same}; all inside: {all(a.all() for a in by_union)}"
    )


if __name__ == "__main__":
    main()
