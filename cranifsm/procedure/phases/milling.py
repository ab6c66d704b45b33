"""Milling: the approach, then the milling controller holds both forces along the path (feed and
vertical velocities from the measured forces) until the path's end.

**The approach** (``cranifsm.control.feed_physics``: why, and its speed). The cutter may not touch
bone when milling starts (the burr hole's registration and the arm's calibration leave a gap). Until
the measured feed force shows bone contact (``cranifsm.procedure.bone_contact``) the feed runs at the
approach speed v_a, the vertical force is held by the controller's vertical loop alone (``engage``, as
in engagement: there is no feed force to control yet) and the milling controller's feed loop does not
run (no integral wound up in air). At contact the controller's cut starts (its ``start_cut`` hook,
``control.base.CutStart``, if it has one: the hybrid's ramp and MFAC start from the approach's speed
and the contact's force) and ``bone_contact`` is emitted with its time; ``bone_contact_s`` holds it.
An approach that feeds ``feed_physics.APPROACH_MAX_MM`` without contact ends in ``engagement_failed``:
the cutter is not where the bone is, and feeding on would be unbounded.
"""

from __future__ import annotations

import math

from cranifsm.control import feed_physics
from cranifsm.control.base import sheath_drag, start_cut
from cranifsm.control.contact import CUT_VERTICAL_FRACTION_EVENT, MAX_WINDOW_S
from cranifsm.errors import ProcedureError
from cranifsm.procedure.io import Command
from cranifsm.procedure.machine import ProcedureModel
from safety.codes import FaultCode


def enter(p: ProcedureModel) -> None:
    # No controller reset here: the vertical loop carries on from engagement without a bump.
    p.milling_started_s = p._t_s
    p.bone_contact_s = None
    p.drift_frozen = None
    p.drift_offset = None
    p.cut_known_s = None
    path = p._path()
    p._approach_from_mm = path.s_mm if path is not None else math.nan
    p._bone_contact.reset(p._t_s, p.tare.noise_fz_n, p.config.sensor_resolution_n)


def _approach(p: ProcedureModel) -> Command | None:
    """One approach tick; None once the bone is met (this tick's command is then the controller's)."""
    i = p._in
    assert i is not None
    contact = p._bone_contact
    if i.new_sample and contact.update(p._t_s, -i.feed_force_n, i.vertical_force_n, i.drift_clamp_n):
        v_a = p.approach_velocity_mm_s
        p.bone_contact_s = p._t_s
        path = p._path()
        p._emit(
            "bone_contact",
            p._t_s,
            {
                "feed_n": i.feed_force_n,
                "threshold_n": contact.threshold_n,
                "approach_mm": (path.s_mm - p._approach_from_mm) if path is not None else math.nan,
                "drag_n": contact.drag_n,
            },
        )
        # The sliding drag is no cut: the contact estimate takes it off |F_feed| (control.contact).
        sheath_drag(p.controller, contact.drag_n)
        start_cut(p.controller, p._t_s, v_a, -i.held_feed_n)
        return None
    path = p._path()
    if path is not None and math.isfinite(p._approach_from_mm):
        fed_mm = path.s_mm - p._approach_from_mm
        if fed_mm > feed_physics.APPROACH_MAX_MM:
            raise ProcedureError(
                FaultCode.ENGAGEMENT_FAILED,
                f"no bone contact after feeding {fed_mm:.2f} mm from the milling start "
                f"(limit {feed_physics.APPROACH_MAX_MM} mm): the cutter is not where the bone is",
            )
    # A cut that may be building pushes on the cutter's axis: hold the sheath where it is rather than
    # read that push as contact (procedure.bone_contact: the onset).
    vertical_mm_s = 0.0 if contact.rising else p.controller.engage(p._t_s, i.held_vertical_n)
    return p._velocity(p.approach_velocity_mm_s, vertical_mm_s)


def _hold_drift_still(p: ProcedureModel) -> None:
    """From the bone contact until k̂ is known (at most the identification's ``MAX_WINDOW_S``) the
    drift correction stays at its value at the contact: k̂'s fit (``control.contact``) regresses the
    vertical reading on |F_feed| and the travel, both rising through the window, and the observer's
    slow wander (±0.016 N over seconds) is just the kind of disturbance that fit cannot tell from
    them (default goat world seed 1000: k̂ 0.1075 against 0.098 on the reading, the true contact
    0.15 N high). Once k̂ is known and 3τ more, the observer's own estimate takes over again: its fit
    leaves the sensor tilt's share out (``control.drift_fit``), so nothing is taken twice and the drift
    of the hold is corrected too. The table records the correction used, so the summary's held force
    is this one."""
    i = p._in
    assert i is not None and p.bone_contact_s is not None
    if p.drift_frozen is None:
        p.drift_frozen = (i.drift_feed_n, i.drift_vertical_n)
    frozen = p.drift_frozen
    if p.drift_offset is None:
        if p.cut_vertical_fraction != 0.0 and p.cut_known_s is None:
            p.cut_known_s = p._t_s
        if p.cut_known_s is not None and p._t_s - p.cut_known_s >= i.drift_settle_s:
            # Referenced again: what the observer took up while held (the feed's build-up seen
            # through the sensor's tilt, a part k̂ already holds) stays k̂'s, later drift is followed.
            # The observer's fit leaves the tilt's share out (control.drift_fit): nothing to take twice.
            p.drift_offset = (0.0, 0.0)
        elif p.cut_known_s is None and p._t_s - p.bone_contact_s > MAX_WINDOW_S:
            p.drift_offset = (0.0, 0.0)  # no k̂ (identification off): nothing taken twice
        else:
            i.drift_feed_n, i.drift_vertical_n = frozen
            return
    limit = i.drift_clamp_n
    feed, vertical = i.drift_feed_n - p.drift_offset[0], i.drift_vertical_n - p.drift_offset[1]
    i.drift_feed_n = min(max(feed, -limit), limit)
    i.drift_vertical_n = min(max(vertical, -limit), limit)


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None
    if p.bone_contact_s is None:
        command = _approach(p)
        if command is not None:
            return command
    _hold_drift_still(p)
    # The controller holds the reading less the F/T's observed drift (control.drift); the approach's
    # contact test and the safety layer keep the reading itself.
    out = p.controller.mill(p._t_s, i.held_feed_n, i.held_vertical_n)
    if out.cut_vertical_fraction != p.cut_vertical_fraction:
        # The vertical loop's new estimate of the cut's component (control.contact): the summary's
        # measured vertical force is the contact the controller saw (results.summary).
        p.cut_vertical_fraction = out.cut_vertical_fraction
        # With the sheath's drag the estimate takes off |F_feed| (control.contact), for the summary.
        values = {"fraction": out.cut_vertical_fraction, "drag_n": out.sheath_drag_n}
        p._emit(CUT_VERTICAL_FRACTION_EVENT, p._t_s, values)
    return p._velocity(out.feed_velocity_mm_s, out.vertical_velocity_mm_s)
