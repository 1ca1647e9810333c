"""``alphanav bench [--json] [--quick]``: every benchmark and reliability check in one run, against DESIGN.md's targets.

The parts run one after the other in this order, so that none disturbs another (the end-to-end latency is the
most sensitive to load; the Monte Carlo runs use both cores and come after it):

1. CAN decode + validation, frames/s, against plain cantools on the same frames (:mod:`.can_decode`); DroneCAN
   decode, frames/s, against the ``dronecan`` library's own receive path on the same frames (:mod:`.dronecan_decode`);
2. MAVLink parse + conversion, messages/s, against plain pymavlink (:mod:`.mavlink_parse`);
3. estimator cost per epoch (mean, median, p99) for TINS, AINS and AAINS and per GPS update, at the default
   covariance schedule (every second epoch) and at every epoch, for the compiled kernel and the numpy reference in
   the same run, and the start-up to the first state on both (:mod:`.estimator_cost`);
4. end to end: the daemon (``alphanav run`` on the HIL example, its own process) fed a 1 kHz MAVLink stream over
   UDP, frame receipt to the state in a Zenoh subscriber in this process: p50, p99, lost states; the daemon's CPU
   share of one core over the steady run; and the daemon's resident memory sampled every second over the same
   run (start, end, peak, slope after the warm-up) (:mod:`.daemon_latency`);
5. replay speed against real time on a 1 kHz log (:mod:`.replay_speed`);
6. Monte Carlo consistency (fraction of epochs with the ANEES in its 95 % band per block, innovation statistics)
   for TINS, AINS, AAINS and GFINS with GPS on ``car-figure8`` and ``drone-race`` (:mod:`.consistency`), and with
   biased gyros (30 deg/h turn-on) for TINS and the 21-state AAINS on ``car-figure8`` (docs/estimator-hardware.md);
   and AAINS-21 / AAINS-18 / TINS on constant gyro biases of 0, 10 and 1,000 deg/h through a 30 s GPS outage
   (:mod:`.gyro_bias`; issue 14's figure);
7. the fault scenarios' verdicts (:mod:`.faults`, :mod:`.link_faults`);
8. random CAN frames and MAVLink bytes through the drivers (:mod:`.fuzz`), and damaged logs replayed against the
   undamaged replay (:mod:`.damaged_logs`);
9. the ROS 2 output's conversion and serialization per Odometry message (:mod:`.ros2_cost`).

Throughputs are medians over the repeats of their benchmark; the estimator's percentiles are over all epochs of all
repeats. The report records the date, the machine (CPU model, cores, Python, numpy, scipy), the load average
before and after the run and at the start of each part, and compares every figure with its target
(:data:`TARGETS`, from DESIGN.md "Figures to reach"; figures without one are information). ``--json`` prints
one JSON object instead of the table, ``--markdown`` the table in Markdown, ``--out FILE`` also writes the JSON;
``--markdown-from FILE`` runs nothing and prints the Markdown table of such a JSON file (docs/benchmarks.md's table
is that of the committed docs/benchmarks.json). The full run takes 12 to 20 minutes on 2 cores, ``--quick``
(smaller sizes, fewer Monte Carlo runs, 10^5 fuzz inputs, a 20 s end-to-end run) about 1.5.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import gc
import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# numpy is imported where it is used, so that --help and --markdown-from answer at once.

#: DESIGN.md, "Figures to reach" (and "Memory flat over a long run", made a number here: see MEMORY_SLOPE).
TARGETS = {
    "can_decode_frames_per_s": 100_000,
    "aains_epoch_median_us": 15.0,
    "aains_epochs_per_s": 20_000,
    "gps_update_median_us": 50.0,
    "e2e_p50_ms": 0.5,
    "e2e_p99_ms": 2.0,
    "daemon_cpu_percent_1khz": 10.0,  # of one core, at 1 kHz IMU input
    "replay_x_real_time": 20.0,
    "replay_out_x_real_time": 50.0,  # DESIGN.md: replay of a 1 kHz log >= 50x real time with the states written out
    "batch_can_frames_per_s": 1_000_000,  # DESIGN.md: "a batch replay path near 1M frames/s"
    "consistency_fraction_in_band": 0.90,  # with >= 50 runs
    "ros2_odometry_us": 50.0,  # issue 12: conversion + CDR per Odometry message
}
#: "Memory flat": the resident memory's least-squares slope after the warm-up at most 1 MiB per hour (a daemon that
#: runs for a month then grows by less than a heap's noise on a small board), in KiB per minute.
MEMORY_SLOPE_KIB_PER_MIN = 1024.0 / 60.0
#: Fewer Monte Carlo runs give a noisier ANEES: the reduced bound of tests/integration/test_consistency.py.
CONSISTENCY_REDUCED_BOUND = 0.75
FULL_CONSISTENCY_RUNS = 50


@dataclass(frozen=True)
class Sizes:
    """How much each part does (the full bench, ``--quick``, or a smoke test's tiny sizes)."""

    can_frames: int = 60_000
    can_repeats: int = 5
    dronecan_frames: int = 20_000
    dronecan_repeats: int = 3
    mavlink_messages: int = 50_000
    mavlink_repeats: int = 7
    estimator_duration_s: float = 20.0
    estimator_repeats: int = 3
    e2e_duration_s: float = 300.0
    e2e_skip_s: float = 3.0  # latency: leave out the first seconds (start-up)
    memory_warmup_s: float = 90.0  # memory: the slope is fitted after this (the daemon's RSS climbs for ~80 s)
    memory_period_s: float = 1.0
    replay_log_s: float = 30.0
    replay_repeats: int = 3
    consistency_runs: int = FULL_CONSISTENCY_RUNS
    consistency_duration_s: float = 20.0
    consistency_cases: tuple[tuple[str, str], ...] = tuple(
        (m, s) for s in ("car-figure8", "drone-race") for m in ("TINS", "AINS", "AAINS", "GFINS")
    )
    #: The same with biased gyros (``consistency(..., biased_gyros=True)``: AAINS on its 21-state model).
    consistency_biased_cases: tuple[tuple[str, str], ...] = (("TINS", "car-figure8"), ("AAINS", "car-figure8"))
    consistency_processes: int = 2
    #: AAINS-21 / AAINS-18 / TINS on biased-gyro data through a GPS outage (:mod:`.gyro_bias`): the outage (s, from
    #: ``gyro_bias_outage_start_s``), the constant gyro biases (deg/h) and the IMU rate (Hz).
    gyro_bias_outage_s: float = 30.0
    gyro_bias_outage_start_s: float = 30.0
    gyro_bias_biases_dph: tuple[float, ...] = (0.0, 10.0, 1000.0)
    gyro_bias_rate_hz: float = 250.0
    fault_scenarios: tuple[str, ...] = ()  # () = all
    fuzz_can_frames: int = 1_000_000
    fuzz_mavlink_bytes: int = 1_000_000
    ros2_states: int = 20_000
    damaged_log_s: float = 20.0  # the simulated run whose logs are damaged (tools/bench/damaged_logs.py)


FULL = Sizes()
QUICK = Sizes(
    can_frames=20_000,
    can_repeats=3,
    dronecan_frames=5_000,
    dronecan_repeats=1,
    mavlink_messages=10_000,
    mavlink_repeats=3,
    estimator_duration_s=5.0,
    estimator_repeats=1,
    e2e_duration_s=20.0,
    memory_warmup_s=5.0,
    replay_log_s=5.0,
    replay_repeats=1,
    consistency_runs=6,
    consistency_duration_s=6.0,
    consistency_biased_cases=(("AAINS", "car-figure8"),),
    gyro_bias_outage_s=10.0,
    gyro_bias_outage_start_s=10.0,
    gyro_bias_biases_dph=(1000.0,),
    gyro_bias_rate_hz=100.0,
    fuzz_can_frames=100_000,
    fuzz_mavlink_bytes=100_000,
    ros2_states=5_000,
    damaged_log_s=5.0,
)


@dataclass(frozen=True)
class Figure:
    """One line of the table: a figure, its unit, its target (as text) and whether it reached it (None: no target)."""

    section: str
    label: str
    value: float
    unit: str
    target: str = ""
    passed: bool | None = None

    @property
    def verdict(self) -> str:
        return "" if self.passed is None else ("pass" if self.passed else "miss")

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "verdict": self.verdict}


