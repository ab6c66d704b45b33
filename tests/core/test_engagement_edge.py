"""Engagement's hook meets the bone's edge, tick by tick (issue 15; ``cranifsm.procedure.edge_stop``).

The hook moves the foot forward under the burr hole's edge by ``HOOK_MM``; the real edge may be nearer.
At the edge the turning burr cuts: the feed reading passes ``WALL_N``. That is the premise of the hook,
not a fault: stop, back off ``BACK_OFF_MM``, raise (the foot is under the edge). Only a force beyond what
the stop at the edge explains (``hook_feed_limit_n``) is ``engagement_failed``.
"""

from __future__ import annotations

import pytest
from test_insertion_dura import at, fail_a_raise, spin_up_on
from test_procedure import DEPTH_MM, PROFILE, REPO, engaged_inputs, events, proc, to_engagement

from cranifsm.errors import ProcedureError
from cranifsm.procedure import Procedure
from cranifsm.procedure.edge_stop import (
    BACK_OFF_MM,
    CUT_LAG_S,
    EDGE_SPEED_MM_S,
    WALL_N,
    at_wall,
    back_off_bound_mm,
    hook_crawl_speed_mm_s,
    hook_feed_limit_n,
    hook_stop_bound_n,
)
from cranifsm.procedure.engagement_hook import FOOT_REACH_MM, HOOK_CLEAR_MM, HOOK_MM, ON_DURA_N
from cranifsm.procedure.insertion_dura import STOP_DELAY_S
from cranifsm.profiles import load_animal_profile

__all__ = ["events", "proc"]  # fixtures used by name

FEED_TABLE = PROFILE.forces.feed_desired_n
LIMIT_N = hook_feed_limit_n(FEED_TABLE)
CRAWL_MM_S = hook_crawl_speed_mm_s(FEED_TABLE)
ON_DURA = -0.4  # the foot's reading on the dura where the hook moves


def hooking_at_depth(proc: Procedure) -> float:
    """A raise from the dura met nothing; the hook is back down where it began. Returns the time."""
    to_engagement(proc)
    t = fail_a_raise(proc, spin_up_on(proc, -ON_DURA_N - 0.1))
    assert proc.stage == "hooking"
    proc.step(engaged_inputs(t + 0.01, vertical_n=ON_DURA, path=at(DEPTH_MM)))
    return t + 0.01


# ---------------------------------------------------------------- the derivation


def test_the_edge_threshold_is_above_everything_but_the_edge() -> None:
    """6 σ of the noisiest envelope sensor (0.08 N), its drift over 30 s since the tare (0.2 N/min)
    and the foot's drag on the dura (μ 0.4 of the 0.8 N insertion's stop leaves at most)."""
    noise_n = 6 * 0.08
    drift_n = 0.2 * 30.0 / 60.0
    drag_n = 0.4 * 0.8
    assert noise_n + drift_n + drag_n <= WALL_N < PROFILE.insertion.contact_limit_n
    assert not at_wall(-(noise_n + drift_n + drag_n) + 0.001)
    assert at_wall(-WALL_N)


@pytest.mark.parametrize("species", ["dog", "goat"])
def test_the_stop_at_the_crawl_speed_reads_under_the_hooks_limit(species: str) -> None:
    """At the profile's slowest V_ref the cut's target is its set-point there, twice it on a hard
    spot; over the stop's delay the lagged cut rises by delay/lag of it. That stays under milling's
    largest set-point, the hook's limit."""
    table = load_animal_profile(REPO / "profiles" / f"{species}.toml").forces.feed_desired_n
    slowest_v, slowest_f = min(table)
    assert hook_crawl_speed_mm_s(table) == slowest_v
    bound_n = WALL_N + STOP_DELAY_S / CUT_LAG_S * 2.0 * slowest_f
    assert hook_stop_bound_n(table) == pytest.approx(bound_n)
    assert bound_n < hook_feed_limit_n(table) == max(f for _, f in table)


def test_the_back_off_covers_the_stops_travel_at_either_speed() -> None:
    assert back_off_bound_mm(EDGE_SPEED_MM_S) <= BACK_OFF_MM
    assert back_off_bound_mm(CRAWL_MM_S) <= BACK_OFF_MM
    assert BACK_OFF_MM < FOOT_REACH_MM  # the foot stays under the edge


def test_the_fast_stretch_ends_before_the_edge_can_be_met() -> None:
    """The foot was short of the edge by more than its reach: the first stretch, with the stop's
    travel at the fast speed, stays short of it."""
    assert HOOK_CLEAR_MM + EDGE_SPEED_MM_S * STOP_DELAY_S < FOOT_REACH_MM < HOOK_MM


# ---------------------------------------------------------------- the hook meets the edge


