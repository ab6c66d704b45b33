"""Property tests of the safety layer (hypothesis): for any inputs, including NaN, infinities, huge and
subnormal floats and any booleans, the gate never lets anything out of bounds or non-finite through,
a latched fault never clears without ``acknowledge()``, and the monitor never raises.

Imports only ``safety``, numpy and hypothesis. Joint vectors keep one length (7) within a run: a joint
state of the wrong length makes the monitor raise, a known bug pinned in ``test_safety_monitor.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from safety_unit_rig import DOF, HEALTHY, SETPOINT_RPM, codes, sample

from safety import limits
from safety.codes import SEVERITY, FaultCode
from safety.gate import CommandGate, GateMode, GateResult
from safety.margins import MAX_VERTICAL_RATE_N_S
from safety.monitor import MonitorConfig, MonitorInputs, SafetyMonitor

CAP = limits.JOINT_VELOCITY_LIMIT_RAD_S
FEED_CAP = limits.FEED_VELOCITY_LIMIT_MM_S
THRESHOLD = limits.FEED_FORCE_LIMIT_N
VERTICAL_WITHIN_MARGIN_N = (
    limits.VERTICAL_FORCE_LIMIT_N
    + MAX_VERTICAL_RATE_N_S * SafetyMonitor(MonitorConfig()).horizons.vertical_s
    + 1e-9
)
"""The lowest vertical force no stopping margin trips on: the limit plus the clamped rate over H."""

ROUNDING = 1e-12
"""Relative slack for the caps: uniform scaling rounds (by an ulp, or a few when the factor is
subnormal); the strict bound is pinned as a known bug in ``test_safety_gate.py``."""

PROPERTY = settings(
    max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)
SEQUENCES = settings(
    max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)

EDGES = [0.0, -0.0, 1.0, -1.0, CAP, -CAP, FEED_CAP, -FEED_CAP, THRESHOLD, -THRESHOLD, 1e308, -1e308]
wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),  # NaN, ±inf, huge, subnormal
    st.sampled_from([math.nan, math.inf, -math.inf, *EDGES, *(math.nextafter(e, math.inf) for e in EDGES)]),
    st.floats(min_value=-3.0, max_value=3.0),
)
"""Any float, weighted toward the interesting ones."""

joint_vectors = st.one_of(st.none(), arrays(np.float64, st.integers(1, 8), elements=wild))
gate_caps = st.tuples(
    st.floats(min_value=1e-6, max_value=CAP),
    st.floats(min_value=1e-6, max_value=FEED_CAP),
    st.floats(min_value=1e-3, max_value=THRESHOLD),
)


@dataclass
class GateCall:
    mode: GateMode
    joint_velocities_rad_s: np.ndarray | None
    feed_velocity_mm_s: float
    spindle_enabled: bool
    spindle_speed_rpm: float
    feed_force_n: float

    def run(self, gate: CommandGate) -> GateResult:
        return gate.apply(**vars(self))


gate_calls = st.builds(
    GateCall,
    mode=st.sampled_from(GateMode),
    joint_velocities_rad_s=joint_vectors,
    feed_velocity_mm_s=wild,
    spindle_enabled=st.booleans(),
    spindle_speed_rpm=st.one_of(wild, st.floats(min_value=0.0, max_value=100_000.0)),
    feed_force_n=wild,
)


# ---------------------------------------------------------------------- the gate
@PROPERTY
@given(caps=gate_caps, call=gate_calls)
def test_gate_output_is_finite_and_within_every_cap(caps: tuple[float, float, float], call: GateCall) -> None:
    joint_cap, feed_cap, threshold = caps
    gate = CommandGate(joint_cap, feed_cap, threshold)
    result = call.run(gate)
    out = result.joint_velocities_rad_s
    commanded = call.joint_velocities_rad_s

    # (b) nothing non-finite leaves the gate
    assert math.isfinite(result.spindle_speed_rpm) and result.spindle_speed_rpm >= 0.0
    if out is None:
        return
    assert commanded is not None and out.shape == commanded.shape
    assert bool(np.all(np.isfinite(out)))
    assert not result.vetoed

    # (a) joint cap; direction kept (uniform scaling by a factor in (0, 1])
    assert float(np.max(np.abs(out))) <= joint_cap * (1.0 + ROUNDING)
    assert bool(np.all(out * commanded >= 0.0))
    assert bool(np.all(np.abs(out) <= np.abs(commanded)))

    # (a) a feed intent beyond the feed cap never passes unscaled
    feed = abs(call.feed_velocity_mm_s)
    if feed > feed_cap:
        assert result.clamped
        k = int(np.argmax(np.abs(commanded)))
        if abs(out[k]) > 1e-290:  # the factor is readable from the largest joint (not underflowed)
            factor = abs(out[k]) / abs(commanded[k])
            assert feed * factor <= feed_cap * (1.0 + 1e-9)

    # eq. (16), and the modes. A NaN feed force passes the motion: a known bug, pinned in
    # test_safety_gate.py::test_nan_feed_force_stops_the_motion, so this asserts only the rest.
    assert not abs(call.feed_force_n) > threshold
    assert call.mode is not GateMode.LATCHED
    if call.mode is GateMode.SAFE_RETRACTION:
        assert call.feed_velocity_mm_s <= 0.0
        assert result.spindle_enabled is False and result.spindle_speed_rpm == 0.0


@PROPERTY
@given(caps=gate_caps, call=gate_calls)
def test_latched_gate_never_lets_motion_or_the_spindle_through(
    caps: tuple[float, float, float], call: GateCall
) -> None:
    call.mode = GateMode.LATCHED
    result = call.run(CommandGate(*caps))
    assert result.joint_velocities_rad_s is None
    assert result.spindle_enabled is False
    assert result.spindle_speed_rpm == 0.0
    assert result.vetoed


@PROPERTY
@given(
    joints=arrays(np.float64, st.integers(1, 8), elements=st.floats(min_value=-CAP, max_value=CAP)),
    feed=st.floats(min_value=-FEED_CAP, max_value=FEED_CAP),
    force=st.floats(min_value=-THRESHOLD, max_value=THRESHOLD),
    rpm=st.floats(min_value=0.0, max_value=100_000.0),
    enabled=st.booleans(),
)
def test_gate_passes_any_command_within_the_limits_unchanged(
    joints: np.ndarray, feed: float, force: float, rpm: float, enabled: bool
) -> None:
    """The gate is not a stop-everything filter: within the caps it changes nothing."""
    result = CommandGate().apply(
        mode=GateMode.NORMAL,
        joint_velocities_rad_s=joints,
        feed_velocity_mm_s=feed,
        spindle_enabled=enabled,
        spindle_speed_rpm=rpm,
        feed_force_n=force,
    )
    assert result.joint_velocities_rad_s is not None
    np.testing.assert_array_equal(result.joint_velocities_rad_s, joints)
    assert (result.spindle_enabled, result.spindle_speed_rpm) == (enabled, rpm)
    assert not result.vetoed and not result.clamped


# ---------------------------------------------------------------------- the monitor
def seven(values: st.SearchStrategy[float]) -> st.SearchStrategy[list[float]]:
    return st.lists(values, min_size=DOF, max_size=DOF)


FIELDS: dict[str, st.SearchStrategy[Any]] = {
    "t_s": wild,
    "forces_tared": st.booleans(),
    "feed_force_n": wild,
    "vertical_force_n": wild,
    "sample_new": st.booleans(),
    "sample_values": st.one_of(st.just(()), st.tuples(*[wild] * 6)),
    "sample_age_s": wild,
    "sample_overrange": st.booleans(),
    "arm_comm_ok": st.booleans(),
    "arm_fault": st.booleans(),
    "joint_positions_rad": st.one_of(st.none(), seven(wild)),
    "joint_velocities_rad_s": st.one_of(st.none(), seven(wild)),
    "cutter_comm_ok": st.booleans(),
    "cutter_fault": st.booleans(),
    "spindle_required": st.booleans(),
    "spindle_speed_rpm": wild,
    "spindle_setpoint_rpm": wild,
    "pedal_required": st.booleans(),
    "pedal_held": st.booleans(),
    "console_ok": st.booleans(),
    "estop_pressed": st.booleans(),
    "abort_requested": st.booleans(),
    "cutter_height_mm": wild,
    "travel_check_active": st.booleans(),
    "overrun_s": wild,
}
"""Every ``MonitorInputs`` field: anything of its type."""

wild_inputs = st.builds(MonitorInputs, **FIELDS)


@st.composite
def healthy_ticks(draw: st.DrawFn) -> MonitorInputs:
    """A healthy tick with one or two fields anything: most ticks are clear, some trip."""
    n = draw(st.integers(0, 10_000))
    fields = {**HEALTHY, "sample_values": sample(n)}
    for name in draw(st.lists(st.sampled_from(sorted(HEALTHY)), max_size=2)):
        fields[name] = draw(FIELDS[name])
    return MonitorInputs(t_s=draw(st.floats(min_value=0.0, max_value=1e4)), **fields)


@dataclass(frozen=True)
class Check:
    inputs: MonitorInputs


@dataclass(frozen=True)
class Commanded:
    joint_velocities_rad_s: list[float] | None


@dataclass(frozen=True)
class Latch:
    code: str


steps = st.one_of(
    st.builds(Check, st.one_of(wild_inputs, healthy_ticks(), healthy_ticks())),
    st.builds(Commanded, st.one_of(st.none(), seven(wild))),
    st.builds(Latch, st.sampled_from([c.value for c in FaultCode])),
)
sequences = st.lists(steps, min_size=1, max_size=40)


def assert_trips_ordered(trips: list[str]) -> None:
    severities = [SEVERITY[c] for c in trips]
    assert severities == sorted(severities, reverse=True)


@SEQUENCES
@given(sequence=sequences)
def test_latched_fault_never_clears_or_changes_without_acknowledge(sequence: list[Any]) -> None:
    """(c) and (d): whatever follows, the first latched code stays; check() never raises."""
    monitor = SafetyMonitor(MonitorConfig())
    latched: str | None = None
    for step in sequence:
        if isinstance(step, Commanded):
            monitor.commanded(step.joint_velocities_rad_s)
        elif isinstance(step, Latch):
            monitor.report(step.code, "reported", 0.0)
            latched = latched or step.code
        else:
            verdict = monitor.check(step.inputs)
            assert_trips_ordered(codes(verdict))
            if latched is None and verdict.trips:
                latched = verdict.trips[0].code
            assert verdict.latched == latched
            assert verdict.stop == (latched is not None)
        assert monitor.latched == latched


@SEQUENCES
@given(sequence=sequences, acknowledge_at=st.sets(st.integers(0, 39)))
def test_acknowledge_is_the_only_way_out_of_a_latch(sequence: list[Any], acknowledge_at: set[int]) -> None:
    monitor = SafetyMonitor(MonitorConfig())
    latched: str | None = None
    for index, step in enumerate(sequence):
        if index in acknowledge_at:
            monitor.acknowledge()
            latched = None
            assert monitor.latched is None
        if isinstance(step, Commanded):
            monitor.commanded(step.joint_velocities_rad_s)
        elif isinstance(step, Latch):
            monitor.report(step.code, "reported", 0.0)
            latched = latched or step.code
        else:
            verdict = monitor.check(step.inputs)
            if latched is None and verdict.trips:
                latched = verdict.trips[0].code
            assert verdict.latched == latched == monitor.latched


@SEQUENCES
@given(sequence=sequences)
def test_a_force_breach_stops_motion_in_the_tick_whose_sample_shows_it(sequence: list[Any]) -> None:
    """Monitor and gate wired as the loop wires them: a tick whose tared, finite, in-range sample shows
    a force beyond a limit lets no motion and no spindle through, and neither does any later tick."""
    config = MonitorConfig()
    monitor = SafetyMonitor(config)
    gate = CommandGate()
    for step in sequence:
        if not isinstance(step, Check):
            continue
        i = step.inputs
        verdict = monitor.check(i)
        valid = (
            i.forces_tared
            and all(math.isfinite(v) for v in i.sample_values)
            and not i.sample_overrange
            and math.isfinite(i.feed_force_n)
            and math.isfinite(i.vertical_force_n)
        )
        breach = (
            abs(i.feed_force_n) > config.feed_force_limit_n
            or i.vertical_force_n < config.vertical_force_limit_n
        )
        if valid and breach:
            assert verdict.stop
            assert {FaultCode.FEED_FORCE_LIMIT, FaultCode.VERTICAL_FORCE_LIMIT} & set(codes(verdict))
        mode = GateMode.LATCHED if monitor.latched is not None else GateMode.NORMAL
        result = gate.apply(
            mode=mode,
            joint_velocities_rad_s=np.full(DOF, 0.1),
            feed_velocity_mm_s=0.1,
            spindle_enabled=True,
            spindle_speed_rpm=SETPOINT_RPM,
            feed_force_n=i.feed_force_n if i.forces_tared else 0.0,
        )
        monitor.commanded(
            None if result.joint_velocities_rad_s is None else result.joint_velocities_rad_s.tolist()
        )
        if monitor.latched is not None:
            assert result.joint_velocities_rad_s is None and not result.spindle_enabled


@SEQUENCES
@given(
    ticks=st.lists(
        st.tuples(
            # feed force: a step toward the limit, as a fraction of what the stopping margin allows
            st.floats(min_value=-1.0, max_value=1.0),
            # vertical force: within the limit less the most the margin adds (its rate is clamped)
            st.floats(min_value=VERTICAL_WITHIN_MARGIN_N, max_value=25.0),
            st.floats(min_value=0.95, max_value=1.2),  # spindle speed / set-point
            st.floats(
                min_value=-1.5, max_value=3.0
            ),  # height from the first active tick (descent limit 1.5 mm)
            st.floats(min_value=0.0, max_value=0.005),  # overrun
            st.integers(0, 3),  # periods since the last sample
            seven(st.floats(min_value=-3.0, max_value=3.0)),  # joint positions (holding)
        ),
        min_size=1,
        max_size=60,
    )
)
def test_in_limit_inputs_never_trip(ticks: list[tuple[Any, ...]]) -> None:
    """No false trips: anything within every limit (the arm holding) leaves the monitor clear. Within
    the force limits means the stopping margin's too (``safety.margins``): the feed force moves toward
    its limit by at most headroom·T/(T + H) per sample (so that |F| + rise·H/T stays within it), and
    the vertical force stays the clamped rate's most over H above its limit."""
    monitor = SafetyMonitor(MonitorConfig())
    horizon_s = monitor.horizons.feed_s
    feed = 0.0
    for n, (step, vertical, speed, height, overrun, periods, joints) in enumerate(ticks):
        headroom = THRESHOLD - abs(feed)
        feed = -max(0.0, abs(feed) + step * 0.99 * headroom * 0.005 / (0.005 + horizon_s))
        inputs = MonitorInputs(
            **{
                **HEALTHY,
                "t_s": n * 0.005,
                "feed_force_n": feed,
                # ``vertical`` is the sheath's contact floor: the reading adds the most the cut's
                # component may push up (safety.limits.contact_floor_n), so the floor is within.
                "vertical_force_n": vertical + limits.CUT_VERTICAL_FRACTION_MAX * abs(feed),
                "sample_values": sample(n),
                "sample_age_s": periods * 0.005,
                "spindle_speed_rpm": max(speed * SETPOINT_RPM, 0.95 * SETPOINT_RPM),
                "cutter_height_mm": height if n else 0.0,
                "overrun_s": overrun,
                "joint_positions_rad": joints,
            }
        )
        verdict = monitor.check(inputs)
        assert verdict.latched is None and not verdict.trips, verdict
        monitor.commanded(None)


def test_the_strategies_reach_both_clear_ticks_and_trips() -> None:
    """Guard against vacuous properties: the healthy-tick strategy gives clear ticks and trips."""
    seen = {"clear": False, "trip": False}

    @settings(max_examples=200, deadline=None, database=None)
    @given(inputs=healthy_ticks())
    def probe(inputs: MonitorInputs) -> None:
        verdict = SafetyMonitor(MonitorConfig()).check(inputs)
        seen["trip" if verdict.trips else "clear"] = True

    probe()
    assert seen == {"clear": True, "trip": True}
