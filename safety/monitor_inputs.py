"""One tick's inputs to the safety monitor, as plain values (the core fills them; the safety layer
imports nothing of it). ``safety.monitor`` re-exports ``MonitorInputs``."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(slots=True)
class MonitorInputs:
    """One tick's inputs as plain values. Built anew every tick and read only by ``check``, so not
    frozen: a frozen dataclass sets each of its 31 fields through ``object.__setattr__`` (measured
    here, loaded: 12.5 µs per build frozen, 3.5 µs not); the loop builds it with positional arguments
    (``cranifsm.loop.monitor_inputs``: 31 keywords cost 2 µs more than the build itself), so the
    fields' order is part of the contract and new fields go at the end.

    ``forces_tared``: the force limits apply only once the sensor is tared (before that the cutter is in
    free air and the raw values carry the tool's weight). ``sample_values``: the newest sample's six
    channels (Fx Fy Fz Tx Ty Tz), empty when there is none; ``sample_new``: it arrived since the previous
    tick. ``travel_check_active``: engagement, milling and retraction until the cutter lifts out, where
    the cutter must stay within the vertical travel limit above, and the descent limit below, its
    height at the first active tick (the insertion depth): a force controller that follows a drifting
    sensor moves the cutter, and this catches it. ``descent_check_active``: the descent limit alone (the
    retraction's lift, when the cutter rises out on purpose).

    ``arm_feed_force_n``/``arm_vertical_force_n``: the arm's own force estimate in the path frame (NaN
    when it has none). ``contact_height_mm``: the cutter height at engagement's sheath contact (NaN
    before it); with ``floor_check_active`` the cutter must stay above the dura floor derived from it
    (``safety.plausibility``).
    """

    t_s: float
    forces_tared: bool
    feed_force_n: float
    vertical_force_n: float
    sample_new: bool
    sample_values: tuple[float, ...]
    sample_age_s: float
    sample_overrange: bool
    arm_comm_ok: bool
    arm_fault: bool
    joint_positions_rad: Sequence[float] | None
    joint_velocities_rad_s: Sequence[float] | None
    cutter_comm_ok: bool
    cutter_fault: bool
    spindle_required: bool
    spindle_speed_rpm: float
    spindle_setpoint_rpm: float
    pedal_required: bool
    pedal_held: bool
    console_ok: bool
    estop_pressed: bool
    abort_requested: bool
    cutter_height_mm: float = math.nan
    travel_check_active: bool = False
    overrun_s: float = 0.0
    descent_check_active: bool = False
    arm_feed_force_n: float = math.nan
    arm_vertical_force_n: float = math.nan
    contact_height_mm: float = math.nan
    floor_check_active: bool = False
    tool_jacobian_m_per_rad: Sequence[Sequence[float]] | npt.NDArray[np.float64] | None = None
    """The tool tip's Jacobian at the measured joints, its first three rows the linear ones (x, y, z;
    m per rad; further rows, a 6-row Jacobian's angular part, are ignored), for tracking supervision
    in mm at the tool (None: ``safety.tracking.FALLBACK_LEVER_MM``). A numpy array is fine: it is read
    only in a tick whose joints are outside the healthy band."""
