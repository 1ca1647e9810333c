"""The human-readable summary of ``alphanav paper``, written from the same plain data as its JSON output."""

from __future__ import annotations

import math
from typing import Any


def _cell(c: dict[str, Any]) -> str:
    if "worst_rel_diff" in c:
        return f"{c['worst_rel_diff']:.2e}"
    return f"0 (run/other {c['worst_ratio_to_other_architecture']:.1e})"


def _long(c: dict[str, Any]) -> str:
    lr = c.get("long_run")
    if lr is None:
        return "-"
    seen = lr["exceeds_2pct_at_s"]
    pred = lr["schuler_predicts_s"]
    seen_s = f"{seen:.0f} s" if seen is not None else f"> {lr['duration_s']:.0f} s"
    pred_s = f"{pred:.0f} s" if pred is not None else "never"
    return f"{seen_s} (Schuler {pred_s})"


def table1_text(t: dict[str, Any]) -> list[str]:
    lo, hi = t["window_s"]
    lines = [
        f"Table 1: pure inertial at rest, one error per run, no noise, {t['rate_hz']:g} Hz, {lo:g} s <= t <= {hi:g} s",
        f"  worst relative difference | |run| - |term| | / |term| (tolerance {t['tolerance']:.0%}); "
        "2 % exceeded (long run at 20 Hz)",
        f"  {'row':<24}{'size':>9}  {'TINS':<24}{'AINS':<24}{'TINS 2 % at':<24}{'AINS 2 % at':<24}",
    ]
    for r in t["rows"]:
        lines.append(
            f"  {r['key']:<24}{r['size']:>9.1e}  {_cell(r['TINS']):<24}{_cell(r['AINS']):<24}"
            f"{_long(r['TINS']):<24}{_long(r['AINS']):<24}"
        )
    lines.append(f"  every row within tolerance: {t['all_within_tolerance']}")
    lines.append("  terms (TINS | AINS | GFINS):")
    for r in t["rows"]:
        lines.append(f"    {r['key']:<24}{r['TINS']['term']} | {r['AINS']['term']} | {r['GFINS']['term']}")
    for ex in t["design_examples_at_60s"]:
        lines.append(f"  at 60 s, {ex['mode']} {ex['key']} of {ex['size']:g}: {ex['term_m']:.2f} m")
    ne = t.get("nonlinear_example")
    if ne:
        lines.append(
            f"  outside the linear regime: {ne['mode']} {ne['key']} of {ne['size']:g} reaches an attitude error of "
            f"{ne['max_attitude_error_rad']:.3f} rad; run {abs(ne['run_at_end_m']):.1f} m vs term "
            f"{ne['term_at_end_m']:.1f} m ({ne['rel_diff_at_end']:.2%})"
        )
    lines.append("  disagreements of the extracted table with eq. 14-16 (the equations are followed):")
    lines += [f"    - {d}" for d in t["disagreements"]]
    return lines


def fig14_text(f: dict[str, Any]) -> list[str]:
    lines = [f"Fig. 14 (eq. 16 and estimator runs, {f['span_s'][0]:g}-{f['span_s'][1]:g} s)"]
    for name, d in f["simulated_vs_eq16"].items():
        lines.append(
            f"  {name:<20} run {d['run_at_end_m']:9.3f} m, eq. 16 {d['eq16_at_end_m']:9.3f} m at the end "
            f"(worst {d['worst_rel_diff']:.1e}, attitude error {d['attitude_error_at_end_rad']:.2g} rad)"
        )
        if "reference" in d:
            lines.append(
                f"  {'':<20} checked against {d['reference']}: {d['reference_at_end_m']:.3f} m at the end;"
                f" run / eq. 16 {d['run_over_eq16_at_end']:.3f}"
            )
    for label, key in (("eq. 16", "statements_eq16"), ("runs", "statements_simulated")):
        s = f[key]
        s1, s2, s3 = s["same_order_up_to_1s"], s["tins_lowest_after_2s"], s["only_smallest_ains_near_tins_at_end"]
        ratios = ", ".join(f"{n} {v:.2f}" for n, v in s3["ratios_to_tins_at_end"].items())
        lines += [
            f"  on {label}:",
            f"    1. same order up to 1 s: {s1['holds']} (max/min {s1['max_ratio']:.2f} at {s1['max_ratio_at_s']:g} s)",
            f"    2. TINS lowest after 2 s: {s2['holds']} (lowest from {s2['tins_lowest_from_s']} s on)",
            f"    3. only the 0.5 mrad/s^2 AINS within 10x TINS at the end: {s3['holds']} (ratios {ratios})",
        ]
    spans = ", ".join(f"{a:g}-{b:g} s" for a, b in f["statement3_holds_for_span_ends_s"])
    lines.append(f"  statement 3 holds (eq. 16) for a span ending within: {spans or 'never'}")
    return lines


