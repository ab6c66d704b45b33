"""Insertion's end on the dura and engagement's hook under the edge, tick by tick (issue 15).

The real lower surface may be up to ``DURA_ZONE_TOP_MM`` above the plan: a descent to the planned depth
then presses the dura past ``insertion.contact_limit_n``. The descent ends where the reading shows the
dura, low enough for the real surface to be there; elsewhere a contact is still ``insertion_contact``.
A raise that began with the foot on the dura and met nothing is short of the burr hole's edge: back
down, ``HOOK_MM`` forward, raise again (``cranifsm.procedure.engagement_hook``).
"""

from __future__ import annotations

import pytest
from test_procedure import (
    AT_APPROACH,
    DEPTH_MM,
    PROFILE,
    engaged_inputs,
    events,
    inputs,
    proc,
    to_engagement,
    to_insertion,
)

from cranifsm.errors import ProcedureError
from cranifsm.motion.frame import PathPosition
from cranifsm.procedure import Procedure
from cranifsm.procedure.edge_stop import hook_feed_limit_n
from cranifsm.procedure.engagement_hook import COAST_S, HOOK_MM, ON_DURA_N, ON_DURA_SAMPLES_MIN
from cranifsm.procedure.insertion_dura import (
    DURA_OVERSHOOT_N,
    DURA_ZONE_SPEED_MM_S,
    DURA_ZONE_TOP_MM,
    INSERTION_DURA_N,
    STOP_DELAY_S,
)
from safety.limits import MAX_DURA_STIFFNESS_N_PER_MM

__all__ = ["events", "proc"]  # fixtures used by name

LIMIT_N = PROFILE.insertion.contact_limit_n
RPM = PROFILE.engagement.spindle_speed_rpm


def at(height_mm: float, s_mm: float = 0.0) -> PathPosition:
    return PathPosition(s_mm, 0.0, height_mm)


# ---------------------------------------------------------------- insertion


def test_the_dura_low_in_the_burr_hole_ends_the_descent(proc: Procedure) -> None:
    """The reading shows the dura at a height the real surface can be: the descent stops there, above
    the planned depth, and engagement follows."""
    to_insertion(proc)
    height = DURA_ZONE_TOP_MM - 0.3
    command = proc.step(inputs(9.0, path=at(height), vertical_n=-INSERTION_DURA_N + 0.05))
    assert command.vertical_velocity_mm_s < 0.0  # not yet: above the threshold
    assert proc.state == "insertion"
    proc.step(inputs(9.005, path=at(height), vertical_n=-INSERTION_DURA_N - 0.01))
    assert proc.state == "engagement"
    assert proc.insertion_dura_height_mm == pytest.approx(height)


def test_a_dura_like_reading_above_the_zone_ends_nothing(proc: Procedure) -> None:
    """Above the highest real surface a negative reading is not the dura: the descent goes on."""
    to_insertion(proc)
    command = proc.step(inputs(8.0, path=at(DURA_ZONE_TOP_MM + 0.5), vertical_n=-INSERTION_DURA_N - 0.2))
    assert proc.state == "insertion"
    assert command.vertical_velocity_mm_s < 0.0


@pytest.mark.parametrize("height_mm", [DURA_ZONE_TOP_MM - 0.2, 5.0])
@pytest.mark.parametrize(
    ("vertical_n", "feed_n"), [(-LIMIT_N - 0.1, 0.0), (LIMIT_N + 0.1, 0.0), (0.0, -LIMIT_N - 0.1)]
)
def test_a_contact_beyond_the_limit_is_insertion_contact_at_any_height(
    proc: Procedure, height_mm: float, vertical_n: float, feed_n: float
) -> None:
    """The dura's stop never widens the contact limit: beyond it, in or above the zone, either axis."""
    to_insertion(proc)
    with pytest.raises(ProcedureError) as info:
        proc.step(inputs(9.0, path=at(height_mm), vertical_n=vertical_n, feed_n=feed_n))
    assert info.value.code == "insertion_contact"


def test_through_the_zone_the_descent_is_slow_enough_to_stop_on_the_stiffest_dura(proc: Procedure) -> None:
    """In the zone the speed is capped so that the stop's delay adds at most 0.2 N on a 4 N/mm dura;
    above it the profile's speed holds."""
    to_insertion(proc)
    above = proc.step(inputs(7.0, path=AT_APPROACH))
    assert above.vertical_velocity_mm_s == pytest.approx(-PROFILE.insertion.speed_mm_s)
    inside = proc.step(inputs(9.0, path=at(DURA_ZONE_TOP_MM - 0.1)))
    assert inside.vertical_velocity_mm_s == pytest.approx(-DURA_ZONE_SPEED_MM_S)
    overshoot_n = DURA_ZONE_SPEED_MM_S * MAX_DURA_STIFFNESS_N_PER_MM * STOP_DELAY_S
    assert overshoot_n == pytest.approx(DURA_OVERSHOOT_N)


