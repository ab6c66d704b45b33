"""The safety monitor's checks other than the force sensor's own (``safety.sensor_checks``): the
operator's inputs, the arm (communication, fault, joint state, tracking supervision), the cutter box,
the cutter's vertical travel, the force's plausibility (``safety.plausibility``) and the loop's timing.

Pure logic, time passed in. Each check appends the faults it sees to ``found`` in a fixed order; the
monitor calls them in a fixed order too, and ``safety.verdict.decide`` orders the result by severity.
"""

from __future__ import annotations

import math

from safety.codes import FaultCode
from safety.cross_check import ChannelCheck
from safety.monitor_config import MonitorConfig
from safety.monitor_inputs import MonitorInputs
from safety.overrun import gap_s
from safety.plausibility import dura_floor_mm
from safety.tracking import TrackingObserver, time_constant_range_s
from safety.verdict import Trip


def operator_trips(i: MonitorInputs, found: list[Trip]) -> None:
    """The e-stop, the operator console and the operator's abort."""
    if i.estop_pressed:
        found.append(Trip(FaultCode.ESTOP, "emergency stop pressed"))
    if not i.console_ok:
        found.append(Trip(FaultCode.ESTOP, "operator console lost: treated as an emergency stop"))
    if i.abort_requested:
        found.append(Trip(FaultCode.OPERATOR_ABORT, "operator abort"))


class ArmCheck:
    """The arm's checks: it answers, reports no fault and a finite joint state that follows the
    commanded joints (``safety.tracking``)."""

    def __init__(self, config: MonitorConfig) -> None:
        self.config = config
        self.tracking = TrackingObserver(
            time_constant_range_s(config.arm_time_constant_s),
            config.arm_tracking_limit_mm,
            config.arm_tracking_persist_s,
        )

    def check(self, i: MonitorInputs, found: list[Trip]) -> None:
        if not i.arm_comm_ok:
            found.append(Trip(FaultCode.ARM_COMM_LOST, "arm does not answer"))
            self.tracking.reset()
            return
        if i.arm_fault:
            found.append(Trip(FaultCode.ARM_FAULT, "arm controller reports a fault"))
        positions, velocities = i.joint_positions_rad, i.joint_velocities_rad_s
        if positions is not None and velocities is not None:
            if not (all(map(math.isfinite, positions)) and all(map(math.isfinite, velocities))):
                found.append(Trip(FaultCode.ARM_FAULT, "arm reports a non-finite joint state"))
                self.tracking.reset()
                return
            if not self.tracking.accepts(positions, velocities):
                found.append(Trip(FaultCode.ARM_FAULT, "joint state does not match the commanded joints"))
                self.tracking.reset()
                return
            seen = self.tracking.check(i.t_s, positions, velocities, i.tool_jacobian_m_per_rad)
            if seen.tripped:
                found.append(
                    Trip(
                        FaultCode.ARM_TRACKING,
                        f"cutter {seen.deviation_mm:.2f} mm off its commanded motion for "
                        f"{seen.beyond_s * 1000:.0f} ms (limit {self.config.arm_tracking_limit_mm} mm for "
                        f"{self.config.arm_tracking_persist_s * 1000:.0f} ms)",
                        {"tracking_error_mm": seen.deviation_mm},
                    )
                )


def cutter_trips(i: MonitorInputs, c: MonitorConfig, found: list[Trip]) -> None:
    """The cutter box answers, reports no drive fault, the spindle is at speed while it must cut, and
    the supervisor holds the pedal while it is required."""
    if not i.cutter_comm_ok:
        found.append(Trip(FaultCode.SPINDLE_FAULT, "cutter box does not answer"))
    elif i.cutter_fault:
        found.append(Trip(FaultCode.SPINDLE_FAULT, "cutter box reports a drive fault"))
    elif i.spindle_required and not (
        i.spindle_setpoint_rpm > 0.0
        and i.spindle_speed_rpm >= c.spindle_at_speed_fraction * i.spindle_setpoint_rpm
    ):
        found.append(
            Trip(
                FaultCode.SPINDLE_FAULT,
                f"spindle at {i.spindle_speed_rpm:.0f} rpm, below {c.spindle_at_speed_fraction:.0%} of "
                f"{i.spindle_setpoint_rpm:.0f} rpm while it must cut",
                {"spindle_speed_rpm": i.spindle_speed_rpm},
            )
        )
    if i.pedal_required and not i.pedal_held:
        found.append(Trip(FaultCode.PEDAL_RELEASED, "the supervisor released the pedal"))


