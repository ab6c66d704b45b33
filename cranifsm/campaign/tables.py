"""The paper's Tables III and IV, in its layout, with the measured figures beside the paper's."""

from __future__ import annotations

import math
from typing import Any

from cranifsm.campaign import paper

METHOD_NAMES = {"hybrid": "Proposed method", "pid": "PID control"}


def _f(value: float | None, digits: int, unit: str = "") -> str:
    if value is None:
        return "—"
    if math.isinf(value):
        return "never"
    return f"{value:.{digits}f}{unit}"


def table(rows: list[dict[str, Any]], axis: str) -> str:
    """Table III (``axis`` "vertical") or IV ("feed") as text."""
    number, name = ("III", "VERTICAL") if axis == "vertical" else ("IV", "FEED")
    reference = paper.VERTICAL if axis == "vertical" else paper.FEED
    by_key = {(r["species"], r["vref_mm_s"], r["controller"]): r for r in rows}
    lines = [
        f"TABLE {number}  ROOT MEAN SQUARE {name} FORCE ERRORS",
        "  measured force, mean over each row's procedures, the paper's figure in brackets;",
        "  true = simulated ground truth (mean and worst); settle = worst time after which the error stays",
        "  within 5 % for good (contract); initial = worst time to first stay within 5 % for 1 s;",
        "  peak = worst largest true |force| up to 3 s after the bone contact, % of the set-point",
        f"{'Method':<16} {'Sample':<6} {'V_ref':>8}  {'Force error':>19}  {'Error percentage':>18}  "
        f"{'true %':>6} {'true max %':>10} {'settle s':>8} {'initial s':>9} {'peak %':>6} {'breaches':>8} "
        f"{'runs':>4}",
    ]
    for controller in ("hybrid", "pid"):
        for species in ("dog", "goat"):
            for vref in (0.1, 0.2):
                r = by_key.get((species, vref, controller))
                if r is None:
                    continue
                p_n, p_pct = reference[controller][(species, vref)]
                sample = paper.SAMPLE_NAMES[axis][(species, vref)]
                lines.append(
                    f"{METHOD_NAMES[controller]:<16} {sample:<6} {vref:>4} mm/s  "
                    f"{_f(r[f'{axis}_rmse_n_mean'], 3, ' N'):>8} ({p_n:.3f} N)  "
                    f"{_f(r[f'{axis}_rmse_pct_mean'], 2, ' %'):>7} ({p_pct:5.2f} %)  "
                    f"{_f(r[f'{axis}_true_rmse_pct_mean'], 2):>6} "
                    f"{_f(r[f'{axis}_true_rmse_pct_max'], 2):>10} "
                    f"{_f(r[f'{axis}_settle_s_max'], 2):>8} "
                    f"{_f(r.get(f'{axis}_settle_initial_s_max'), 2):>9} "
                    f"{_f(peak_pct(r, axis), 1):>6} "
                    f"{r['dura_breaches'] + r['feed_breaches']:>8} "
                    f"{r['procedures']:>4}"
                )
    ratios = ratio_lines(by_key, axis)
    if ratios:
        lines.append("RMSE ratio PID / proposed:  " + "   ".join(ratios))
    return "\n".join(lines)


def peak_pct(row: dict[str, Any], axis: str) -> float | None:
    """The worst ``peak_initial_n`` of a condition as a percentage of its set-point's magnitude."""
    peak, desired = row.get(f"{axis}_peak_initial_n_max"), row.get(f"{axis}_desired_n")
    if peak is None or not desired or math.isinf(peak):
        return None
    return 100.0 * peak / abs(desired)


def ratio_lines(by_key: dict[tuple[str, float, str], dict[str, Any]], axis: str) -> list[str]:
    reference = paper.VERTICAL if axis == "vertical" else paper.FEED
    out = []
    for species in ("dog", "goat"):
        for vref in (0.1, 0.2):
            h, p = by_key.get((species, vref, "hybrid")), by_key.get((species, vref, "pid"))
            if not h or not p or not h[f"{axis}_rmse_n_mean"] or p[f"{axis}_rmse_n_mean"] is None:
                continue
            ours = p[f"{axis}_rmse_n_mean"] / h[f"{axis}_rmse_n_mean"]
            theirs = reference["pid"][(species, vref)][0] / reference["hybrid"][(species, vref)][0]
            out.append(f"{paper.SAMPLE_NAMES[axis][(species, vref)]} {ours:.1f}× (paper {theirs:.1f}×)")
    return out
