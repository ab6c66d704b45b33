"""Fault codes (DESIGN.md section 5 contract, plus ``vertical_travel_limit``, ``engagement_failed`` and
``internal_error``, ``force_implausible``) ordered by severity, most severe first.

When several faults show in the same tick the most severe is latched first (PX4's failsafe framework
does the same with its actions); the others are recorded after it.
"""

from __future__ import annotations

from enum import StrEnum


class FaultCode(StrEnum):
    ESTOP = "estop"
    VERTICAL_FORCE_LIMIT = "vertical_force_limit"
    FEED_FORCE_LIMIT = "feed_force_limit"
    SENSOR_INVALID = "sensor_invalid"
    SENSOR_STALE = "sensor_stale"
    FORCE_IMPLAUSIBLE = "force_implausible"
    """The force sensor disagrees with the arm's own estimate, or with the kinematics, beyond what both
    channels' accuracy allows (``safety.plausibility``)."""
    ARM_COMM_LOST = "arm_comm_lost"
    ARM_FAULT = "arm_fault"
    VERTICAL_TRAVEL_LIMIT = "vertical_travel_limit"
    ARM_TRACKING = "arm_tracking"
    SPINDLE_FAULT = "spindle_fault"
    PEDAL_RELEASED = "pedal_released"
    INTERNAL_ERROR = "internal_error"
    """A bug in the core's own code (an exception in the procedure's step that no controller raised,
    a failed assertion). Above ``controller_error``: a controller's failure is contained in the
    controller, while a bug in the core leaves the procedure's own logic untrusted; below every
    hardware, force and operator-safety fault, which name a physical danger the operator must see
    first (the response is the same for all: hold, quick stop)."""
    CONTROLLER_ERROR = "controller_error"
    LOOP_OVERRUN = "loop_overrun"
    OPERATOR_ABORT = "operator_abort"
    INSERTION_CONTACT = "insertion_contact"
    ENGAGEMENT_FAILED = "engagement_failed"


SEVERITY: dict[str, int] = {code.value: rank for rank, code in enumerate(reversed(list(FaultCode)))}
"""Higher is more severe."""
