"""Engagement: start the spindle (once the supervisor holds the pedal), rise until the sheath touches
the skull's lower surface (if a raise of ``engagement.max_raise_mm`` finds none, probe once below the
insertion depth for a real surface lower than planned, then rise again:
``cranifsm.procedure.engagement_probe``), then let the vertical force controller alone settle the
vertical force at its set-point, the feed stopped. Settled: the filtered vertical force has stayed
within the settle band for ``engagement.settle_s`` (``cranifsm.procedure.engagement_settle``: the
filter, and the band judged against the sensor's noise measured at the tare)."""

from __future__ import annotations

import math

from cranifsm.errors import ProcedureError
from cranifsm.procedure.edge_stop import (
    BACK_OFF_MM,
    EDGE_SPEED_MM_S,
    at_wall,
    hook_crawl_speed_mm_s,
    hook_feed_limit_n,
)
from cranifsm.procedure.engagement_hook import COAST_S, HOOK_CLEAR_MM, HOOK_MM
from cranifsm.procedure.engagement_probe import PROBE_LOWEST_MM, probe_bottom_mm, probe_done
from cranifsm.procedure.io import Command
from cranifsm.procedure.machine import ProcedureModel
from cranifsm.vocabulary import Stage
from drivers.types import CutterCommand
from safety.codes import FaultCode


def enter(p: ProcedureModel) -> None:
    e = p.profile.engagement
    p._spindle = CutterCommand(enabled=True, spindle_speed_rpm=e.spindle_speed_rpm)
    p._settled_since_s = None
    p._engagement_probed = False
    p._engagement_hooked = False
    p._raise_on_dura = False
    p._hook_from_s_mm = math.nan
    p._hook_wall_s_mm = math.nan
    p._engagement_extension_s = 0.0
    p._spin_up_mean.reset()
    p._settle_filter.reset()
    p.controller.reset(p._t_s)
    p._set_stage(Stage.SPIN_UP)


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None
    e = p.profile.engagement
    elapsed = p._t_s - p._state_entered_s
    # timeout_s is for the spin-up, one raise and the settle; a probe and a hook each add their own
    # bounded moves and one more raise (``_extend_deadline``).
    if elapsed > e.timeout_s + p._engagement_extension_s:
        extension = (
            f" + {p._engagement_extension_s:.1f} s for the probe and hook"
            if p._engagement_extension_s
            else ""
        )
        raise ProcedureError(
            FaultCode.ENGAGEMENT_FAILED, f"not engaged within {e.timeout_s} s{extension} (stage {p._stage})"
        )
    if p._stage == Stage.SPIN_UP:
        if not p.pedal_held():
            if elapsed > e.pedal_timeout_s:
                raise ProcedureError(FaultCode.PEDAL_RELEASED, f"pedal not held within {e.pedal_timeout_s} s")
            return p._velocity(0.0, 0.0)
        if i.new_sample and elapsed >= COAST_S and math.isfinite(i.vertical_force_n):
            p._spin_up_mean.add(i.vertical_force_n)
        if p.spindle_at_speed():
            path = p._path()
            p._raise_start_height_mm = path.height_mm if path is not None else 0.0
            p._raise_on_dura = p._spin_up_mean.on_dura()
            p._set_stage(Stage.RAISING)
        elif p._t_s - p._stage_entered_s > e.spindle_timeout_s:
            raise ProcedureError(
                FaultCode.SPINDLE_FAULT, f"spindle not at speed within {e.spindle_timeout_s} s"
            )
        return p._velocity(0.0, 0.0)
    if p._stage == Stage.RAISING:
        if i.vertical_force_n >= e.contact_fraction * p.setpoints.vertical_n:
            path = p._path()
            if path is not None and not math.isfinite(p.contact_height_mm):
                p.contact_height_mm = path.height_mm
                p._emit("sheath_contact", p._t_s, {"height_mm": path.height_mm})
            p._set_stage(Stage.SETTLING)
        else:
            path = p._path()
            raised = (path.height_mm if path is not None else 0.0) - p._raise_start_height_mm
            if raised > e.max_raise_mm:
                if p._raise_on_dura and not p._engagement_hooked:
                    # The foot was under the real lower surface and met no bone: short of the edge.
                    p._engagement_hooked = True
                    p._hook_from_s_mm = math.nan
                    _extend_deadline(p, raised / e.raise_speed_mm_s + _hook_forward_s(p))
                    p._emit("engagement_hook", p._t_s, {"height_mm": path.height_mm if path else 0.0})
                    p._set_stage(Stage.HOOKING)
                    return p._velocity(0.0, 0.0)
                bottom = probe_bottom_mm(p.profile.insertion_below_surface_mm)
                if p._engagement_probed or p._engagement_hooked or bottom is None:
                    probed = ""
                    if p._engagement_probed:
                        probed = f", after probing {PROBE_LOWEST_MM:.2f} mm below the plan"
                    if p._engagement_hooked:
                        probed += f", after a hook of {HOOK_MM:.2f} mm forward"
                    raise ProcedureError(
                        FaultCode.ENGAGEMENT_FAILED,
                        f"no sheath contact after rising {raised:.2f} mm (limit {e.max_raise_mm} mm){probed}",
                    )
                p._engagement_probed = True
                height = path.height_mm if path is not None else 0.0
                _extend_deadline(p, (height - bottom) / e.raise_speed_mm_s)
                p._emit("engagement_probe", p._t_s, {"height_mm": path.height_mm if path else 0.0})
                p._set_stage(Stage.PROBING)
                return p._velocity(0.0, 0.0)
            return p._velocity(0.0, e.raise_speed_mm_s)
    if p._stage == Stage.PROBING:
        path = p._path()
        height = path.height_mm if path is not None else 0.0
        bottom = probe_bottom_mm(p.profile.insertion_below_surface_mm)
        if bottom is None or probe_done(height, bottom, i.vertical_force_n):
            p._raise_start_height_mm = height
            p._raise_on_dura = bottom is not None and height > bottom  # stopped on the dura's reading
            p._set_stage(Stage.RAISING)
            return p._velocity(0.0, 0.0)
        return p._velocity(0.0, -e.raise_speed_mm_s)
    if p._stage in (Stage.HOOKING, Stage.BACKING_OFF):
        return _hook(p)
    # settling: the vertical force controller alone, feed stopped
    vz = p.controller.engage(p._t_s, i.vertical_force_n)
    if i.new_sample and math.isfinite(i.vertical_force_n):
        settle = p._settle_filter
        filtered_n = settle.update(p._t_s, i.vertical_force_n)
        profile_band_n = e.settle_band_pct / 100.0 * p.setpoints.vertical_n
        band_n = settle.band_n(profile_band_n, p.tare.noise_fz_n)
        live = settle.unchanged_s(p._t_s) < e.settle_s
        if live and abs(filtered_n - p.setpoints.vertical_n) <= band_n:
            if p._settled_since_s is None:
                p._settled_since_s = p._t_s
        else:
            p._settled_since_s = None
    return p._velocity(0.0, vz)


