"""Per-step widths of the Reach-SDP and lp boxes against the sampled states: case I's X0 under xi2.

Reads the two bench.json files of
    python -m nnltl.reach.bench benchmark=quadrotor_30_xi2 reach=B runs=1 memory=false benchmark.steps=8 \
        '~benchmark.initial_set' '+benchmark.initial_set={type: ellipsoid, center: [3.5, 3.5, 2.9, 0.0, 0.0, 0.0], shape: [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]}'
(B = lp, sdp; copied here as case1_xi2_B.json), and of the same command with reach=sdp
reach.output=parallelotope (case1_xi2_sdp_parallelotope.json, the defaults of conf/reach/sdp.yaml otherwise),
and plots, per state coordinate, the width of each backend's bounding box over the step, with the width of
the sampled states. Run: python experiments/reach_sdp/widths.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

HERE = Path(__file__).resolve().parent
NAMES = ["p_x", "p_y", "p_z", "v_x", "v_y", "v_z"]


def widths(bench: dict, key: str) -> np.ndarray:
    """(steps, 6) widths of the `key` box ('reach' or 'sampled') per step."""
    return np.array([np.subtract(s[key]["hi"], s[key]["lo"]) for s in bench["steps"]])


def main() -> None:
    runs = {b: json.loads((HERE / f"case1_xi2_{b}.json").read_text()) for b in ("lp", "sdp", "sdp_parallelotope")}
    steps = [s["t"] for s in runs["sdp"]["steps"]]
    fig = FigureCanvasAgg(Figure(figsize=(11, 5.6))).figure
    axes = fig.subplots(2, 3, sharex=True)
    for k, ax in enumerate(axes.flat):
        ax.plot(
            steps,
            widths(runs["sdp"], "reach")[:, k],
            "o-",
            color="tab:red",
            label="Reach-SDP, box output (old defaults)",
        )
        ax.plot(
            steps,
            widths(runs["sdp_parallelotope"], "reach")[:, k],
            "^-",
            color="tab:green",
            label="Reach-SDP, parallelotope output",
        )
        ax.plot(steps, widths(runs["lp"], "reach")[:, k], "s-", color="tab:blue", label="lp zonotopes (bounding box)")
        ax.plot(steps, widths(runs["sdp"], "sampled")[:, k], "k--", label="sampled states (10,000)")
        ax.set_title(NAMES[k], fontsize=10)
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    for ax in axes[1]:
        ax.set_xlabel("step t")
    for ax in axes[:, 0]:
        ax.set_ylabel("width")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, frameon=False, fontsize=9)
    fig.suptitle("Case I, xi2 from X0: width of the reach set per coordinate and step", fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    out = HERE / "case1_xi2_widths.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