def test_without_the_dura_the_descent_ends_at_the_planned_depth(proc: Procedure) -> None:
    to_insertion(proc)
    proc.step(inputs(9.0, path=at(DEPTH_MM + 0.2), vertical_n=-0.3))
    assert proc.state == "insertion"
    proc.step(inputs(9.5, path=at(DEPTH_MM), vertical_n=-0.3))
    assert proc.state == "engagement"


# ---------------------------------------------------------------- engagement's hook


def spin_up_on(proc: Procedure, vertical_n: float) -> float:
    """Spin-up at rest at the insertion depth with this reading, then at speed; returns the time."""
    t = 12.0
    samples = ON_DURA_SAMPLES_MIN + 10
    for k in range(samples):
        t = 12.0 + COAST_S + 0.005 * k
        proc.step(engaged_inputs(t, vertical_n=vertical_n, spindle_rpm=0.0, path=at(DEPTH_MM)))
    assert proc.stage == "spin_up"
    t += 0.005
    proc.step(engaged_inputs(t, vertical_n=vertical_n, path=at(DEPTH_MM)))
    assert proc.stage == "raising"
    return t


def fail_a_raise(proc: Procedure, t: float) -> float:
    raised = at(DEPTH_MM + PROFILE.engagement.max_raise_mm + 0.1)
    proc.step(engaged_inputs(t + 4.0, vertical_n=0.0, path=raised))
    return t + 4.0


def test_a_raise_from_the_dura_that_meets_nothing_hooks_forward_under_the_edge(
    proc: Procedure, events: list
) -> None:
    """Back down to where the raise began, forward by HOOK_MM at that height, then raise again."""
    to_engagement(proc)
    t = fail_a_raise(proc, spin_up_on(proc, -ON_DURA_N - 0.1))
    assert proc.stage == "hooking"
    assert [e for e in events if e[0] == "engagement_hook"]
    down = proc.step(engaged_inputs(t + 0.01, vertical_n=0.0, path=at(DEPTH_MM + 1.0)))
    assert down.vertical_velocity_mm_s < 0.0 and down.feed_velocity_mm_s == 0.0
    forward = proc.step(engaged_inputs(t + 0.02, vertical_n=-0.4, path=at(DEPTH_MM)))
    assert forward.feed_velocity_mm_s > 0.0 and forward.vertical_velocity_mm_s == 0.0
    assert proc.stage == "hooking"
    proc.step(engaged_inputs(t + 0.03, vertical_n=-0.4, path=at(DEPTH_MM, HOOK_MM - 0.01)))
    assert proc.stage == "hooking"
    proc.step(engaged_inputs(t + 0.04, vertical_n=-0.4, path=at(DEPTH_MM, HOOK_MM)))
    assert proc.stage == "raising"
    proc.step(engaged_inputs(t + 0.5, vertical_n=2.0, path=at(DEPTH_MM + 0.5, HOOK_MM)))
    assert proc.stage == "settling"


def test_a_raise_from_above_the_dura_that_meets_nothing_probes_instead(proc: Procedure) -> None:
    """The foot touched nothing at rest: the surface may be lower than planned, the probe's case."""
    to_engagement(proc)
    fail_a_raise(proc, spin_up_on(proc, -ON_DURA_N + 0.1))
    assert proc.stage == "probing"


def test_no_bone_after_the_hook_is_engagement_failed(proc: Procedure) -> None:
    to_engagement(proc)
    t = fail_a_raise(proc, spin_up_on(proc, -ON_DURA_N - 0.1))
    proc.step(engaged_inputs(t + 0.01, vertical_n=-0.4, path=at(DEPTH_MM)))
    proc.step(engaged_inputs(t + 0.02, vertical_n=-0.4, path=at(DEPTH_MM, HOOK_MM)))
    assert proc.stage == "raising"
    with pytest.raises(ProcedureError) as info:
        fail_a_raise(proc, t + 0.02)
    assert info.value.code == "engagement_failed"
    assert "after a hook" in info.value.detail


def test_bone_against_the_shaft_while_hooking_is_engagement_failed(proc: Procedure) -> None:
    """Beyond what the hook's stop at the edge explains (``edge_stop.hook_feed_limit_n``)."""
    to_engagement(proc)
    t = fail_a_raise(proc, spin_up_on(proc, -ON_DURA_N - 0.1))
    proc.step(engaged_inputs(t + 0.01, vertical_n=-0.4, path=at(DEPTH_MM)))
    limit = hook_feed_limit_n(PROFILE.forces.feed_desired_n)
    with pytest.raises(ProcedureError) as info:
        proc.step(engaged_inputs(t + 0.02, vertical_n=-0.4, feed_n=-limit - 0.1, path=at(DEPTH_MM, 0.3)))
    assert info.value.code == "engagement_failed"