def _hook(p: ProcedureModel) -> Command:
    """Back down to where the failed raise began (the foot on the dura there), then forward along the
    feed by ``HOOK_MM``, or until the feed reading shows the bone's edge (``edge_stop``: stop, back off
    ``BACK_OFF_MM``), then raise again (``engagement_hook``)."""
    i = p._in
    assert i is not None
    e = p.profile.engagement
    along_feed = math.isfinite(p._hook_from_s_mm)
    # Back down, nothing may touch the shaft; along the feed, the burr may meet the edge and push on it
    # up to what the edge's stop explains.
    feed_desired = p.profile.forces.feed_desired_n
    limit = hook_feed_limit_n(feed_desired) if along_feed else p.profile.insertion.contact_limit_n
    if abs(i.feed_force_n) > limit:
        doing = "hooking under the edge" if along_feed else "descending to hook"
        raise ProcedureError(
            FaultCode.ENGAGEMENT_FAILED,
            f"feed force {i.feed_force_n:+.2f} N beyond ±{limit} N while {doing}",
        )
    path = p._path()
    if path is None:
        return p._velocity(0.0, 0.0)
    if not along_feed:
        if path.height_mm > p._raise_start_height_mm:
            return p._velocity(0.0, -e.raise_speed_mm_s)
        p._hook_from_s_mm = path.s_mm
    crawl = min(hook_crawl_speed_mm_s(feed_desired), p.profile.limits.feed_velocity_limit_mm_s)
    hooked_mm = path.s_mm - p._hook_from_s_mm
    speed = (
        min(EDGE_SPEED_MM_S, p.profile.limits.feed_velocity_limit_mm_s)
        if hooked_mm < HOOK_CLEAR_MM
        else crawl
    )
    if p._stage == Stage.HOOKING:
        if at_wall(i.feed_force_n):
            p._hook_wall_s_mm = path.s_mm
            p._emit("engagement_edge", p._t_s, {"s_mm": path.s_mm, "feed_n": i.feed_force_n})
            p._set_stage(Stage.BACKING_OFF)
        elif hooked_mm < HOOK_MM:
            return p._velocity(speed, 0.0)
    if p._stage == Stage.BACKING_OFF and path.s_mm > p._hook_wall_s_mm - BACK_OFF_MM:
        return p._velocity(-crawl, 0.0)
    p._raise_start_height_mm = path.height_mm
    p._raise_on_dura = False
    p._set_stage(Stage.RAISING)
    return p._velocity(0.0, 0.0)


def _hook_forward_s(p: ProcedureModel) -> float:
    """The longest the hook's moves along the feed take: its first stretch fast, the rest and the
    back-off at the crawl speed."""
    feed_desired = p.profile.forces.feed_desired_n
    fast = min(EDGE_SPEED_MM_S, p.profile.limits.feed_velocity_limit_mm_s)
    crawl = min(hook_crawl_speed_mm_s(feed_desired), p.profile.limits.feed_velocity_limit_mm_s)
    return HOOK_CLEAR_MM / fast + (HOOK_MM - HOOK_CLEAR_MM + BACK_OFF_MM) / crawl


def _extend_deadline(p: ProcedureModel, move_s: float) -> None:
    """A probe or a hook starts: engagement's deadline grows by its move and one more raise."""
    e = p.profile.engagement
    p._engagement_extension_s += move_s + e.max_raise_mm / e.raise_speed_mm_s
