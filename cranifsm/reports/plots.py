"""PNG figures: ``force_figure`` draws one run's forces (for ``simulate --plot`` and ``report --plot``),
``boxplots_by_vref`` any groups' forces by reference velocity like the paper's Fig. 5 (for
``report --plot`` and a campaign's Fig. 5, :mod:`cranifsm.campaign.figures`). The colours and labels
of the two methods are shared with the campaign's figures."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")  # no screen: files only
import matplotlib.pyplot as plt

if TYPE_CHECKING:
    from cranifsm.reports.traces import ForceTrace

COLOURS = {
    ("hybrid", "vertical"): "tab:orange",
    ("hybrid", "feed"): "tab:blue",
    ("pid", "vertical"): "tan",
    ("pid", "feed"): "tab:green",
}
LABELS = {"hybrid": "proposed", "pid": "PID"}


BoxSamples = dict[float, dict[str, dict[str, list[float]]]]
"""V_ref (mm/s) → group label → axis (``vertical``, ``feed``) → force samples (N)."""
AXES = ("vertical", "feed")


def boxplots_by_vref(samples: BoxSamples, out_dir: Path, what: str) -> list[Path]:
    """One PNG per V_ref, ``fig5_vref_<v>.png``: a box per group for each force axis. ``what`` names the
    groups' method in the title. Groups without samples are left out; a V_ref without any, too."""
    written = []
    for vref, groups in samples.items():
        fig, axes = plt.subplots(1, 2, figsize=(9, 4))
        drawn = False
        for ax, axis in zip(axes, AXES, strict=True):
            labels = [g for g, by_axis in groups.items() if by_axis.get(axis)]
            if not labels:
                continue
            drawn = True
            ax.boxplot(
                [groups[g][axis] for g in labels],
                tick_labels=labels,
                showfliers=True,
                flierprops={"markersize": 2},
            )
            ax.set_title(f"{axis} force")
            ax.set_ylabel("N")
            ax.grid(alpha=0.3, axis="y")
        if drawn:
            fig.suptitle(f"Fig. 5 — forces at V_ref = {vref} mm/s ({what})")
            fig.tight_layout()
            path = out_dir / f"fig5_vref_{vref}.png"
            fig.savefig(path, dpi=110)
            written.append(path)
        plt.close(fig)
    return written


def _limit_line(ax: Any, value: float, label: str, data: Sequence[float]) -> None:
    """A limit as a red line when it lies within reach of the data, else named in the legend only."""
    finite = [v for v in data if math.isfinite(v)]
    low, high = (min(finite), max(finite)) if finite else (value, value)
    margin = max(1.0, 0.5 * (high - low))
    if low - margin <= value <= high + margin:
        ax.axhline(value, color="tab:red", lw=0.9, ls=":", label=label)
    else:
        ax.plot([], [], color="tab:red", lw=0.9, ls=":", label=f"{label} (off the axis)")


def force_figure(trace: ForceTrace, path: Path) -> Path:
    """Fig. 4-style PNG of one run: vertical and feed force over time, measured and true, against their
    set-points and limits."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    rows = (
        ("vertical", trace.vertical_n, trace.true_vertical_n, trace.vertical_desired_n),
        ("feed", trace.feed_n, trace.true_feed_n, trace.feed_desired_n),
    )
    for ax, (axis, measured, true, desired) in zip(axes, rows, strict=True):
        ax.plot(trace.t_s, measured, lw=0.5, color=COLOURS[("hybrid", axis)], label="measured (tared)")
        if any(math.isfinite(v) for v in true):
            ax.plot(trace.t_s, true, lw=0.8, color="black", alpha=0.7, label="true (simulated)")
        if trace.milled:
            ax.axhline(desired, color="tab:gray", lw=1.0, ls="--", label=f"set-point {desired:g} N")
        if trace.milling_end_s is not None:
            ax.axvline(trace.milling_end_s, color="tab:purple", lw=0.9, ls="-.", label="end of milling")
        ax.set_ylabel(f"{axis} force (N)")
        ax.grid(alpha=0.3)
    _limit_line(axes[0], trace.vertical_limit_n, f"limit {trace.vertical_limit_n:g} N", trace.vertical_n)
    _limit_line(axes[0], trace.dura_damage_n, f"dura damage {trace.dura_damage_n:g} N", trace.vertical_n)
    _limit_line(axes[1], -trace.feed_limit_n, f"limit {-trace.feed_limit_n:g} N", trace.feed_n)
    for ax in axes:
        ax.legend(fontsize=8, loc="best")
    axes[1].set_xlabel("time from the start of milling (s)" if trace.milled else "time (s) — it never milled")
    fig.suptitle(trace.title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
