"""The recording's contract: MCAP profile, topics, message fields and their JSON schemas.

A recording is one MCAP file (profile ``cranifsm``) whose messages are JSON (``message_encoding``
``json``) described by JSON Schemas (``schema encoding`` ``jsonschema``), the form Foxglove reads
without plugins. Topics:

- ``/cranifsm/run``   (``cranifsm.Run``): ``kind`` ``start`` (first message: the request, versions,
  set-points, limits, period) and ``end`` (last message of a complete run: final state, ticks,
  overruns, wall time, error).
- ``/cranifsm/tick``  (``cranifsm.Tick``): one message per control tick, the fields of ``TICK_FIELDS``.
- ``/cranifsm/event`` (``cranifsm.Event``): the event log (``state_entered``, ``stage``,
  ``fault_latched``, ``fault_cleared`` ...), with the procedure's state when it was emitted.
- ``/cranifsm/log``   (``foxglove.Log``): the same events as text lines, for Foxglove's Log panel.

Every message's log time is its loop time in ns (tick × period), so a recording's timeline is the
run's; publish time is the wall clock (ns since the Unix epoch) when it was written. Non-finite
numbers are written as ``null`` (JSON has no NaN): a reader takes ``null`` back as NaN.
"""

from __future__ import annotations

import json
from typing import Any, Final

PROFILE: Final = "cranifsm"
"""The MCAP header's profile: a file with another profile is not a cranifsm recording."""
FORMAT_VERSION: Final = 1
"""Version of the field set below; a reader refuses a newer one."""

MESSAGE_ENCODING: Final = "json"
SCHEMA_ENCODING: Final = "jsonschema"

TOPIC_RUN: Final = "/cranifsm/run"
TOPIC_TICK: Final = "/cranifsm/tick"
TOPIC_EVENT: Final = "/cranifsm/event"
TOPIC_LOG: Final = "/cranifsm/log"

RUN_START: Final = "start"
RUN_END: Final = "end"

METADATA_RUN: Final = "cranifsm.run"
METADATA_VERSIONS: Final = "cranifsm.versions"
METADATA_PROFILE: Final = "cranifsm.profile"
METADATA_HARDWARE: Final = "cranifsm.hardware"
METADATA_SCENARIO: Final = "cranifsm.scenario"

NUMBER: Final = {"type": ["number", "null"]}
INTEGER: Final = {"type": ["integer", "null"]}
BOOLEAN: Final = {"type": ["boolean", "null"]}
STRING: Final = {"type": "string"}
OPTIONAL_STRING: Final = {"type": ["string", "null"]}
NUMBERS: Final = {"type": ["array", "null"], "items": NUMBER}
STRINGS: Final = {"type": "array", "items": STRING}
STRING_MAP: Final = {"type": "object", "additionalProperties": STRING}

TICK_FIELDS: Final[tuple[tuple[str, dict[str, Any], str], ...]] = (
    ("t_s", NUMBER, "loop time, s (tick × period)"),
    ("tick", INTEGER, "tick index"),
    ("state", STRING, "procedure state after this tick's step"),
    ("stage", STRING, "the procedure's stage as of this tick's step ('' before the first)"),
    # 1 read: the force sensor, raw and tared
    ("sample_new", BOOLEAN, "a new force sample arrived this tick"),
    ("sample_t_s", NUMBER, "time the sample was taken, loop clock, s (null: no sample)"),
    ("sample_sequence", INTEGER, "the sample's sequence number"),
    ("raw_fx_n", NUMBER, "raw force x (feed axis), sensor as sent, not tared, N"),
    ("raw_fy_n", NUMBER, "raw force y, N"),
    ("raw_fz_n", NUMBER, "raw force z (vertical axis), N"),
    ("raw_tx_nm", NUMBER, "raw torque x, N·m"),
    ("raw_ty_nm", NUMBER, "raw torque y, N·m"),
    ("raw_tz_nm", NUMBER, "raw torque z, N·m"),
    ("sample_overrange", BOOLEAN, "the sensor's saturation bit"),
    ("feed_n", NUMBER, "tared feed force, path frame, N (negative while the bone resists the feed)"),
    ("vertical_n", NUMBER, "tared vertical force, path frame, N (positive: sheath pressed up)"),
    ("drift_feed_n", NUMBER, "the F/T's feed drift since the tare, observed against the arm, N"),
    ("drift_vertical_n", NUMBER, "its vertical drift; the controllers hold the reading less these, N"),
    # 1 read: the arm, the cutter box, the console
    ("q_rad", NUMBERS, "measured joint positions, rad"),
    ("qd_rad_s", NUMBERS, "measured joint velocities, rad/s"),
    ("arm_fault", BOOLEAN, "the arm controller's own fault flag"),
    ("s_mm", NUMBER, "cutter tip along the path (forward kinematics), mm"),
    ("lateral_mm", NUMBER, "cutter tip across the path, mm"),
    ("height_mm", NUMBER, "cutter tip above the entry point, mm"),
    ("spindle_rpm", NUMBER, "measured spindle speed, rpm"),
    ("spindle_setpoint_rpm", NUMBER, "the cutter box's spindle set-point, rpm"),
    ("cutter_enabled", BOOLEAN, "the cutter box is enabled"),
    ("pedal_held", BOOLEAN, "the supervisor holds the pedal"),
    ("cutter_fault", BOOLEAN, "the cutter box's drive fault flag"),
    ("estop_pressed", BOOLEAN, "the e-stop circuit is open"),
    ("confirm_requested", BOOLEAN, "the console's confirm was pressed since the last read"),
    ("abort_requested", BOOLEAN, "the console's abort was pressed since the last read"),
    ("read_errors", STRING_MAP, "role → error its driver raised in this tick's read"),
    # 3 procedure step: what the procedure asked for
    ("cmd_qd_rad_s", NUMBERS, "joint velocities the procedure asked for, rad/s (null: hold)"),
    ("cmd_feed_velocity_mm_s", NUMBER, "path-frame feed velocity behind them, mm/s"),
    ("cmd_vertical_velocity_mm_s", NUMBER, "path-frame vertical velocity behind them, mm/s"),
    ("cmd_spindle_enabled", BOOLEAN, "the procedure asked for the spindle"),
    ("cmd_spindle_rpm", NUMBER, "the spindle speed it asked for, rpm"),
    # 4 safety gate and 5 write: what reached the drivers
    ("gate_mode", STRING, "the gate's mode: normal, latched or safe_retraction"),
    ("gate_qd_rad_s", NUMBERS, "joint velocities written to the arm, rad/s (null: hold written)"),
    ("gate_vetoed", BOOLEAN, "the gate replaced the command by a stop"),
    ("gate_clamped", BOOLEAN, "the gate scaled the joint velocities to the caps"),
    ("gate_reason", STRING, "why the gate vetoed or clamped ('' when it did neither)"),
    ("gate_spindle_rpm", NUMBER, "spindle speed the gate let through, rpm"),
    ("spindle_on", BOOLEAN, "the spindle was commanded on (written); off means stopped"),
    # 2 safety monitor: the verdict
    (
        "trips",
        STRINGS,
        "codes the safety monitor found this tick, most severe first (faults found by the "
        "procedure or the watchdog show in latched and the event log)",
    ),
    ("latched", OPTIONAL_STRING, "fault code latched after this tick's step (null: clear)"),
    # ground truth (null without a simulated world)
    ("true_feed_n", NUMBER, "true feed force, N"),
    ("true_vertical_n", NUMBER, "true vertical force, N"),
    ("true_s_mm", NUMBER, "true cutter position along the path, mm"),
    ("true_lateral_mm", NUMBER, "true lateral offset, mm"),
    ("true_deformation_mm", NUMBER, "cutter height minus lower-surface height at the cutter, mm"),
    ("true_feed_velocity_mm_s", NUMBER, "true feed velocity, mm/s"),
    ("milled_mm", NUMBER, "length of path milled so far, mm"),
    ("true_spindle_rpm", NUMBER, "true spindle speed, rpm"),
    ("sheath_engaged", BOOLEAN, "the J-sheath is hooked under the bone"),
    ("dura_contact", BOOLEAN, "the sheath presses on the dura"),
)
"""The tick message's fields in order (the CSV export keeps it): name (unit as its suffix: ``_n`` N,
``_nm`` N·m, ``_mm`` mm, ``_mm_s`` mm/s, ``_rad`` rad, ``_rad_s`` rad/s, ``_rpm`` rpm, ``_s`` s), JSON
Schema, description."""

