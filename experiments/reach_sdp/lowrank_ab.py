"""Compare versions of the LOWRANK solver (plugins/reach/sdp_ipm.py) on facet SDPs dumped from a run.

    python experiments/reach_sdp/lowrank_ab.py dump DUMP.pkl +experiment=case2 reach=sdp counterexample.first=0 \
        reach.workers=1 tracking=none plots.enabled=false
    python experiments/reach_sdp/lowrank_ab.py compare DUMP.pkl ROUNDS OLD_sdp_ipm.py NEW_sdp_ipm.py ...

`dump` runs `python -m nnltl` with the overrides given and keeps the first 8 facet SDPs of each size band
(D < 30, 30 <= D < 55, D >= 68), each as its forms, sign pattern, F0 and objective; it stops the run when all
three bands are full. `compare` solves every dumped SDP with each version of the module (its LMI built and
solved, as a step does), the versions alternating, ROUNDS times, and prints per band the least CPU time over
the rounds, the iterations, and whether the statuses and optima agree with the first version's.
"""

from __future__ import annotations

import importlib.util
import pickle
import sys
import time

BANDS = ((0, 30), (30, 55), (68, 10**9))
PER_BAND = 8


def dump(path: str, overrides: list[str]) -> int:
    from nnltl.run.app import cli
    from nnltl_plugins.reach import sdp_ipm

    bands: dict[int, list] = {k: [] for k in range(len(BANDS))}
    build, solve = sdp_ipm.LMI.__init__, sdp_ipm.LMI.solve

    def keeping_forms(self, F, nonneg, *args, **kwargs):
        self._dumped = (F.copy(), nonneg.copy())
        build(self, F, nonneg, *args, **kwargs)

    def dumping(self, F0, c, **options):
        band = next((k for k, (lo, hi) in enumerate(BANDS) if lo <= self.D < hi), None)
        if band is not None and len(bands[band]) < PER_BAND:
            bands[band].append((self._dumped, F0, c, options))
            with open(path, "wb") as out:
                pickle.dump(bands, out)
            if all(len(items) == PER_BAND for items in bands.values()):
                print(f"dumped {PER_BAND} SDPs per band to {path}", file=sys.stderr)
                raise SystemExit(0)
        return solve(self, F0, c, **options)

    sdp_ipm.LMI.__init__, sdp_ipm.LMI.solve = keeping_forms, dumping
    sys.argv = [sys.argv[0], *overrides]
    return cli()


def _load_module(path: str, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def compare(path: str, rounds: int, versions: list[str]) -> None:
    with open(path, "rb") as source:
        bands = pickle.load(source)
    modules = [_load_module(v, f"lowrank_version_{k}") for k, v in enumerate(versions)]
    best: dict[tuple[int, int], float] = {}
    results: dict[tuple[int, int], list] = {}
    for _ in range(rounds):
        for k, module in enumerate(modules):
            for band, items in bands.items():
                seconds, found = 0.0, []
                for (F, nonneg), F0, c, options in items:
                    start = time.process_time()
                    result = module.LMI(F, nonneg).solve(F0, c, **options)
                    seconds += time.process_time() - start
                    found.append(result)
                best[k, band] = min(best.get((k, band), float("inf")), seconds)
                results[k, band] = found
    for band, items in bands.items():
        dims = sorted({F.shape[1] for (F, _), *_ in items})
        line = [f"band D in {dims}:"]
        for k in range(len(modules)):
            its = sum(r.iterations for r in results[k, band])
            line.append(f"v{k} {best[k, band]:.3f} s CPU, {its} iterations")
            if k:
                ref = results[0, band]
                same = all(a.status == b.status for a, b in zip(ref, results[k, band], strict=True))
                diff = max(
                    abs(a.primal_objective - b.primal_objective) for a, b in zip(ref, results[k, band], strict=True)
                )
                line.append(f"(statuses {'the same' if same else 'DIFFERENT'}, optima within {diff:.1e})")
        print(" ".join(line))
    for k, version in enumerate(versions):
        print(f"v{k} = {version}: {sum(best[k, b] for b in bands):.3f} s CPU in all")


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "dump":
        sys.exit(dump(sys.argv[2], sys.argv[3:]))
    if len(sys.argv) >= 5 and sys.argv[1] == "compare":
        compare(sys.argv[2], int(sys.argv[3]), sys.argv[4:])
        sys.exit(0)
    print(__doc__, file=sys.stderr)
    sys.exit(2)
