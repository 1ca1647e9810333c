"""``alphanav paper``: reproduce the paper's results from the running estimator.

Examples::

    alphanav paper                            # everything (a few minutes): the summary, no files
    alphanav paper --quick --json             # reduced windows and runs (about 15 s), one JSON object on stdout
    alphanav paper --out tools/paper/figures  # also the PNG figures and results.json there (needs [paper])

Exit status 0 when every reproduction check passes (``checks`` in the output: Table 1 within 2 %, the runs of
Fig. 14 on eq. 16 where the attitude error stays small, rank 6 and the observable subspace, NEES within its band,
the bias converging, AAINS better than AINS), 1 otherwise. The paper's three statements about Fig. 14 are
reported as true or false; a false one is a finding, not a failure of the reproduction.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# The runs and the figures (matplotlib, the [paper] extra) are imported where they are used: --help answers at
# once, and without --out the command needs no matplotlib.

#: Fig. 14 runs whose attitude error stays below this (rad) must follow eq. 16 within 2 %.
SMALL_ANGLE_RAD = 0.1


@dataclass(frozen=True, slots=True)
class Settings:
    """How much to run."""

    table1_duration_s: float = 60.0
    table1_rate_hz: float = 1000.0
    table1_long_duration_s: float | None = 1200.0
    table1_linearity: bool = True
    table1_nonlinear_example: bool = True
    fig14_span_s: float = 10.0
    mc_runs: int = 50
    mc_duration_s: float = 10.0
    mc_seed: int = 1

    @classmethod
    def quick(cls, runs: int | None = None, seed: int = 1) -> Settings:
        return cls(
            table1_duration_s=10.0,
            # at rest and without noise a 250 Hz run follows the terms as a 1 kHz one does (worst relative difference
            # 5.3e-5 against 2.6e-5) at a quarter of the cost; the zero-term cells' ratio to the other architecture
            # grows with the step (2.0e-3 at 1 kHz, 8.0e-3 at 250 Hz), inside the 2 % still
            table1_rate_hz=250.0,
            table1_long_duration_s=None,
            table1_linearity=False,
            table1_nonlinear_example=False,
            mc_runs=runs or 10,
            mc_duration_s=3.0,
            mc_seed=seed,
        )


def configure(parser: argparse.ArgumentParser) -> None:
    """Declare the arguments of ``alphanav paper``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("\n\n", 1)[1] if __doc__ else None
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="write the PNG figures and results.json into DIR (default: no files; needs matplotlib, "
                             "the [paper] extra)")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the results as one JSON object (no text)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="reduced: Table 1 over 1-10 s at 250 Hz, no long runs, 10 Monte Carlo runs of 3 s",
    )
    parser.add_argument("--runs", type=int, metavar="N", help="Monte Carlo runs (default 50, 10 with --quick)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the Monte Carlo (default 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress messages on stderr")