def _at_least(section: str, label: str, value: float, unit: str, bound: float, fmt: str = ",.0f") -> Figure:
    return Figure(section, label, value, unit, f">= {bound:{fmt}}", value >= bound)


def _at_most(section: str, label: str, value: float, unit: str, bound: float, fmt: str = "g") -> Figure:
    return Figure(section, label, value, unit, f"<= {bound:{fmt}}", value <= bound)


def _zero(section: str, label: str, value: float, unit: str = "") -> Figure:
    return Figure(section, label, value, unit, "= 0", value == 0)


def _yes(section: str, label: str, ok: bool) -> Figure:
    return Figure(section, label, 1.0 if ok else 0.0, "1 = yes", "= 1", ok)


# ---------------------------------------------------------------------------------------------------- the parts

Part = Callable[[Sizes], tuple[Any, list[Figure]]]


def part_can(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .can_decode import bench_can_decode

    r = bench_can_decode(n_frames=sizes.can_frames, repeats=sizes.can_repeats)
    s = "CAN decode"
    return r, [
        _at_least(s, "decode + validation (driver)", r["decoder_frames_per_s"], "frames/s",
                  TARGETS["can_decode_frames_per_s"]),
        Figure(s, "plain cantools decode_message", r["cantools_frames_per_s"], "frames/s"),
        Figure(s, "ratio driver / cantools", r["ratio"], "x"),
        _zero(s, "rejections of valid frames", sum(r["rejections"].values())),
    ]  # fmt: skip


def part_dronecan(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .dronecan_decode import bench_dronecan_decode

    r = bench_dronecan_decode(n_frames=sizes.dronecan_frames, repeats=sizes.dronecan_repeats)
    s = "DroneCAN decode"
    return r, [
        Figure(s, "reassembly + decode + checks (driver)", r["decoder_frames_per_s"], "frames/s"),
        Figure(s, "dronecan library receive + decode", r["library_frames_per_s"], "frames/s"),
        Figure(s, "ratio driver / library", r["ratio"], "x"),
        _zero(s, "rejections of valid frames", sum(r["rejections"].values())),
    ]


def part_mavlink(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .mavlink_parse import bench_mavlink_parse

    r = bench_mavlink_parse(n_messages=sizes.mavlink_messages, repeats=sizes.mavlink_repeats)
    rates, s = r["messages_per_s"], "MAVLink parse"
    return r, [
        Figure(s, "parse + conversion (driver, per datagram)", rates["driver_datagram"], "msg/s"),
        Figure(s, "plain pymavlink parse_char (per datagram)", rates["pymavlink_parse_char"], "msg/s"),
        Figure(s, "ratio driver / pymavlink (datagrams)", r["ratio"], "x"),
        Figure(s, "parse + conversion (driver, 4 KiB reads)", rates["driver_stream"], "msg/s"),
        Figure(s, "ratio driver / pymavlink parse_buffer (reads)", r["ratio_stream"], "x"),
        Figure(s, "GPS-only decoder, IMU messages ignored (per datagram)", rates["driver_datagram_gps_only"], "msg/s"),
        Figure(s, "the same with every CRC checked (before issue 18)", rates["driver_datagram_gps_only_checked"],
               "msg/s"),
        Figure(s, "ratio: ignored ids without their CRC / with", r["ignored_skip_crc_speedup"], "x"),
    ]  # fmt: skip


def part_estimator(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .estimator_cost import bench_estimator

    r = bench_estimator(duration_s=sizes.estimator_duration_s, repeats=sizes.estimator_repeats, decimations=(2, 1))
    s, figures = "Estimator", []
    # the targets apply to the path the estimator runs by default (the kernel when it loads); the numpy
    # reference's figures of the same run stand beside them as the baseline
    main = r["backends"][0]
    figures.append(Figure(s, f"epoch path: {r['kernel']}", 1.0 if main == "c" else 0.0, "1 = compiled kernel"))
    for mode in ("TINS", "AINS", "AAINS"):
        for n, schedule in ((2, "default: covariance every 2nd epoch"), (1, "covariance every epoch")):
            for backend in r["backends"]:
                c = r[f"{backend}/{mode}/decimation={n}"]
                name = f"{mode} epoch, {backend} ({schedule})"
                if backend == main and n == 2:
                    figures.append(_at_most(s, f"{name}, median", c["epoch_median_us"], "us",
                                            TARGETS["aains_epoch_median_us"]))  # fmt: skip
                    if mode == "AAINS":
                        figures.append(_at_least(s, f"{name}, epochs/s (from the mean)", c["epochs_per_s"], "1/s",
                                                 TARGETS["aains_epochs_per_s"]))  # fmt: skip
                else:
                    figures.append(Figure(s, f"{name}, median", c["epoch_median_us"], "us"))
                figures.append(Figure(s, f"{name}, mean", c["epoch_mean_us"], "us"))
                if "epoch_cpu_median_us" in c:
                    figures.append(Figure(s, f"{name}, CPU time median", c["epoch_cpu_median_us"], "us"))
                figures.append(Figure(s, f"{name}, p99", c["epoch_p99_us"], "us"))
                if n == 2:
                    label = f"{mode} GPS update, {backend}, median"
                    if backend == main:
                        figures.append(_at_most(s, label, c["gps_update_median_us"], "us",
                                                TARGETS["gps_update_median_us"]))  # fmt: skip
                    else:
                        figures.append(Figure(s, label, c["gps_update_median_us"], "us"))
                    figures.append(Figure(s, f"{mode} GPS update, {backend}, p99", c["gps_update_p99_us"], "us"))
    for n, schedule in ((2, "default: covariance every 2nd epoch"), (1, "covariance every epoch")):
        # GFINS runs on the numpy path only (no array input in the kernel): figures without a target
        c = r[f"numpy/GFINS/decimation={n}"]
        name = f"GFINS epoch (paper-12 array), numpy ({schedule})"
        figures.append(Figure(s, f"{name}, median", c["epoch_median_us"], "us"))
        figures.append(Figure(s, f"{name}, mean", c["epoch_mean_us"], "us"))
        figures.append(Figure(s, f"{name}, p99", c["epoch_p99_us"], "us"))
        if n == 2:
            figures.append(Figure(s, "GFINS GPS update, numpy, median", c["gps_update_median_us"], "us"))
    for backend in r["backends"]:  # the recovery's share: AAINS without its yaw filters (no target: information)
        c = r.get(f"{backend}/AAINS/decimation=2/no_recovery")
        if c is not None:
            name = f"AAINS without the recovery's yaw filters, {backend}"
            figures.append(Figure(s, f"{name}: epoch median", c["epoch_median_us"], "us"))
            figures.append(Figure(s, f"{name}: epoch CPU time median", c["epoch_cpu_median_us"], "us"))
            figures.append(Figure(s, f"{name}: epoch mean", c["epoch_mean_us"], "us"))
            figures.append(Figure(s, f"{name}: GPS update median", c["gps_update_median_us"], "us"))
    for backend, t in r["startup"].items():
        figures.append(Figure(s, f"start-up to first state, {backend}, cold", t["cold_s"], "s"))
        figures.append(Figure(s, f"start-up to first state, {backend}, warm", t["warm_s"], "s"))
    return r, figures


def memory_summary(samples: Sequence[tuple[float, int]], peak_kib: int, warmup_s: float) -> dict[str, float]:
    """Start (first sample after the warm-up), end, peak and least-squares slope after the warm-up of RSS samples
    ``(s, KiB)``; NaN where there are too few samples."""
    after = [(t, kib) for t, kib in samples if t >= warmup_s]
    import numpy as np

    ts = np.array([t for t, _ in after], dtype=float)
    kib = np.array([k for _, k in after], dtype=float)
    slope = float(np.polyfit(ts, kib, 1)[0]) * 60.0 if len(after) >= 3 and np.ptp(ts) > 0 else math.nan
    return {
        "rss_after_warmup_kib": float(kib[0]) if len(kib) else math.nan,
        "rss_end_kib": float(kib[-1]) if len(kib) else math.nan,
        "rss_peak_kib": float(peak_kib),
        "growth_after_warmup_kib": float(kib[-1] - kib[0]) if len(kib) else math.nan,
        "slope_kib_per_min": slope,
        "window_s": float(np.ptp(ts)) if len(ts) else 0.0,
        "samples": len(samples),
    }


def part_e2e(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .daemon_latency import measure

    with tempfile.TemporaryDirectory() as tmp:
        r = measure("hil", sizes.e2e_duration_s, sizes.e2e_skip_s, Path(tmp), rss_period_s=sizes.memory_period_s)
    rss = r.pop("rss")
    mem = memory_summary(rss["samples"], rss["peak_kib"], sizes.memory_warmup_s)
    r["memory"] = {**mem, "rss_samples": rss["samples"]}
    lat = r["frame_to_subscriber"]
    lost = max(int(r["lost"]), int(r["daemon_states"]) - int(r["received"]))
    cpu_share = r.get("daemon_cpu", {}).get("share_of_one_core")
    s, m = "End to end (1 kHz)", "Memory (daemon)"
    return r, [
        _at_most(s, "frame received -> state in a subscriber, p50", _num(lat["p50_ms"]), "ms", TARGETS["e2e_p50_ms"]),
        _at_most(s, "frame received -> state in a subscriber, p99", _num(lat["p99_ms"]), "ms", TARGETS["e2e_p99_ms"]),
        Figure(s, "frame received -> state in a subscriber, max", _num(lat["max_ms"]), "ms"),
        Figure(s, "states received", r["received"], ""),
        _zero(s, "states lost", lost),
        _zero(s, "samples dropped by the daemon's queues", r["daemon_queue_dropped"]),
        _zero(s, "datagrams dropped by the kernel (the socket's buffer full)", r["daemon_kernel_dropped"]),
        _at_most(s, "daemon CPU (user + system, all threads), share of one core", _num(cpu_share) * 100.0, "%",
                 TARGETS["daemon_cpu_percent_1khz"]),
        Figure(m, "resident after the warm-up", mem["rss_after_warmup_kib"] / 1024.0, "MiB"),
        Figure(m, "resident at the end", mem["rss_end_kib"] / 1024.0, "MiB"),
        Figure(m, "peak resident (VmHWM)", mem["rss_peak_kib"] / 1024.0, "MiB"),
        Figure(m, f"growth over {mem['window_s']:.0f} s after the warm-up", mem["growth_after_warmup_kib"], "KiB"),
        _at_most(m, "slope after the warm-up (flat: <= 1 MiB/h)", mem["slope_kib_per_min"], "KiB/min",
                 MEMORY_SLOPE_KIB_PER_MIN, ".1f"),
    ]  # fmt: skip


def _num(value: float | None) -> float:
    return math.nan if value is None else float(value)


def part_replay(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .replay_speed import batch_vs_per_frame, bench, simulated_logs

    with tempfile.TemporaryDirectory() as tmp:
        can, mav = simulated_logs(sizes.replay_log_s, Path(tmp))
        r = bench(can, mav, repeats=sizes.replay_repeats)
        r.update(batch_vs_per_frame(can, mav, repeats=sizes.replay_repeats))
    s = "Replay (1 kHz log)"
    w, d = r["with_out"], r["can_read_decode"]
    return r, [
        Figure(s, "with --out, per-frame path", w["per_frame_x_real_time"], "x"),
        _at_least(s, "with --out, --batch" + ("" if w["states_identical"] else " (STATES DIFFER)"),
                  w["batch_x_real_time"] if w["states_identical"] else 0.0, "x",
                  TARGETS["replay_out_x_real_time"], "g"),
        Figure(s, "with --out, --batch against the per-frame path", w["batch_over_per_frame"], "x"),
        Figure(s, "CAN log read and decoded, per-frame path", d["per_frame_frames_per_s"], "frames/s"),
        _at_least(s, "CAN log read and decoded, --batch", d["batch_frames_per_s"], "frames/s",
                  TARGETS["batch_can_frames_per_s"], ",.0f"),
        Figure(s, "the same frames as BLF, per-frame path", d["blf_per_frame_frames_per_s"], "frames/s"),
        Figure(s, "the same frames as BLF, --batch", d["blf_batch_frames_per_s"], "frames/s"),
        _at_least(s, f"speed against real time ({r['log_s']:.0f} s of log)", r["speed_x_real_time"], "x",
                  TARGETS["replay_x_real_time"], "g"),
        Figure(s, "of it: reading and decoding the logs", r["split_s"]["read_and_decode"], "s"),
        Figure(s, "of it: the estimator", r["split_s"]["estimator"], "s"),
    ]  # fmt: skip


def part_consistency(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from alphanav.estimator.state import Mode

    from .consistency import consistency

    full = sizes.consistency_runs >= FULL_CONSISTENCY_RUNS
    bound = TARGETS["consistency_fraction_in_band"] if full else CONSISTENCY_REDUCED_BOUND
    reports, figures = [], []
    cases = [(m, sc, False) for m, sc in sizes.consistency_cases]
    cases += [(m, sc, True) for m, sc in sizes.consistency_biased_cases]
    for mode, scenario, biased in cases:
        r = consistency(Mode(mode), scenario, runs=sizes.consistency_runs, duration_s=sizes.consistency_duration_s,
                        processes=sizes.consistency_processes, biased_gyros=biased)  # fmt: skip
        reports.append(r)
        s = f"Consistency {mode}{'-21, biased gyros,' if biased and mode == 'AAINS' else ''} {scenario}"
        if biased and mode != "AAINS":
            s += " (biased gyros)"
        for block in ("position", "velocity", "attitude"):
            figures.append(_at_least(s, f"ANEES {block} in the 95 % band ({r['runs']} runs)",
                                     r[block]["fraction_in_band"], "of epochs", bound, ".2f"))  # fmt: skip
        figures += _innovation_figures(s, r["innovations"])
    return reports, figures


def part_gyro_bias(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .gyro_bias import outage_rows

    rows = outage_rows(
        sizes.gyro_bias_biases_dph,
        sizes.gyro_bias_outage_s,
        outage_start_s=sizes.gyro_bias_outage_start_s,
        rate_hz=sizes.gyro_bias_rate_hz,
    )
    figures = []
    by = {(r["bias_dph"], r["model"]): r for r in rows}
    for r in rows:
        s = f"Gyro bias {r['bias_dph']:,.0f} deg/h, {r['model']}"
        figures.append(Figure(s, "aided attitude RMS", r["attitude_rms_deg"], "deg"))
        figures.append(
            Figure(s, f"horizontal drift after a {r['outage_s']:g} s GPS outage", r["outage_horizontal_m"], "m")
        )
        figures.append(Figure(s, "outage drift over its 1-sigma", r["outage_error_over_sigma"], ""))
        if r["model"] == "AAINS-21":
            tins = by[(r["bias_dph"], "TINS")]
            # issue 14: with the gyro bias in its state, AAINS no worse than TINS on the same data
            ratio = r["outage_horizontal_m"] / tins["outage_horizontal_m"]
            figures.append(_at_most(s, "outage drift over TINS's", ratio, "", 1.1))
            figures.append(_at_most(s, "outage drift over its 3-sigma", r["outage_error_over_sigma"] / 3.0, "", 1.0))
    return rows, figures


def _innovation_figures(section: str, innovations: dict[str, Any]) -> list[Figure]:
    """The worst normalized-innovation mean (in sampling sigmas) and variance over kinds and axes, each against
    the bounds of the reduced test: |mean| < 4 sigma_mean, |variance - 1| < 4 sigma_var + 0.05."""
    if not innovations:
        return []
    mean_sigmas = max(abs(m) / s["mean_sampling_sigma"] for s in innovations.values() for m in s["mean"])
    var_kind, var_worst, var_ok = "", 1.0, True
    for kind, st in innovations.items():
        limit = 4.0 * st["variance_sampling_sigma"] + 0.05
        for v in st["variance"]:
            var_ok &= abs(v - 1.0) < limit
            if abs(v - 1.0) >= abs(var_worst - 1.0):
                var_kind, var_worst = kind, v
    kinds = ", ".join(f"{k} {s['count']}" for k, s in innovations.items())
    return [
        Figure(section, f"innovations ({kinds}): worst |mean|", mean_sigmas, "sampling sigma", "< 4",
               mean_sigmas < 4.0),
        Figure(section, f"innovations: worst variance ({var_kind})", var_worst, "", "1 +- (4 sigma + 0.05)", var_ok),
    ]  # fmt: skip


def part_faults(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from . import faults, link_faults

    scenarios = {**faults.SCENARIOS, **link_faults.SCENARIOS}
    names = sizes.fault_scenarios or tuple(scenarios)
    outcomes = [scenarios[name]().to_dict() for name in names]
    figures = [
        Figure("Faults", o["name"], sum(c["passed"] for c in o["checks"]), f"of {len(o['checks'])} checks",
               "all checks", o["passed"])
        for o in outcomes
    ]  # fmt: skip
    return outcomes, figures


def part_fuzz(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .damaged_logs import damaged_log_replays
    from .fuzz import fuzz_can, fuzz_mavlink

    can = fuzz_can(n_frames=sizes.fuzz_can_frames)
    mav = fuzz_mavlink(n_bytes=sizes.fuzz_mavlink_bytes)
    damaged = damaged_log_replays(duration_s=sizes.damaged_log_s)
    s, t = f"Fuzz CAN ({can['frames']:,} frames)", f"Fuzz MAVLink ({mav['bytes']:,} bytes)"
    return {"can": can, "mavlink": mav, "damaged_logs": damaged}, [
        *_damaged_figures(damaged),
        _zero(s, "exceptions + internal errors", can["exceptions"] + can["internal_errors"]),
        _yes(s, "every frame in a sample or a counted rejection", can["accounted"] and can["discarding_counted"]),
        Figure(s, "rejections counted", can["rejected_total"], ""),
        *_fuzzed_estimator(s, can),
        _zero(t, "exceptions + internal errors", mav["exceptions"] + mav["internal_errors"]),
        Figure(t, "bytes discarded by the framer (counted)", mav["bytes_discarded"], ""),
        Figure(t, "rejections counted", mav["rejected_total"], ""),
        *_fuzzed_estimator(t, mav),
    ]


def _damaged_figures(r: dict[str, Any]) -> list[Figure]:
    """Per damaged log: the states recovered against the undamaged replay's, and the target where there is one."""
    section = f"Fuzz damaged logs ({r['duration_s']:g} s run)"
    out = []
    for c in r["cases"]:
        label = f"{c['case']}: states recovered ({c['states']} of {c['undamaged_states']}, exit {c['exit_code']})"
        share = 100.0 * c["recovered_share"]
        if c["case"] == "a frame line replaced by garbage":
            out.append(Figure(section, f"{c['case']}: states lost", c["lost_states"], "", "<= 1", c["passed"]))
        elif c["passed"] is not None:
            out.append(_yes(section, f"{c['case']}: the undamaged replay's states, byte for byte", c["passed"]))
        else:
            out.append(Figure(section, label, share, "%"))
    return out


def _fuzzed_estimator(section: str, r: dict[str, Any]) -> list[Figure]:
    """The estimator behind a fuzzer: its states finite, and the non-finite ones flagged as numerical faults."""
    flagged = r["estimator_nonfinite_flagged"]
    return [
        _yes(section, "estimator states finite", r["estimator_finite"]),
        Figure(section, f"non-finite states ({flagged} flagged numerical_fault)", r["estimator_nonfinite_states"], ""),
    ]


def part_ros2(sizes: Sizes) -> tuple[Any, list[Figure]]:
    from .ros2_cost import bench_ros2

    r = bench_ros2(n_states=sizes.ros2_states, repeats=3)
    s = "ROS 2 output"
    return r, [
        _at_most(s, "Odometry: conversion + CDR, full covariance, median", r["odometry_us/full_covariance"], "us",
                 TARGETS["ros2_odometry_us"]),
        _at_most(s, "Odometry: conversion + CDR, std only, median", r["odometry_us/std_only"], "us",
                 TARGETS["ros2_odometry_us"]),
        Figure(s, "Odometry, Imu, NavSatFix, Accel of one state, median", r["four_messages_us/full_covariance"], "us"),
        Figure(s, "Odometry through rosbags' objects and serializer, median", r["rosbags_odometry_us/full_covariance"],
               "us"),
        Figure(s, "publish() on the estimator thread (5 topics, 1 kHz states), median", r["publish_handoff_us"], "us"),
    ]  # fmt: skip


PARTS: tuple[tuple[str, Part], ...] = (
    ("can_decode", part_can),
    ("dronecan_decode", part_dronecan),
    ("mavlink_parse", part_mavlink),
    ("estimator", part_estimator),
    ("end_to_end", part_e2e),
    ("replay", part_replay),
    ("consistency", part_consistency),
    ("gyro_bias", part_gyro_bias),
    ("faults", part_faults),
    ("fuzz", part_fuzz),
    ("ros2", part_ros2),
)


# -------------------------------------------------------------------------------------------------- the report


def machine() -> dict[str, Any]:
    """CPU model, cores, Python, numpy and scipy versions."""
    import numpy as np
    import scipy

    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu_model": model,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "system": f"{platform.system()} {platform.release()}",
    }


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def bench(sizes: Sizes, *, command: str = "alphanav bench", progress: bool = True) -> dict[str, Any]:
    """Run every part with ``sizes``, one after the other; the report as a JSON-ready dict (see the module doc)."""
    started = datetime.datetime.now(datetime.UTC)
    t0 = time.monotonic()
    load_before = _load()
    details: dict[str, Any] = {}
    parts: dict[str, Any] = {}
    figures: list[Figure] = []
    for k, (name, part) in enumerate(PARTS, 1):
        gc.collect()
        load, t_part = _load(), time.monotonic()
        if progress:
            print(f"bench: [{k}/{len(PARTS)}] {name} (load {load[0]:.2f}) ...", file=sys.stderr, flush=True)
        details[name], part_figures = part(sizes)
        figures += part_figures
        parts[name] = {"wall_s": round(time.monotonic() - t_part, 1), "load_1min_at_start": load[0]}
    verdicts = [f.verdict for f in figures]
    return {
        "benchmark": "alphanav bench",
        "schema": 1,
        "command": command,
        "date": started.isoformat(timespec="seconds"),
        "machine": {**machine(), "load_avg_before": load_before, "load_avg_after": _load()},
        "wall_s": round(time.monotonic() - t0, 1),
        "sizes": dataclasses.asdict(sizes),
        "parts": parts,
        "summary": {"pass": verdicts.count("pass"), "miss": verdicts.count("miss"), "info": verdicts.count("")},
        "figures": [f.to_dict() for f in figures],
        "details": details,
    }


def json_ready(obj: Any) -> Any:
    """``obj`` with tuples as lists and non-finite floats as None (strict JSON has no NaN)."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _value_text(value: float) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if abs(value) >= 1000:
        return f"{value:,.0f}"
    if float(value).is_integer():
        return f"{value:.0f}"
    return f"{value:.3g}" if abs(value) < 10 else f"{value:.1f}"


def header_lines(report: dict[str, Any]) -> list[str]:
    """Date, machine, load and command of a report."""
    m = report["machine"]
    s = report["summary"]
    return [
        f"alphanav bench: {report['date']}, {report['wall_s']:.0f} s: `{report['command']}`",
        f"machine: {m['cpu_model']}, {m['cores']} cores, {m['system']}, Python {m['python']}, numpy {m['numpy']}, "
        f"scipy {m['scipy']}",
        f"load average (1, 5, 15 min): before {m['load_avg_before']}, after {m['load_avg_after']}",
        f"targets: {s['pass']} pass, {s['miss']} miss ({s['info']} figures without a target)",
    ]


def table_text(report: dict[str, Any]) -> str:
    """The report as a plain-text table."""
    rows = [("part", "figure", "value", "unit", "target", "")]
    rows += [(f["section"], f["label"], _value_text(f["value"]), f["unit"], f["target"], f["verdict"])
             for f in report["figures"]]  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    lines = [*header_lines(report), ""]
    for r in rows:
        cells = [c.rjust(w) if i == 2 else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def table_markdown(report: dict[str, Any]) -> str:
    """The report as a Markdown table (with its header lines as a list above it)."""
    lines = [f"- {line}" for line in header_lines(report)] + ["", "| part | figure | value | unit | target | |",
                                                              "| --- | --- | ---: | --- | --- | --- |"]  # fmt: skip
    section = None
    for f in report["figures"]:
        part = f["section"] if f["section"] != section else ""
        section = f["section"]
        verdict = {"pass": "pass", "miss": "**miss**"}.get(f["verdict"], "")
        cells = [part, f["label"], _value_text(f["value"]), f["unit"], f["target"], verdict]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("\n\n", 1)[1] if __doc__ else None
    parser.add_argument("--quick", action="store_true", help="smaller sizes (about 1.5 minutes instead of 12)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--markdown", action="store_true", help="print the table in Markdown")
    parser.add_argument("--out", type=Path, metavar="FILE", help="also write the JSON report to this file")
    parser.add_argument(
        "--markdown-from",
        type=Path,
        metavar="FILE",
        help="run nothing: print the Markdown table of a report that --out wrote (docs/benchmarks.md's is that of "
        "docs/benchmarks.json)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the bench and print the table or the JSON; 0 when it ran (misses are reported, not failures)."""
    if args.markdown_from is not None:
        try:
            report = json.loads(args.markdown_from.read_text())
            print(table_markdown(report))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"alphanav bench: {args.markdown_from}: not a report of --out: {exc!r}", file=sys.stderr)
            return 2
        return 0
    command = "alphanav bench" + (" --quick" if args.quick else "") + (" --json" if args.json else "")
    report = bench(QUICK if args.quick else FULL, command=command)
    text = json.dumps(json_ready(report), allow_nan=False)
    if args.out is not None:
        args.out.write_text(text + "\n")
    if args.json:
        print(text)
    elif args.markdown:
        print(table_markdown(report))
    else:
        print(table_text(report))
    return 0
