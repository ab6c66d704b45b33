"""``cranifsm report``: each recording's summary recomputed from its ticks and events, exactly as
``cranifsm simulate --json`` printed it for that run; a table of several runs; their plots.

The summary is ``cranifsm.results.summary.summarize`` over the tick table and the procedure's outcome that
the recording gives back (``reader.load``), plus the keys ``simulate`` adds: ``overruns``, ``wall_s``
and ``speedup`` from the run's end message, ``reactions`` from the ``reaction*`` events. A recording
cut short (a killed process) has no end message: its summary covers the ticks it holds, with
``overruns``, ``wall_s`` and ``speedup`` null and ``recording_truncated`` true.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from cranifsm.control.base import ForceSetpoints
from cranifsm.recording.reader import Recording, load
from cranifsm.reports.traces import ForceTrace, force_trace, milling_samples
from cranifsm.results.summary import summarize, with_timing
from cranifsm.results.table import Event
from safety.reaction import Reaction, ReliefRecord


@dataclass
class RunReport:
    """One recording's summary and what its plots need."""

    path: Path
    summary: dict[str, Any]
    species: str
    vref_mm_s: float
    controller: str
    seed: int
    recording: Recording

    @property
    def condition(self) -> str:
        return f"{self.species}, {self.vref_mm_s:g} mm/s"


def setpoints_of(recording: Recording) -> ForceSetpoints:
    s = recording.start["setpoints"]
    return ForceSetpoints(
        vertical_n=float(s["vertical_n"]),
        feed_magnitude_n=float(s["feed_magnitude_n"]),
        vref_mm_s=float(s["vref_mm_s"]),
    )


def reactions_of(events: Sequence[Event]) -> list[dict[str, Any]]:
    """The summary's ``reactions`` (``safety.reaction.ReliefRecord`` each) rebuilt from the loop's
    events: a ``reaction`` event is a latched fault's reaction (whole if it is a hold), a
    ``reaction_ended`` event a relieve reaction's end (its record but ``ended_s``, the event's time), a
    ``reaction_unfinished`` event one still under way when the run ended."""
    reactions: list[dict[str, Any]] = []
    for e in events:
        v = e.values
        if e.event == "reaction" and v["reaction"] == Reaction.HOLD.value:
            reactions.append(asdict(ReliefRecord(v["code"], v["reaction"], e.t_s)))
        elif e.event == "reaction_ended":
            record = ReliefRecord(
                v["code"], v["reaction"], v["latched_s"], v["started_s"], e.t_s, v["moved_mm"], v["end"]
            )
            reactions.append(asdict(record))
        elif e.event == "reaction_unfinished":
            reactions.append(asdict(ReliefRecord(**v)))
    return reactions


def summary_of(recording: Recording) -> dict[str, Any]:
    """The JSON summary ``cranifsm simulate --json`` printed for the recorded run (same keys, order and
    values)."""
    summary = summarize(recording.record, recording, setpoints_of(recording))
    end = recording.end
    if end is None:
        summary["overruns"] = None
        summary["reactions"] = reactions_of(recording.record.events)
        summary["wall_s"] = None
        summary["speedup"] = None
        summary["recording_truncated"] = True
        return summary
    summary["overruns"] = end.get("overruns")
    summary["reactions"] = reactions_of(recording.record.events)
    wall_s = end.get("wall_s")
    if isinstance(wall_s, float | int):
        return with_timing(summary, float(wall_s))
    summary["wall_s"] = None
    summary["speedup"] = None
    return summary


def report_of(path: Path) -> RunReport:
    """Read one recording and summarize it. Raises the ``RecordingError`` of what is wrong with it."""
    recording = load(path)
    request = recording.start.get("request", {})
    return RunReport(
        path=Path(path),
        summary=summary_of(recording),
        species=str(recording.start.get("species", "?")),
        vref_mm_s=float(request.get("vref_mm_s", math.nan)),
        controller=str(request.get("controller", "?")),
        seed=int(request.get("seed", -1)),
        recording=recording,
    )


