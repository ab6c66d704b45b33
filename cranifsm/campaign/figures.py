"""The campaign's figures like the paper's: Fig. 4 (forces over milling time, both methods, one PNG per
species) and Fig. 5 (box plots of the forces by reference velocity, the proposed method), drawn from
the campaign's job results."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no screen: files only
import matplotlib.pyplot as plt

from cranifsm.campaign.runner import JobResult
from cranifsm.reports.plots import AXES, COLOURS, LABELS, BoxSamples, boxplots_by_vref


def _first_trace(
    results: Sequence[JobResult], species: str, vref: float, controller: str
) -> JobResult | None:
    for r in results:
        if r.job.condition.key == (species, vref, controller) and r.trace:
            return r
    return None


def figure4(results: Sequence[JobResult], out_dir: Path) -> list[Path]:
    """One PNG per species: vertical and feed force over milling time at each V_ref, both methods."""
    written = []
    for species in ("dog", "goat"):
        fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col", squeeze=False)
        any_trace = False
        for col, vref in enumerate((0.1, 0.2)):
            for controller in ("pid", "hybrid"):
                r = _first_trace(results, species, vref, controller)
                if r is None:
                    continue
                any_trace = True
                tr = r.trace
                axes[0][col].plot(
                    tr["t_s"],
                    tr["vertical_n"],
                    lw=0.8,
                    color=COLOURS[(controller, "vertical")],
                    label=f"{LABELS[controller]} (seed {r.job.seed})",
                )
                axes[1][col].plot(
                    tr["t_s"],
                    tr["feed_n"],
                    lw=0.8,
                    color=COLOURS[(controller, "feed")],
                    label=f"{LABELS[controller]} (seed {r.job.seed})",
                )
            axes[0][col].set_title(f"{species}, V_ref = {vref} mm/s")
            axes[0][col].set_ylabel("vertical force (N)")
            axes[1][col].set_ylabel("feed force (N)")
            axes[1][col].set_xlabel("time from the start of milling (s)")
            for ax in (axes[0][col], axes[1][col]):
                ax.grid(alpha=0.3)
                if ax.lines:
                    ax.legend(fontsize=8, loc="best")
        if any_trace:
            fig.suptitle(f"Fig. 4 — measured forces while milling the {species} skull")
            fig.tight_layout()
            path = out_dir / f"fig4_{species}.png"
            fig.savefig(path, dpi=110)
            written.append(path)
        plt.close(fig)
    return written


def figure5(results: Sequence[JobResult], out_dir: Path, controller: str = "hybrid") -> list[Path]:
    """One PNG per V_ref: box plots of the vertical and feed force of every procedure's milling (after
    its first 3 s), by species."""
    samples: BoxSamples = {}
    for r in results:
        c = r.job.condition
        if c.controller != controller or not r.samples:
            continue
        by_axis = samples.setdefault(c.vref_mm_s, {}).setdefault(c.species, {})
        for axis in AXES:
            by_axis.setdefault(axis, []).extend(r.samples[f"{axis}_n"])
    ordered = {v: dict(sorted(groups.items())) for v, groups in sorted(samples.items())}
    return boxplots_by_vref(ordered, out_dir, f"{LABELS[controller]} method")
