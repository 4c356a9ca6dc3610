"""The reach backends' settings (conf/reach/): names, types, defaults, help texts and value checks, declared once.
Light on purpose (no numpy, solver or torch import): it is imported to register the schemas before a config is
composed. Each backend's settings extend PartitionSettings, the partitioning of X0 shared by every backend
(nnltl.reach.partition_settings; X0 whole unless the backend's settings say otherwise)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from nnltl.config.settings import register, setting
from nnltl.errors import ConfigError
from nnltl.reach.partition_settings import PARTITION_HELP, PartitionSettings

ROUND_OFF = "outward padding of every set, covering float round-off: `round_off_abs` plus `round_off_rel` times the bound's magnitude"

SLOPES = ("parallel", "adaptive")
INTERMEDIATE = ("adaptive", "best")
LP_OUTPUTS = ("zonotope", "box", "polytope")
ALPHA_LAYERS = ("output", "clip", "all")
ALPHA_OBJECTIVES = ("width", "gap", "concrete", "none")

SOLVERS = ("CLARABEL", "SCS", "CVXOPT", "LOWRANK")
CVXOPT_KKT_SOLVERS = ("chol", "chol2", "ldl", "ldl2", "qr")  # conelp's built-in ones
LOWRANK_OPTIONS = ("feastol", "gaptol", "max_iters", "step_fraction")  # sdp_ipm.LMI.solve's
SDP_OUTPUTS = ("box", "polytope", "parallelotope", "ellipsoid")
SCALINGS = ("bounds", "none")
BOX_FACETS = ("sdp", "zonotope", "none")  # parallelotope output: how its extra box facets are bounded
INPUT_PAIRS = ("all", "opposite")  # which products of input facets are QCs (sdp_qc.add_polytope_input_qcs)


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"reach.{name} must be one of {', '.join(allowed)}, got {value!r}")


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class IntervalSettings(PartitionSettings):
    """reach=interval."""

    round_off_abs: float = setting(1e-9, help=ROUND_OFF)
    round_off_rel: float = setting(1e-9, help="see `round_off_abs`")


@dataclass(frozen=True)
class LPSettings(PartitionSettings):
    """reach=lp."""

    partition: str = setting("uniform", help=PARTITION_HELP)
    intermediate: str = setting(
        "adaptive",
        help="hidden-layer pre-activation bounds: `adaptive` (CROWN) or `best` (also "
        "intersected with further relaxations of earlier layers: tighter, about 3x slower)",
    )
    lower_slope: str = setting(
        "parallel",
        help="lower relaxation: `parallel` (same slope as the upper line: ReLU's chord; tanh/sigmoid: two lines of the chord's slope) or `adaptive` (ReLU: CROWN's 0/1 slope; tanh/sigmoid: CROWN's tangent and chord lines)",
    )
    max_generators: int = setting(
        50,
        help="generators kept per piece before order reduction (Girard; including the n "
        "round-off columns; must be at least the state dimension)",
    )
    output: str = setting(
        "zonotope",
        help="the set yielded: `zonotope` (a union of zonotopes when there are several "
        "pieces; for a polytope X0 a template polytope), `box` (their bounding box), `polytope` (a "
        "template polytope around them)",
    )
    polytope_template: str = setting(
        "octagon", help="`output=polytope`: facet normals `box` (+-e_i) or `octagon` (also +-e_i +- e_j)"
    )
    ellipsoid_generators: int | None = setting(
        None, help="generators of the zonotope that encloses an ellipsoidal X0 (`null`: 2n)"
    )
    round_off_abs: float = setting(1e-9, help=ROUND_OFF)
    round_off_rel: float = setting(1e-9, help="see `round_off_abs`")
    alpha_steps: int = setting(
        0,
        help="alpha-CROWN: projected Adam steps on the unstable ReLUs' lower slopes, per piece, "
        "bounded row and bound direction, per step (0: plain CROWN); every iterate is sound, the "
        "best is kept",
    )
    alpha_lr: float = setting(0.2, help="alpha-CROWN: Adam's step size on the slopes (kept in [0, 1])")
    alpha_layers: str = setting(
        "clip",
        help="alpha-CROWN: bounds optimised: `output` (the clipped controller output), "
        "`clip` (also the raw output's and the clip layers' pre-activation bounds), `all` (also "
        "every hidden layer's: tighter, about `alpha_steps` times slower)",
    )
    alpha_objective: str = setting(
        "width",
        help="alpha-CROWN: what the output's slopes minimise: `width` (the next "
        "state's box, each dimension divided by its current width), `gap` (only the relaxation "
        "gap's part of it), `concrete` (the output bounds' widths), `none` (the output keeps "
        "`lower_slope`; only intermediate bounds optimised)",
    )
    time_splits: int = setting(
        0,
        help="branching in time: per step, bound the controller on the 2^k halves of each piece, "
        "cut along its k generators of highest score, and merge them back into one affine bound "
        "(the piece count stays; about 2^k + 1 times the work)",
    )
    time_budget: int = setting(
        0,
        help="branching in time: before each step, bisect the pieces whose next sets are widest "
        "along their generator of highest score and keep both halves, up to this many pieces in all "
        "(0: off; `partition` `none` or `uniform`)",
    )
    unroll_steps: int = setting(
        0,
        help="0: one step at a time (above); W >= 1: each step's set bounded by CROWN through "
        "the last W steps of the closed loop, back to the set W steps earlier (below; `partition` "
        "`none` or `uniform`, `time_splits` and `time_budget` 0; best with "
        "`lower_slope=adaptive`)",
    )
    chunk: int = setting(
        64,
        help="`unroll_steps` > 0: pieces bounded together in one batch; the sets are the same "
        "whatever the value, only speed and memory change (6,144 pieces of the 4x128 controller, 2 "
        "steps: 22 s at 64, 26 s at 256, and one batch took 825 s for 4 steps; 224 pieces of 3x64 over "
        "30 steps are about 8 % faster in one batch)",
    )

    def check(self) -> None:
        super().check()
        _choice("lower_slope", self.lower_slope, SLOPES)
        _choice("intermediate", self.intermediate, INTERMEDIATE)
        _choice("output", self.output, LP_OUTPUTS)
        _choice("polytope_template", self.polytope_template, ("box", "octagon"))
        if self.max_generators < 1:
            raise ConfigError(f"reach.max_generators must be a positive integer, got {self.max_generators}")
        if self.alpha_steps < 0 or not self.alpha_lr > 0:
            raise ConfigError(
                f"reach.alpha_steps must be a non-negative integer and reach.alpha_lr positive, "
                f"got {self.alpha_steps}, {self.alpha_lr}"
            )
        _choice("alpha_layers", self.alpha_layers, ALPHA_LAYERS)
        _choice("alpha_objective", self.alpha_objective, ALPHA_OBJECTIVES)
        if not 0 <= self.time_splits <= 8:
            raise ConfigError(f"reach.time_splits must be an integer in 0..8, got {self.time_splits}")
        if self.time_budget < 0:
            raise ConfigError(f"reach.time_budget must be a non-negative integer, got {self.time_budget}")
        if self.time_budget > 0 and self.partition == "adaptive":
            raise ConfigError(
                "reach.time_budget needs reach.partition none or uniform (adaptive refinement re-runs pieces of X0)"
            )
        if self.unroll_steps < 0:
            raise ConfigError(f"reach.unroll_steps must be a non-negative integer, got {self.unroll_steps}")
        if self.unroll_steps > 0 and (self.partition == "adaptive" or self.time_budget or self.time_splits):
            raise ConfigError(
                "reach.unroll_steps needs reach.partition none or uniform, and time_splits and time_budget 0"
            )
        if self.chunk < 1:
            raise ConfigError(f"reach.chunk must be a positive integer, got {self.chunk}")


def _default_solver_options() -> dict[str, dict[str, Any]]:
    # Clarabel's default is 1e-8. The QC multipliers are linearly dependent (several forms per ReLU span the same
    # linear space: a rank-deficient KKT system); with 1e-8 Clarabel stalled at OPTIMAL_INACCURATE (dual residual
    # ~1e-6) on the quadrotor, with 1e-7 it ends OPTIMAL. CVXOPT: conelp's kktsolver chol (Cholesky of the Schur
    # complement). LOWRANK takes feastol, gaptol (1e-7 each), max_iters (100), step_fraction (0.9).
    return {
        "CLARABEL": {"static_regularization_constant": 1e-7},
        "SCS": {},
        "CVXOPT": {"kktsolver": "chol"},
        "LOWRANK": {},
    }


def _default_solver_retries() -> dict[str, list[dict[str, Any]]]:
    # CLARABEL: quadrotor SDPs that stopped at OPTIMAL_INACCURATE by a hair ended OPTIMAL with one of these.
    # CVXOPT: chol fails on a rank-deficient KKT system; qr is conelp's own default for PSD cones.
    # LOWRANK: a stalled solve; shorter steps keep the iterates further from the boundary.
    return {
        "CLARABEL": [
            {"max_step_fraction": 0.9},
            {"equilibrate_enable": False},
            {"static_regularization_constant": 1e-6},
        ],
        "SCS": [],
        "CVXOPT": [{"kktsolver": "ldl"}, {"kktsolver": "qr"}],
        "LOWRANK": [{"step_fraction": 0.7}],
    }


@dataclass(frozen=True)
class SDPSettings(PartitionSettings):
    """reach=sdp."""

    solver: str = setting(
        "LOWRANK",
        help="`LOWRANK` (nnltl's interior point for these LMIs, below; not with "
        "`output=ellipsoid`), `CLARABEL` (interior point), `CVXOPT` (interior point on the Schur "
        "complement; not with `output=ellipsoid`) or `SCS` (first order); any status but OPTIMAL fails "
        "the edge (`solver_failed`)",
    )
    solver_options: dict[str, Any] = setting(
        factory=_default_solver_options,
        help="options passed to the chosen solver "
        "(a flat mapping, or one per solver as by default: Clarabel's regularisation "
        "1e-7 instead of 1e-8, which stalled at OPTIMAL_INACCURATE on the quadrotor; "
        "CVXOPT's `kktsolver`; LOWRANK's `feastol`, `gaptol`, `max_iters`, "
        "`step_fraction`)",
    )
    solver_retries: Any = setting(
        factory=_default_solver_retries,
        help="per solver, options tried in turn (each merged "
        "over `solver_options`) when a solve does not end OPTIMAL; still not OPTIMAL: "
        "`solver_failed` (LOWRANK: shorter steps)",
    )
    workers: int | str = setting(
        "auto",
        help="processes that solve one step's facet programs side by side (one per "
        "CPU with `auto`; `1`: in the run's own process). They are forked once per reach "
        "pass and receive each step's program; a worker that finishes takes the next facet. "
        "Each answer's certificate is checked in the worker that solved it, by the same "
        "code as a solve in the run's process. A worker that dies is dropped and its facet "
        "solved again (in the run's process when none is left)",
    )
    output: str = setting(
        "parallelotope",
        help="`box` (facets +-e_i), `polytope` (facets `directions`), `parallelotope` "
        "(facets chosen per step, see below) or `ellipsoid` (a bounding ellipsoid of small volume, by a "
        "log-det program)",
    )
    directions: Any = setting(
        "octagon", help="`output=polytope`: `box`, `octagon`, or an explicit list of facet normals"
    )
    with_box: str = setting(
        "sdp",
        help="`output=parallelotope`: also bound the box facets +-e_i (the set is the "
        "intersection), by SDPs (`sdp`), by the zonotope of `zonotope_bounds` (`zonotope`: no SDP, "
        "looser), or not (`none`)",
    )
    max_condition: float = setting(
        1e6,
        help="`output=parallelotope`: use the box facets for a step whose mapped template "
        "has a larger condition number",
    )
    zonotope_bounds: bool = setting(
        True,
        help="carry the `lp` backend's zonotope alongside: pre-activations also bounded "
        "over it, every facet offset at most its support",
    )
    max_generators: int = setting(50, help="the order budget of that zonotope (as `lp`'s `max_generators`)")
    bounds: str = setting(
        "lp", help="pre-activation bounds: `interval` or `lp` (CROWN: fewer undecided ReLUs, smaller programs)"
    )
    coupling: str = setting(
        "none", help="constraints between pairs of ReLUs: `all` pairs, pairs within a `layer`, or `none`"
    )
    input_pairs: str = setting(
        "opposite",
        help="which products of two input facets are constraints: `all` pairs (the "
        "published method's) or only `opposite` facets (the slab of each direction; far fewer "
        "multipliers)",
    )
    scaling: str = setting(
        "bounds",
        help="coordinates scaled to [-1, 1] / [0, 1] by their bounds (same problem, better "
        "conditioned; rebuilt each step), or `none` (problems compiled once and re-solved)",
    )
    round_off_abs: float = setting(1e-9, help=ROUND_OFF)
    round_off_rel: float = setting(1e-9, help="see `round_off_abs`")

    def __post_init__(self) -> None:
        object.__setattr__(self, "solver", str(self.solver).upper())
        super().__post_init__()

    def check(self) -> None:
        super().check()
        if self.solver not in SOLVERS:
            raise ConfigError(f"reach.solver must be one of {', '.join(SOLVERS)}, not {self.solver!r}")
        if self.output not in SDP_OUTPUTS:
            raise ConfigError(f"reach.output must be one of {', '.join(SDP_OUTPUTS)}, not {self.output!r}")
        if self.solver in ("CVXOPT", "LOWRANK") and self.output == "ellipsoid":
            raise ConfigError(
                f"reach.solver={self.solver} cannot solve reach.output=ellipsoid (a log-det objective): use CLARABEL"
            )
        if self.bounds not in ("interval", "lp"):
            raise ConfigError(f"reach.bounds must be interval or lp, not {self.bounds!r}")
        if self.coupling not in ("all", "layer", "none"):
            raise ConfigError(f"reach.coupling must be all, layer or none, not {self.coupling!r}")
        if self.scaling not in SCALINGS:
            raise ConfigError(f"reach.scaling must be one of {', '.join(SCALINGS)}, not {self.scaling!r}")
        options, retries = self.chosen_options(), self.chosen_retries()
        if (
            self.solver == "LOWRANK"
        ):  # options are LMI.solve's keyword arguments: a wrong one would be a TypeError mid-run
            for where, opts in [("solver_options", options)] + [("solver_retries", r) for r in retries]:
                unknown = sorted(set(opts) - set(LOWRANK_OPTIONS))
                if unknown:
                    raise ConfigError(
                        f"reach.{where}: LOWRANK takes {', '.join(LOWRANK_OPTIONS)}, not {', '.join(unknown)}"
                    )
        if self.solver == "CVXOPT":  # a bad KKT solver name would only surface as a failed solve, then a retry
            for where, opts in [("solver_options", options)] + [("solver_retries", r) for r in retries]:
                if opts.get("kktsolver", "chol") not in CVXOPT_KKT_SOLVERS:
                    raise ConfigError(
                        f"reach.{where}: CVXOPT's kktsolver must be one of {', '.join(CVXOPT_KKT_SOLVERS)}, "
                        f"not {opts['kktsolver']!r}"
                    )
        if isinstance(self.directions, str) and self.directions not in ("box", "octagon"):
            raise ConfigError(
                f"reach.directions must be box, octagon or a list of facet normals, not {self.directions!r}"
            )
        if self.with_box not in BOX_FACETS:
            raise ConfigError(f"reach.with_box must be one of {', '.join(BOX_FACETS)}, not {self.with_box!r}")
        if self.with_box == "zonotope" and not self.zonotope_bounds:
            raise ConfigError("reach.with_box=zonotope needs reach.zonotope_bounds=true (the zonotope it reads)")
        if self.max_generators < 1:
            raise ConfigError(f"reach.max_generators must be a positive integer, not {self.max_generators!r}")
        if not self.max_condition >= 1.0:
            raise ConfigError(f"reach.max_condition must be a number >= 1, not {self.max_condition!r}")
        if self.input_pairs not in INPUT_PAIRS:
            raise ConfigError(f"reach.input_pairs must be one of {', '.join(INPUT_PAIRS)}, not {self.input_pairs!r}")
        if self.workers != "auto" and not (_integer(self.workers) and self.workers >= 1):
            raise ConfigError(f"reach.workers must be a positive integer or auto, not {self.workers!r}")

    def chosen_options(self) -> dict[str, Any]:
        """The chosen solver's options: solver_options keyed by solver, or the flat mapping itself."""
        options = dict(self.solver_options or {})
        if options and set(options) <= set(SOLVERS):
            options = dict(options.get(self.solver) or {})
        return options

    def chosen_retries(self) -> list[dict[str, Any]]:
        """The chosen solver's retries: solver_retries keyed by solver, or the list itself."""
        retries = self.solver_retries or []
        if isinstance(retries, dict):
            retries = retries.get(self.solver) or []
        return [dict(r) for r in retries]


register("interval", IntervalSettings, "nnltl_plugins.reach.interval.IntervalReach")
register("lp", LPSettings, "nnltl_plugins.reach.lp.LPReach")
register("sdp", SDPSettings, "nnltl_plugins.reach.sdp.SDPReach")
