"""PNG figures like the paper's Fig. 4 (forces over time, both methods) and Fig. 5 (box plots of the
forces by reference velocity, the proposed method)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no screen: files only
import matplotlib.pyplot as plt

COLOURS = {
    ("hybrid", "vertical"): "tab:orange",
    ("hybrid", "feed"): "tab:blue",
    ("pid", "vertical"): "tan",
    ("pid", "feed"): "tab:green",
}
LABELS = {"hybrid": "proposed", "pid": "PID"}


def _first_trace(
    results: list[dict[str, Any]], species: str, vref: float, controller: str
) -> dict[str, Any] | None:
    for r in results:
        c = r["job"]["condition"]
        if (c["species"], c["vref_mm_s"], c["controller"]) == (species, vref, controller) and r.get("trace"):
            return r
    return None


def figure4(results: list[dict[str, Any]], out_dir: Path) -> list[Path]:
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
                tr = r["trace"]
                axes[0][col].plot(
                    tr["t_s"],
                    tr["vertical_n"],
                    lw=0.8,
                    color=COLOURS[(controller, "vertical")],
                    label=f"{LABELS[controller]} (seed {r['job']['seed']})",
                )
                axes[1][col].plot(
                    tr["t_s"],
                    tr["feed_n"],
                    lw=0.8,
                    color=COLOURS[(controller, "feed")],
                    label=f"{LABELS[controller]} (seed {r['job']['seed']})",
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


def figure5(results: list[dict[str, Any]], out_dir: Path, controller: str = "hybrid") -> list[Path]:
    """One PNG per V_ref: box plots of the vertical and feed force of every procedure's milling (after
    its first 3 s), by species."""
    written = []
    for vref in (0.1, 0.2):
        data: dict[tuple[str, str], list[float]] = {}
        for r in results:
            c = r["job"]["condition"]
            if c["vref_mm_s"] != vref or c["controller"] != controller or not r.get("samples"):
                continue
            for axis in ("vertical", "feed"):
                data.setdefault((c["species"], axis), []).extend(r["samples"][f"{axis}_n"])
        if not data:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(9, 4))
        for ax, axis in zip(axes, ("vertical", "feed"), strict=True):
            labels = [s for s in ("dog", "goat") if (s, axis) in data]
            ax.boxplot(
                [data[(s, axis)] for s in labels],
                tick_labels=labels,
                showfliers=True,
                flierprops={"markersize": 2},
            )
            ax.set_title(f"{axis} force")
            ax.set_ylabel("N")
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle(f"Fig. 5 — forces at V_ref = {vref} mm/s ({LABELS[controller]} method)")
        fig.tight_layout()
        path = out_dir / f"fig5_vref_{vref}.png"
        fig.savefig(path, dpi=110)
        written.append(path)
        plt.close(fig)
    return written