def observability_text(o: dict[str, Any]) -> list[str]:
    d = o["deciding"]
    return [
        "Observability (eq. 17-19, stationary AAINS, F from the estimator, H_gyro of eq. 13)",
        f"  rank {o['rank']} of {o['n_states']} (paper: {o['paper_rank']}); singular value {o['rank']}: "
        f"{d['last_kept']:.3g}, next: {d['first_dropped']:.3g}, tolerance {o['tolerance']:.1e}; "
        f"unscaled O rank {o['rank_unscaled']}",
        f"  observable states: {', '.join(o['observable_states'])}",
        f"  principal angles to span(domega_b, b_alpha): max {o['max_principal_angle_rad']:.1e} rad",
    ]


def observability_gyro_bias_text(o: dict[str, Any]) -> list[str]:
    lines = ["Observability of the 21-state AAINS (b_g added; H_gyro = [0 0 0 I 0 0 I], GPS p and v)"]
    for case in ("gyro_at_rest", "gyro_gps_at_rest", "gyro_gps_manoeuvre"):
        c = o[case]
        d = c["deciding"]
        nxt = "none" if d["first_dropped"] is None else f"{d['first_dropped']:.3g}"
        angles = ", ".join(f"{math.degrees(a):.1f}" for a in c["principal_angles_to_b_g_rad"])
        partial = [f"{k} {v:.2f}" for k, v in c["observable_share_per_state"].items() if 0.01 < v < 0.99]
        lines += [
            f"  {case}: rank {c['rank']} of {c['n_states']} (last kept {d['last_kept']:.3g}, next {nxt}); "
            f"principal angles to span(b_g): {angles} deg",
            f"    partly observable (share): {', '.join(partial) or 'none'}",
        ]
    return lines


def bias_text(b: dict[str, Any]) -> list[str]:
    s = b["settings"]
    lines = [
        f"Bias estimation: {b['runs']} runs of {s['duration_s']:g} s at rest, AAINS with gyro updates "
        f"(seed {s['seed']}, {s['grade']})",
        f"  {'t, s':>6}  {'mean error, mrad/s^2':<28}{'spread':<24}{'filter sigma':<12}{'NEES':>6}",
    ]
    for c in b["checkpoints"]:
        me = " ".join(f"{v:+.2f}" for v in c["mean_error_mradps2"])
        sp = " ".join(f"{v:.2f}" for v in c["spread_mradps2"])
        lines.append(f"  {c['t_s']:>6g}  {me:<28}{sp:<24}{c['filter_sigma_mradps2'][0]:<12.3f}{c['nees_mean']:>6.2f}")
    lo, hi = b["nees_band_95"]
    h = b["horizontal_error_at_end_m"]
    lines += [
        f"  NEES band (95 %, 3 dof, {b['runs']} runs): [{lo:.2f}, {hi:.2f}]; at the end {b['nees_mean_at_end']:.2f}; "
        f"inside at {b['nees_inside_band_fraction_of_times']:.0%} of the recorded times",
        f"  horizontal position error at the end, RMS: AINS {h['AINS']['rms']:.3f} m, AAINS {h['AAINS']['rms']:.3f} m "
        f"(AINS/AAINS {b['ains_over_aains_rms']:.1f})",
    ]
    return lines


def text_summary(result: dict[str, Any]) -> str:
    """The report of :func:`tools.paper.main.reproduce` as text."""
    lines = [*table1_text(result["table1"]), "", *fig14_text(result["fig14"]), ""]
    lines += [*observability_text(result["observability"]), ""]
    lines += [*observability_gyro_bias_text(result["observability_gyro_bias"]), ""]
    lines += [*bias_text(result["bias_estimation"]), ""]
    lines.append("Checks:")
    lines += [f"  {k}: {v}" for k, v in result["checks"].items()]
    if result["figures"]:
        lines.append("Figures: " + ", ".join(result["figures"].values()))
    lines.append(f"Elapsed: {result['elapsed_s']['total']:.0f} s")
    return "\n".join(lines)