class TravelCheck:
    """The cutter's vertical travel since the first active tick (``MonitorInputs.travel_check_active``,
    ``descent_check_active``) within the travel and descent limits."""

    def __init__(self, config: MonitorConfig) -> None:
        self.config = config
        self._travel_reference_mm: float | None = None

    def check(self, i: MonitorInputs, found: list[Trip]) -> None:
        if not (i.travel_check_active or i.descent_check_active):
            self._travel_reference_mm = None
            return
        if not math.isfinite(i.cutter_height_mm):
            return  # no joint state this tick: the arm's own check reports it
        if self._travel_reference_mm is None:
            self._travel_reference_mm = i.cutter_height_mm
            return
        travel = i.cutter_height_mm - self._travel_reference_mm
        up = self.config.vertical_travel_limit_mm if i.travel_check_active else math.inf
        down = min(self.config.vertical_travel_limit_mm, self.config.vertical_descent_limit_mm)
        if not -down <= travel <= up:
            found.append(
                Trip(
                    FaultCode.VERTICAL_TRAVEL_LIMIT,
                    f"cutter moved {travel:+.2f} mm vertically since engagement began "
                    f"(limits +{up} / −{down} mm)",
                    {"vertical_travel_mm": travel},
                )
            )


class PlausibilityCheck:
    """Is the force sensor telling the truth (``safety.plausibility``): the cross-check against the
    arm's own estimate, and the kinematic dura floor. Both are ``force_implausible``."""

    def __init__(self, config: MonitorConfig) -> None:
        self.config = config
        self.channel_check = ChannelCheck(config.channel_accuracy)

    def check(self, i: MonitorInputs, found: list[Trip]) -> None:
        seen = self.channel_check.check(
            i.forces_tared,
            i.sample_new and not i.sample_overrange,
            i.feed_force_n,
            i.vertical_force_n,
            i.arm_feed_force_n,
            i.arm_vertical_force_n,
        )
        if seen is not None:
            found.append(
                Trip(
                    FaultCode.FORCE_IMPLAUSIBLE,
                    (
                        f"{seen.axis} force: the sensor and the arm's estimate differ by "
                        f"{seen.mean_n:+.2f} N more over the last {seen.window_s} s than before it "
                        f"(step tolerance {seen.tolerance_n:.2f} N)"
                    )
                    if seen.step
                    else (
                        f"{seen.axis} force: the sensor and the arm's estimate differ by "
                        f"{seen.mean_n:+.2f} N over {seen.window_s} s (tolerance {seen.tolerance_n:.2f} N)"
                    ),
                    {"force_difference_n": seen.mean_n},
                )
            )
        if i.floor_check_active and math.isfinite(i.contact_height_mm) and math.isfinite(i.cutter_height_mm):
            floor = dura_floor_mm(i.contact_height_mm, self.config.surface_rise_mm)
            if i.cutter_height_mm < floor:
                found.append(
                    Trip(
                        FaultCode.FORCE_IMPLAUSIBLE,
                        f"cutter at {i.cutter_height_mm:+.2f} mm, below the dura floor {floor:+.2f} mm "
                        f"(engagement contact {i.contact_height_mm:+.2f} mm) while the sensor reads "
                        f"{i.vertical_force_n:+.2f} N vertical",
                        {"cutter_height_mm": i.cutter_height_mm, "dura_floor_mm": floor},
                    )
                )


def loop_trips(i: MonitorInputs, c: MonitorConfig, found: list[Trip]) -> None:
    """The loop's own timing: an unsafe gap between two commands (``safety.overrun``), a non-finite
    loop time."""
    # A late tick is counted by the clock; only an unsafe gap is a fault (safety.overrun).
    gap = gap_s(i.overrun_s, c.loop_period_s)
    if gap > c.loop_gap_limit_s or not math.isfinite(i.overrun_s):
        found.append(
            Trip(
                FaultCode.LOOP_OVERRUN,
                f"tick finished {i.overrun_s * 1000:.1f} ms late: {gap * 1000:.1f} ms on one command, "
                f"more than the {c.loop_gap_limit_s * 1000:.1f} ms limit",
                {"overrun_s": i.overrun_s},
            )
        )
    if not math.isfinite(i.t_s):
        found.append(Trip(FaultCode.CONTROLLER_ERROR, "non-finite loop time"))
