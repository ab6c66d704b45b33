"""The guided procedure's step texts: for each step, what is happening and what the operator does.

``step_key`` names the step a snapshot is in (state, refined by what the procedure waits for);
``step_text`` gives its text for one run's plan. Pure: no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

from cranifsm.vocabulary import Awaited, State

KEYS_ACTIVE = "Keys: a or Space = abort (safe stop), Ctrl-C = abort."
KEYS_FAULT = "Keys: Enter = acknowledge (safe retraction, spindle off), q or Ctrl-C = quit (the arm holds)."


@dataclass(frozen=True)
class Plan:
    """The numbers the texts quote."""

    species: str
    path_mm: float
    vref_mm_s: float
    vertical_setpoint_n: float
    feed_setpoint_n: float
    """Magnitude, N."""
    approach_height_mm: float
    below_surface_mm: float
    spindle_rpm: float
    pedal_timeout_s: float


def step_key(state: str, awaiting: str | None, after_fault: bool = False) -> str:
    """The step: the state, or ``insertion:confirm`` / ``engagement:pedal`` while a person is awaited,
    or ``retraction:safe`` for the retraction an acknowledged fault starts."""
    if awaiting == Awaited.CONFIRM_ALIGNMENT:
        return "insertion:confirm"
    if awaiting == Awaited.HOLD_PEDAL:
        return "engagement:pedal"
    if state == State.RETRACTION and after_fault:
        return "retraction:safe"
    return state


def step_text(key: str, plan: Plan) -> str | None:
    """The text for step ``key`` (None: nothing new to say, e.g. fault, which the script words itself)."""
    p = plan
    texts = {
        "positioning": (
            f"STEP 1/5 Positioning: the arm moves to the approach pose {p.approach_height_mm:.1f} mm above "
            "the burr hole, then tares the force sensor at rest. Keep clear of the arm; do not touch the "
            f"cutter or the sensor. {KEYS_ACTIVE}"
        ),
        "insertion": (
            f"STEP 2/5 Insertion: the cutter descends along its axis into the burr hole, to "
            f"{p.below_surface_mm:.1f} mm below the skull's lower surface. Unexpected contact stops it. "
            "Watch the descent."
        ),
        "insertion:confirm": (
            "STEP 2/5 Insertion done: the cutter is at depth. CHECK that it is inside the burr hole, under "
            "the bone's edge, and aligned with the planned path. Press Enter to confirm (engagement starts "
            "the spindle), or a to abort."
        ),
        "engagement:pedal": (
            f"STEP 3/5 Engagement: HOLD THE PEDAL now and keep it held. The spindle starts only while the "
            f"pedal is held (to {p.spindle_rpm:.0f} rpm); without it the procedure faults after "
            f"{p.pedal_timeout_s:.0f} s."
        ),
        "engagement": (
            "STEP 3/5 Engagement: pedal held. The spindle comes up to speed, the sheath rises to the "
            f"skull's lower surface and the vertical force settles at {p.vertical_setpoint_n:.1f} N. "
            "Keep the pedal held."
        ),
        "milling": (
            f"STEP 4/5 Milling: the cutter follows the {p.path_mm:.1f} mm path at V_ref {p.vref_mm_s} mm/s, "
            f"holding the vertical force at {p.vertical_setpoint_n:.1f} N and the feed force at "
            f"{p.feed_setpoint_n:.1f} N. Keep the pedal held; watch the forces. {KEYS_ACTIVE}"
        ),
        "retraction": (
            "STEP 5/5 Retraction: the feed and the spindle stop, the cutter leaves the bone and withdraws "
            "to the approach height. You may release the pedal."
        ),
        "retraction:safe": (
            "Safe retraction: the spindle stays off and the cutter never feeds forward; it unloads the "
            "sheath, goes back along the milled kerf into the burr hole and lifts clear. Release the "
            f"pedal. {KEYS_ACTIVE}"
        ),
        "done": "Procedure complete: the path is milled and the cutter is clear. The arm holds.",
        "aborted": "Procedure aborted: the safe retraction is complete, the cutter is clear. The arm holds.",
    }
    return texts.get(key)