def reproduce(settings: Settings, out: Path | None, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run everything; write the figures into ``out`` (None: no files). Returns the results as plain data."""
    from .bias_estimation import monte_carlo
    from .fig14 import reproduce_fig14
    from .observability import check_observability, gyro_bias_observability
    from .table1 import check_table1

    t_start = time.perf_counter()
    timings: dict[str, float] = {}

    t = time.perf_counter()
    table = check_table1(
        duration_s=settings.table1_duration_s,
        rate_hz=settings.table1_rate_hz,
        long_duration_s=settings.table1_long_duration_s,
        linearity=settings.table1_linearity,
        nonlinear_example=settings.table1_nonlinear_example,
        log=log,
    )
    timings["table1"] = time.perf_counter() - t

    t = time.perf_counter()
    fig = reproduce_fig14(span_s=settings.fig14_span_s, log=log)
    timings["fig14"] = time.perf_counter() - t

    t = time.perf_counter()
    obs = check_observability()
    obs21 = gyro_bias_observability()
    timings["observability"] = time.perf_counter() - t

    t = time.perf_counter()
    mc = monte_carlo(runs=settings.mc_runs, duration_s=settings.mc_duration_s, seed=settings.mc_seed, log=log)
    timings["bias_estimation"] = time.perf_counter() - t

    fig_d, mc_d = fig.to_dict(), mc.summary()
    files: dict[str, str] = {}
    if out is not None:
        from . import figures

        files = {
            "fig14": str(figures.fig14_png(fig, out / "fig14.png")),
            "table1": str(figures.table1_png(table, out / "table1.png")),
            "bias_estimation": str(figures.bias_png(mc, out / "bias_estimation.png")),
        }
    small_angle_runs = {
        n: d["worst_rel_diff"]
        for n, d in fig_d["simulated_vs_eq16"].items()
        if d["attitude_error_at_end_rad"] < SMALL_ANGLE_RAD
    }
    checks = {
        "table1_every_row_within_2pct": table.all_ok,
        "fig14_small_angle_runs_within_2pct_of_eq16": all(v <= 0.02 for v in small_angle_runs.values()),
        "observability_rank_is_6": obs["rank"] == 6,
        # with the rank: a larger observable subspace would contain the span at zero angles
        "observable_subspace_is_domega_balpha": obs["rank"] == 6 and obs["max_principal_angle_rad"] < 1e-9,
        # the 21-state model (b_g): the gyro alone sees only domega_b + b_g; GPS over a manoeuvre sees every state
        "gyro_bias_21_unobservable_from_gyro_alone": obs21["gyro_at_rest"]["rank"] == 6
        and min(obs21["gyro_at_rest"]["principal_angles_to_b_g_rad"]) > 0.7,
        "gyro_bias_21_observable_with_gps_in_motion": obs21["gyro_gps_manoeuvre"]["rank"] == 21,
        "nees_at_end_inside_95pct_band": mc_d["nees_at_end_inside_band"],
        "bias_sigma_at_end_below_half_the_prior": max(mc_d["sigma_at_end_over_prior"]) < 0.5,
        "aains_position_error_below_ains": mc_d["ains_over_aains_rms"] > 1.0,
    }
    timings["total"] = time.perf_counter() - t_start
    return {
        "paper": "Nusbaum, Rusnak and Klein, Angular accelerometer-based INS, NAVIGATION 66 (2019) 681-693",
        "settings": {k: getattr(settings, k) for k in settings.__dataclass_fields__},
        "table1": table.to_dict(),
        "fig14": fig_d,
        "observability": obs,
        "observability_gyro_bias": obs21,
        "bias_estimation": mc_d,
        "checks": checks,
        "all_checks_pass": all(checks.values()),
        "figures": files,
        "elapsed_s": timings,
    }


def run(args: argparse.Namespace) -> int:
    """Run ``alphanav paper``; 0 when every check passes."""
    if args.runs is not None and args.runs < 2:
        print("alphanav paper: --runs must be at least 2 (the spread over runs needs two)", file=sys.stderr)
        return 2
    settings = (
        Settings.quick(args.runs, args.seed) if args.quick else Settings(mc_runs=args.runs or 50, mc_seed=args.seed)
    )

    def log(message: str) -> None:
        if not args.quiet:
            print(f"paper: {message}", file=sys.stderr, flush=True)

    if args.out is not None and importlib.util.find_spec("matplotlib") is None:
        # before minutes of runs, not after them: the figures need the [paper] extra
        raise ModuleNotFoundError("matplotlib draws the figures of --out", name="matplotlib")
    from .report import text_summary

    result = reproduce(settings, args.out, log)
    text = json.dumps(result, allow_nan=False, indent=1)
    if args.out is not None:  # files only there: --json prints, and writes nothing
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "results.json").write_text(text + "\n")
    print(text if args.json else text_summary(result))
    return 0 if result["all_checks_pass"] else 1
