"""What the plots draw of one run, taken from its tick table (live ``RunRecord`` or a recording's)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cranifsm.results.summary import METRIC_SKIP_S
from cranifsm.results.table import STATE_INDEX, RunRecord
from cranifsm.vocabulary import State

BOX_SAMPLE_EVERY_TICKS = 10
"""Fig. 5 box plots keep one milling sample in ten, like the campaign's."""


@dataclass(frozen=True)
class ForceTrace:
    """One run's forces for a Fig. 4-style plot. ``t_s`` counts from the start of milling (from the
    run's start when it never milled: ``milled`` False). Forces in N, signed like the sensor."""

    title: str
    t_s: Sequence[float]
    vertical_n: Sequence[float]
    feed_n: Sequence[float]
    true_vertical_n: Sequence[float]
    true_feed_n: Sequence[float]
    vertical_desired_n: float
    feed_desired_n: float
    vertical_limit_n: float
    dura_damage_n: float
    feed_limit_n: float
    milled: bool = True
    milling_end_s: float | None = None
    """When milling ended (same time base), None if it never milled."""


def force_trace(
    record: RunRecord,
    milling_started_s: float | None,
    title: str,
    vertical_desired_n: float,
    feed_desired_n: float,
    vertical_limit_n: float,
    dura_damage_n: float,
    feed_limit_n: float,
) -> ForceTrace:
    """The run's forces from the start of milling to the end of the run (the whole run when it never
    milled), with the end of milling marked."""
    a = record.arrays()
    t = a["t_s"]
    milled = milling_started_s is not None
    keep = np.ones(t.size, dtype=bool)
    origin = 0.0
    milling_end_s = None
    if milling_started_s is not None:
        keep = t >= milling_started_s
        origin = milling_started_s
        milling = np.flatnonzero(a["state"] == STATE_INDEX[State.MILLING])
        if milling.size:
            milling_end_s = float(t[milling[-1]] - origin)
    return ForceTrace(
        title=title,
        t_s=(t[keep] - origin).tolist(),
        vertical_n=a["vertical_n"][keep].tolist(),
        feed_n=a["feed_n"][keep].tolist(),
        true_vertical_n=a["true_vertical_n"][keep].tolist(),
        true_feed_n=a["true_feed_n"][keep].tolist(),
        vertical_desired_n=vertical_desired_n,
        feed_desired_n=feed_desired_n,
        vertical_limit_n=vertical_limit_n,
        dura_damage_n=dura_damage_n,
        feed_limit_n=feed_limit_n,
        milled=milled,
        milling_end_s=milling_end_s,
    )


def milling_samples(
    record: RunRecord, milling_started_s: float | None, bone_contact_s: float | None = None
) -> dict[str, list[float]]:
    """Measured forces while milling after the first ``METRIC_SKIP_S`` of the cut (the summary's window:
    from the bone contact, or the milling start without one), one in ``BOX_SAMPLE_EVERY_TICKS``:
    ``{"vertical": [...], "feed": [...]}`` (empty when it never milled)."""
    if milling_started_s is None:
        return {"vertical": [], "feed": []}
    cut_s = milling_started_s if bone_contact_s is None else max(bone_contact_s, milling_started_s)
    a = record.arrays()
    window = (a["state"] == STATE_INDEX[State.MILLING]) & (a["t_s"] >= cut_s + METRIC_SKIP_S)
    thin = slice(None, None, BOX_SAMPLE_EVERY_TICKS)
    return {
        "vertical": a["vertical_n"][window][thin].tolist(),
        "feed": a["feed_n"][window][thin].tolist(),
    }