def test_the_hook_meets_the_edge_stops_backs_off_raises_and_settles(proc: Procedure, events: list) -> None:
    t = hooking_at_depth(proc)
    fast = proc.step(engaged_inputs(t + 0.01, vertical_n=ON_DURA, path=at(DEPTH_MM, 0.1)))
    assert fast.feed_velocity_mm_s == pytest.approx(EDGE_SPEED_MM_S)
    crawl = proc.step(engaged_inputs(t + 0.02, vertical_n=ON_DURA, path=at(DEPTH_MM, HOOK_CLEAR_MM)))
    assert crawl.feed_velocity_mm_s == pytest.approx(CRAWL_MM_S)
    # Just above the threshold (the drag, the noise): on it goes.
    on = proc.step(
        engaged_inputs(t + 0.03, vertical_n=ON_DURA, feed_n=-WALL_N + 0.05, path=at(DEPTH_MM, 0.55))
    )
    assert on.feed_velocity_mm_s > 0.0 and proc.stage == "hooking"
    # The edge at 0.6 mm, short of HOOK_MM: stop and back off.
    edge_s = 0.6
    back = proc.step(
        engaged_inputs(t + 0.04, vertical_n=ON_DURA, feed_n=-WALL_N - 0.1, path=at(DEPTH_MM, edge_s))
    )
    assert proc.stage == "backing_off"
    assert back.feed_velocity_mm_s < 0.0 and back.vertical_velocity_mm_s == 0.0
    edge = [e for e in events if e[0] == "engagement_edge"]
    assert len(edge) == 1 and edge[0][2]["s_mm"] == pytest.approx(edge_s)
    # The stop's overshoot, well inside the limit, is no fault.
    proc.step(
        engaged_inputs(t + 0.05, vertical_n=ON_DURA, feed_n=-LIMIT_N + 0.5, path=at(DEPTH_MM, edge_s + 0.005))
    )
    assert proc.stage == "backing_off"
    proc.step(
        engaged_inputs(
            t + 0.06, vertical_n=ON_DURA, feed_n=-0.5, path=at(DEPTH_MM, edge_s - BACK_OFF_MM + 0.005)
        )
    )
    assert proc.stage == "backing_off"
    up = proc.step(engaged_inputs(t + 0.07, vertical_n=ON_DURA, path=at(DEPTH_MM, edge_s - BACK_OFF_MM)))
    assert proc.stage == "raising" and up.feed_velocity_mm_s == 0.0
    proc.step(engaged_inputs(t + 0.5, vertical_n=2.0, path=at(DEPTH_MM + 0.3, edge_s - BACK_OFF_MM)))
    assert proc.stage == "settling"


def test_a_force_beyond_what_the_edges_stop_explains_is_engagement_failed(proc: Procedure) -> None:
    t = hooking_at_depth(proc)
    proc.step(engaged_inputs(t + 0.01, vertical_n=ON_DURA, feed_n=-WALL_N - 0.1, path=at(DEPTH_MM, 0.6)))
    assert proc.stage == "backing_off"
    with pytest.raises(ProcedureError) as info:
        proc.step(engaged_inputs(t + 0.02, vertical_n=ON_DURA, feed_n=-LIMIT_N - 0.1, path=at(DEPTH_MM, 0.6)))
    assert info.value.code == "engagement_failed"
    assert f"±{LIMIT_N}" in info.value.detail


def test_bone_on_the_way_back_down_is_engagement_failed(proc: Procedure) -> None:
    """Before the hook moves along the feed nothing may touch the shaft: insertion's contact limit."""
    to_engagement(proc)
    t = fail_a_raise(proc, spin_up_on(proc, -ON_DURA_N - 0.1))
    limit = PROFILE.insertion.contact_limit_n
    with pytest.raises(ProcedureError) as info:
        proc.step(engaged_inputs(t + 0.01, vertical_n=0.0, feed_n=-limit - 0.1, path=at(DEPTH_MM + 1.0)))
    assert info.value.code == "engagement_failed"


def test_no_bone_after_the_edges_stop_is_engagement_failed(proc: Procedure) -> None:
    t = hooking_at_depth(proc)
    proc.step(engaged_inputs(t + 0.01, vertical_n=ON_DURA, feed_n=-WALL_N - 0.1, path=at(DEPTH_MM, 0.6)))
    proc.step(engaged_inputs(t + 0.02, vertical_n=ON_DURA, path=at(DEPTH_MM, 0.6 - BACK_OFF_MM)))
    assert proc.stage == "raising"
    with pytest.raises(ProcedureError) as info:
        fail_a_raise(proc, t + 0.02)
    assert info.value.code == "engagement_failed"
    assert "after a hook" in info.value.detail


def test_the_hooks_moves_extend_engagements_deadline_but_a_stall_still_times_out(proc: Procedure) -> None:
    """timeout_s counts one raise; the hook adds its own bounded moves and one more raise. A hook that
    never gets anywhere (the cutter does not move) still ends in engagement_failed."""
    t = hooking_at_depth(proc)
    timeout_s = PROFILE.engagement.timeout_s
    assert t - 12.0 < timeout_s
    proc.step(engaged_inputs(12.0 + timeout_s + 1.0, vertical_n=ON_DURA, path=at(DEPTH_MM, 0.2)))
    assert proc.stage == "hooking"  # past timeout_s, inside the hook's extension
    with pytest.raises(ProcedureError) as info:
        proc.step(engaged_inputs(12.0 + 3.0 * timeout_s, vertical_n=ON_DURA, path=at(DEPTH_MM, 0.2)))
    assert info.value.code == "engagement_failed"
    assert "for the probe and hook" in info.value.detail
