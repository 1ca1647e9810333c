"""PNG figures of the reproduction, drawn with matplotlib's Agg canvas (no display, no pyplot state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from alphanav.estimator.state import Mode

from .bias_estimation import MonteCarloResult, nees_band
from .fig14 import Fig14Result, curve_names
from .table1 import TOLERANCE, Table1Result

_COLORS = {"TINS": "black", "GFINS": "tab:purple"}
_AINS_COLORS = ("tab:red", "tab:orange", "tab:green")


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def fig14_png(result: Fig14Result, path: Path) -> Path:
    """Fig. 14: eq. 16 (dashed) with the TINS, GFINS and AINS runs of the estimator (solid) over it; log-log on the
    left, linear time on the right."""
    fig = Figure(figsize=(12.0, 5.5), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    colors = dict(_COLORS)
    colors.update(zip([n for n in curve_names() if n.startswith("AINS")], _AINS_COLORS, strict=True))
    t = result.t
    for ax, xscale in zip(axes, ("log", "linear"), strict=True):
        for name in curve_names():
            ax.plot(t, result.analytic[name], "--", color=colors[name], lw=1.6, label=f"{name}, eq. 16")
            if name in result.simulated:
                ax.plot(t, np.abs(result.simulated[name].north_m), "-", color=colors[name], lw=0.9, alpha=0.8,
                        label=f"{name}, estimator run")  # fmt: skip
        ax.set_xscale(xscale)
        ax.set_yscale("log")
        for x in (1.0, 2.0):
            ax.axvline(x, color="grey", lw=0.6, ls=":")
        ax.set_xlabel("time, s")
        ax.grid(True, which="both", lw=0.3)
    axes[0].set_ylabel("north position error, m")
    axes[0].legend(fontsize=7, ncol=2, loc="upper left")
    fig.suptitle(
        "Fig. 14 reproduced: accelerometer bias 5 mg, gyro bias 10 deg/h, "
        "angular-accelerometer biases 50, 5 and 0.5 mrad/s²\n"
        "dashed: eq. 16; solid: TINS, GFINS (paper's 12 accelerometers, 5 mg on the centre x) and AINS runs"
    )
    return _save(fig, path)


def table1_png(result: Table1Result, path: Path) -> Path:
    """Relative difference between each run and its Table 1 term: the 60 s window and the long runs."""
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    axes = fig.subplots(2, 2, sharey="row")
    for col, mode in enumerate((Mode.TINS, Mode.AINS)):
        top, bottom = axes[0][col], axes[1][col]
        for (key, m), cell in result.cells.items():
            if m is not mode or cell.is_zero:
                continue
            w = cell.window
            top.semilogy(cell.trace.time_s[w], np.maximum(cell.rel_diff, 1e-12), lw=0.9, label=key)
            if cell.long is not None:
                bottom.semilogy(cell.long.time_s, np.maximum(cell.long.rel_diff, 1e-12), lw=0.9, label=key)
        for ax in (top, bottom):
            ax.axhline(TOLERANCE, color="red", lw=0.8, ls="--")
            ax.grid(True, which="both", lw=0.3)
        top.set_title(f"{mode.value}: |run| vs Table 1 term, {result.rate_hz:g} Hz")
        bottom.set_title(f"{mode.value}: long runs (Schuler loop), 2 % dashed")
        bottom.set_xlabel("time, s")
        top.legend(fontsize=6)
    axes[0][0].set_ylabel("relative difference")
    axes[1][0].set_ylabel("relative difference")
    return _save(fig, path)


def bias_png(result: MonteCarloResult, path: Path) -> Path:
    """Angular-accelerometer bias error (mean and spread over runs) against the filter's sigma, and the NEES."""
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    t = result.time_s
    mean = result.error.mean(axis=0) * 1e3
    spread = result.error.std(axis=0, ddof=1) * 1e3
    sigma = np.sqrt(np.mean(np.diagonal(result.cov, axis1=2, axis2=3), axis=0)) * 1e3
    for i, ax in enumerate([axes[0][0], axes[0][1], axes[1][0]]):
        for r in range(min(result.runs, 10)):
            ax.plot(t, result.error[r, :, i] * 1e3, color="grey", lw=0.3, alpha=0.5)
        ax.fill_between(t, mean[:, i] - spread[:, i], mean[:, i] + spread[:, i], color="tab:blue", alpha=0.25,
                        label="mean +- spread over runs")  # fmt: skip
        ax.plot(t, mean[:, i], color="tab:blue", lw=1.2, label="mean error")
        ax.plot(t, sigma[:, i], "r--", lw=1.0, label="+- filter sigma")
        ax.plot(t, -sigma[:, i], "r--", lw=1.0)
        ax.set_title(f"b_alpha[{'xyz'[i]}] estimate - truth")
        ax.set_ylabel("mrad/s²")
        ax.set_xlabel("time, s")
        ax.grid(True, lw=0.3)
    axes[0][0].legend(fontsize=7)
    ax = axes[1][1]
    lo, hi = nees_band(result.runs)
    ax.plot(t, result.nees().mean(axis=0), lw=1.0, label=f"NEES averaged over {result.runs} runs")
    ax.axhspan(lo, hi, color="tab:green", alpha=0.2, label="95 % band")
    ax.axhline(3.0, color="k", lw=0.6, ls=":")
    ax.set_title("NEES of b_alpha (3 dof)")
    ax.set_xlabel("time, s")
    ax.legend(fontsize=7)
    ax.grid(True, lw=0.3)
    return _save(fig, path)