Progress = Callable[[int, int, RunReport], None]


def report_all(paths: Sequence[Path], progress: Progress | None = None) -> list[RunReport]:
    """Every recording's report, in the order given; stops at the first unreadable recording."""
    reports = []
    for done, path in enumerate(paths, start=1):
        report = report_of(path)
        reports.append(report)
        if progress is not None:
            progress(done, len(paths), report)
    return reports


def _cell(value: Any, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}"


TABLE_HEADER = (
    "| recording | condition | seed | controller | final state | vertical RMSE % (true) "
    "| feed RMSE % (true) | settle vertical / feed (s) | breaches |"
)


def markdown_table(reports: Sequence[RunReport]) -> str:
    """The runs as a markdown table: condition, controller, RMSE % (measured, true in brackets),
    settling times and breaches."""
    lines = [TABLE_HEADER, "|" + "---|" * TABLE_HEADER.count(" | ") + "---|"]
    for r in reports:
        s = r.summary
        v, f = s["vertical"], s["feed"]
        breaches = [name for name, key in (("dura", "dura_breach"), ("feed", "feed_breach")) if s[key]]
        state = s["final_state"] + (" (cut short)" if s.get("recording_truncated") else "")
        lines.append(
            f"| {r.path.name} | {r.condition} | {r.seed} | {r.controller} | {state} "
            f"| {_cell(v['rmse_pct'])} ({_cell(v['true_rmse_pct'])}) "
            f"| {_cell(f['rmse_pct'])} ({_cell(f['true_rmse_pct'])}) "
            f"| {_cell(v['settle_s'])} / {_cell(f['settle_s'])} | {', '.join(breaches) or 'none'} |"
        )
    return "\n".join(lines)


def plot_all(reports: Sequence[RunReport], out_dir: Path) -> list[Path]:
    """A Fig. 4-style PNG per recording (``<name>.png``, numbered when names repeat) and, for several
    recordings, Fig. 5-style box plots by V_ref (``fig5_vref_<v>.png``)."""
    from cranifsm.reports.plots import BoxSamples, boxplots_by_vref, force_figure  # matplotlib: late

    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    used: set[str] = set()
    for r in reports:
        stem = r.path.stem
        name, n = stem, 1
        while name in used:
            n += 1
            name = f"{stem}-{n}"
        used.add(name)
        written.append(force_figure(trace_of(r), out_dir / f"{name}.png"))
    if len(reports) > 1:
        samples: BoxSamples = {}
        controllers = {r.controller for r in reports}
        for r in reports:
            label = r.species if len(controllers) == 1 else f"{r.species} {r.controller}"
            by_axis = samples.setdefault(r.vref_mm_s, {}).setdefault(label, {})
            for axis, values in milling_samples(
                r.recording.record, r.recording.milling_started_s, r.recording.bone_contact_s
            ).items():
                by_axis.setdefault(axis, []).extend(values)
        ordered = {v: dict(sorted(groups.items())) for v, groups in sorted(samples.items())}
        written.extend(boxplots_by_vref(ordered, out_dir, ", ".join(sorted(controllers))))
    return written


def trace_of(r: RunReport) -> ForceTrace:
    """The ``ForceTrace`` of one report's run."""
    start = r.recording.start
    sp = setpoints_of(r.recording)
    limits = start.get("limits", {})
    title = f"{r.path.name}: {r.condition}, {r.controller}, seed {r.seed} — {r.summary['final_state']}"
    return force_trace(
        r.recording.record,
        r.recording.milling_started_s,
        title,
        vertical_desired_n=sp.vertical_n,
        feed_desired_n=-sp.feed_magnitude_n,
        vertical_limit_n=float(limits.get("vertical_force_limit_n", math.nan)),
        dura_damage_n=float(start.get("dura_damage_n", math.nan)),
        feed_limit_n=float(limits.get("feed_force_limit_n", math.nan)),
    )