TICK_FIELD_NAMES: Final = tuple(name for name, _, _ in TICK_FIELDS)
ARRAY_FIELDS: Final = frozenset(name for name, schema, _ in TICK_FIELDS if schema is NUMBERS)
"""Per-joint arrays (the CSV export spreads them over one column per joint)."""


def _object(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
    }


TICK_SCHEMA: Final = _object(
    "cranifsm.Tick",
    "One control tick: its inputs, the procedure's command, what the safety gate wrote, the safety "
    "verdict and the simulated ground truth.",
    {name: schema | {"description": text} for name, schema, text in TICK_FIELDS},
)

EVENT_SCHEMA: Final = _object(
    "cranifsm.Event",
    "One entry of the run's event log (the structured log's events).",
    {
        "t_s": {"type": "number", "description": "loop time of the event, s"},
        "event": {"type": "string", "description": "state_entered, stage, fault_latched, ..."},
        "procedure_state": {"type": "string", "description": "the procedure's state when emitted"},
        "values": {"type": "object", "description": "the event's values, as logged"},
    },
)

RUN_SCHEMA: Final = _object(
    "cranifsm.Run",
    "The run's start (request, versions, set-points, limits) and end (outcome, timing).",
    {
        "kind": {"type": "string", "enum": [RUN_START, RUN_END]},
        "format_version": {"type": "integer"},
        "request": {"type": "object", "description": "the run's request (profile, vref, controller …)"},
        "species": {"type": "string"},
        "versions": STRING_MAP,
        "period_s": {"type": "number"},
        "joints": {"type": "integer", "description": "number of arm joints (length of the arrays)"},
        "setpoints": {"type": "object", "description": "vertical_n, feed_magnitude_n, vref_mm_s"},
        "limits": {"type": "object", "description": "the hard limits in force, after the profile's"},
        "dura_damage_n": {"type": "number", "description": "true vertical force that damages the dura"},
        "started_utc": {"type": "string"},
        "final_state": {"type": "string"},
        "ticks": {"type": "integer"},
        "overruns": {"type": "integer"},
        "wall_s": {"type": "number", "description": "wall time of the run, s"},
        "error": OPTIONAL_STRING,
    },
)

LOG_SCHEMA: Final = {
    "title": "foxglove.Log",
    "description": "A log message (Foxglove's well-known schema)",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
        },
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
}
LOG_INFO: Final = 2
LOG_WARNING: Final = 3
LOG_ERROR: Final = 4

SCHEMAS: Final = {
    TOPIC_RUN: RUN_SCHEMA,
    TOPIC_TICK: TICK_SCHEMA,
    TOPIC_EVENT: EVENT_SCHEMA,
    TOPIC_LOG: LOG_SCHEMA,
}
"""Topic → its JSON Schema; each topic has its own schema, named by the schema's ``title``."""


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """A schema as the bytes stored in the MCAP Schema record."""
    return json.dumps(schema, ensure_ascii=False).encode()
