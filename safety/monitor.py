"""The safety monitor: pure logic, time and plain numbers in, a verdict out; no I/O.

It checks every tick's inputs and latches the first (most severe) fault until ``acknowledge``. A force
limit is acted on in the tick whose sample shows the breach: the caller trips the procedure and the
command gate stops the motion before anything is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from safety import limits
from safety.codes import SEVERITY, FaultCode

STALE_SAMPLE_PERIODS = 3.0
"""No new force sample for this many sensor periods is a stale sensor."""

OVERRUN_PERIODS = 1.0
"""A tick that finishes later than this many periods after its deadline is a loop overrun."""


@dataclass(frozen=True, slots=True)
class MonitorConfig:
    feed_force_limit_n: float = limits.FEED_FORCE_LIMIT_N
    vertical_force_limit_n: float = limits.VERTICAL_FORCE_LIMIT_N
    sensor_period_s: float = 0.005
    loop_period_s: float = 0.005
    spindle_at_speed_fraction: float = 0.95

    def __post_init__(self) -> None:
        if self.feed_force_limit_n > limits.FEED_FORCE_LIMIT_N:
            raise ValueError(
                f"feed force limit {self.feed_force_limit_n} N loosens {limits.FEED_FORCE_LIMIT_N} N"
            )
        if self.vertical_force_limit_n < limits.VERTICAL_FORCE_LIMIT_N:
            raise ValueError(
                f"vertical force limit {self.vertical_force_limit_n} N loosens "
                f"{limits.VERTICAL_FORCE_LIMIT_N} N"
            )


@dataclass(frozen=True, slots=True)
class MonitorInputs:
    """One tick's inputs as plain values. ``forces_tared``: force limits apply only once the sensor is
    tared (before that the cutter is in free air and the raw values carry the tool's weight)."""

    t_s: float
    forces_tared: bool
    feed_force_n: float
    vertical_force_n: float
    sample_age_s: float
    sample_finite: bool
    sample_overrange: bool
    arm_comm_ok: bool
    arm_fault: bool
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
    controller_failed: bool = False
    overrun_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Trip:
    code: str
    detail: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Verdict:
    """``trips``: faults that showed this tick, most severe first. ``latched``: the code held until
    acknowledged (None when clear). ``stop``: motion must stop this tick."""

    trips: tuple[Trip, ...]
    latched: str | None

    @property
    def stop(self) -> bool:
        return self.latched is not None


CLEAR = Verdict((), None)


class SafetyMonitor:
    def __init__(self, config: MonitorConfig) -> None:
        self.config = config
        self._latched: str | None = None

    @property
    def latched(self) -> str | None:
        return self._latched

    def acknowledge(self) -> None:
        """The operator acknowledged the latched fault; the next check starts clear."""
        self._latched = None

    def latch(self, code: str) -> None:
        """Latch a fault found outside the monitor (the procedure's own checks)."""
        if self._latched is None:
            self._latched = code

    def check(self, i: MonitorInputs) -> Verdict:
        trips = self._find(i)
        if not trips:
            return CLEAR if self._latched is None else Verdict((), self._latched)
        trips.sort(key=lambda t: SEVERITY[t.code], reverse=True)
        if self._latched is None:
            self._latched = trips[0].code
        return Verdict(tuple(trips), self._latched)

    def _find(self, i: MonitorInputs) -> list[Trip]:
        c = self.config
        found: list[Trip] = []
        if i.estop_pressed:
            found.append(Trip(FaultCode.ESTOP, "emergency stop pressed"))
        if i.abort_requested:
            found.append(Trip(FaultCode.OPERATOR_ABORT, "operator abort"))
        if not i.console_ok:
            found.append(Trip(FaultCode.ESTOP, "operator console lost: treated as an emergency stop"))
        if not i.sample_finite or i.sample_overrange:
            what = "overrange" if i.sample_overrange else "non-finite"
            found.append(Trip(FaultCode.SENSOR_INVALID, f"force sample is {what}"))
        elif i.forces_tared:
            if abs(i.feed_force_n) > c.feed_force_limit_n:
                found.append(
                    Trip(
                        FaultCode.FEED_FORCE_LIMIT,
                        f"|feed force| {abs(i.feed_force_n):.2f} N > {c.feed_force_limit_n} N",
                        {"feed_force_n": i.feed_force_n},
                    )
                )
            if i.vertical_force_n < c.vertical_force_limit_n:
                found.append(
                    Trip(
                        FaultCode.VERTICAL_FORCE_LIMIT,
                        f"vertical force {i.vertical_force_n:.2f} N < {c.vertical_force_limit_n} N",
                        {"vertical_force_n": i.vertical_force_n},
                    )
                )
        if i.sample_age_s > STALE_SAMPLE_PERIODS * c.sensor_period_s:
            found.append(
                Trip(
                    FaultCode.SENSOR_STALE,
                    f"no new force sample for {i.sample_age_s * 1000:.1f} ms",
                    {"sample_age_s": i.sample_age_s},
                )
            )
        if not i.arm_comm_ok:
            found.append(Trip(FaultCode.ARM_COMM_LOST, "arm does not answer"))
        elif i.arm_fault:
            found.append(Trip(FaultCode.ARM_FAULT, "arm controller reports a fault"))
        if not i.cutter_comm_ok:
            found.append(Trip(FaultCode.SPINDLE_FAULT, "cutter box does not answer"))
        elif i.cutter_fault:
            found.append(Trip(FaultCode.SPINDLE_FAULT, "cutter box reports a drive fault"))
        elif (
            i.spindle_required and i.spindle_speed_rpm < c.spindle_at_speed_fraction * i.spindle_setpoint_rpm
        ):
            found.append(
                Trip(
                    FaultCode.SPINDLE_FAULT,
                    f"spindle at {i.spindle_speed_rpm:.0f} rpm, below {c.spindle_at_speed_fraction:.0%} of "
                    f"{i.spindle_setpoint_rpm:.0f} rpm while feeding",
                    {"spindle_speed_rpm": i.spindle_speed_rpm},
                )
            )
        if i.pedal_required and not i.pedal_held:
            found.append(Trip(FaultCode.PEDAL_RELEASED, "the supervisor released the pedal"))
        if i.controller_failed:
            found.append(Trip(FaultCode.CONTROLLER_ERROR, "the controller raised"))
        if i.overrun_s > OVERRUN_PERIODS * c.loop_period_s:
            found.append(
                Trip(
                    FaultCode.LOOP_OVERRUN,
                    f"tick finished {i.overrun_s * 1000:.1f} ms late",
                    {"overrun_s": i.overrun_s},
                )
            )
        if not math.isfinite(i.t_s):
            found.append(Trip(FaultCode.CONTROLLER_ERROR, "non-finite time"))
        return found
