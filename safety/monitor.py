"""The safety monitor: pure logic, time and plain numbers in, a verdict out; no I/O, no clock reads.

It is the one place a fault is decided. It checks every tick's inputs (``check``) and takes the faults
found elsewhere (``report``: a phase's own fault, a controller that raised, a bug in the core, the
watchdog's trip), orders them by severity (``codes.SEVERITY``) and latches the most severe until
``acknowledge``. Its latch is the only one: the gate's mode and the procedure's fault records follow
its verdicts. A force limit is acted on in the tick whose sample shows the breach: the loop trips the
procedure and the command gate stops the motion before anything is written.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from safety import limits
from safety.codes import SEVERITY, FaultCode
from safety.frozen import frozen_samples_for
from safety.margins import Horizons, StoppingMargin
from safety.overrun import DEFAULT_GAP_LIMIT_S, gap_s
from safety.plausibility import ChannelAccuracy, ChannelCheck, dura_floor_mm
from safety.stale import is_stale, stale_limit_s
from safety.tracking import (
    ARM_TRACKING_LIMIT_MM,
    ARM_TRACKING_PERSIST_S,
    TrackingObserver,
    time_constant_range_s,
)

_STATED = ChannelAccuracy()
FROZEN_SAMPLES = frozen_samples_for(
    _STATED.ft_noise_n, _STATED.ft_resolution_n, 1.0 / _STATED.sample_period_s
)
"""A new sample repeating the previous one (all six channels identical) this many times in a row, i.e.
FROZEN_SAMPLES + 1 identical samples, is a frozen sensor: 540 at 200 Hz (2.7 s) for the stated
0.02 N noise on a 1/16 N grid. Derived in ``safety.frozen`` so that a live sensor half as noisy as
stated (0.01 N), at rest with its channels anywhere on the grid, reads as frozen less than once in
10⁴ runs (the former 271 came from squaring the chance of a run and did for about one run in a
hundred). ``MonitorConfig.frozen_samples`` None derives it from the config's own stated accuracy and
sample period."""


OVERRUN_PERIODS = 1.0
"""A tick that finishes later than this many periods after its deadline left the arm without a command
for a whole period (it held by itself): the tracking supervision restarts. Whether the gap is a fault
is ``MonitorConfig.loop_gap_limit_s`` (``safety.overrun``)."""

DEFAULT_ARM_TIME_CONSTANT_S = 0.02
"""The arm's nominal joint-velocity lag, for tracking supervision (``safety.tracking``: the healthy
band around it)."""


@dataclass(frozen=True, slots=True)
class MonitorConfig:
    feed_force_limit_n: float = limits.FEED_FORCE_LIMIT_N
    vertical_force_limit_n: float = limits.VERTICAL_FORCE_LIMIT_N
    vertical_travel_limit_mm: float = limits.VERTICAL_TRAVEL_LIMIT_MM
    vertical_descent_limit_mm: float = limits.VERTICAL_DESCENT_LIMIT_MM
    cut_vertical_fraction_max: float = limits.CUT_VERTICAL_FRACTION_MAX
    """The bound on the cut's vertical component per N of |feed force| (``limits.
    CUT_VERTICAL_FRACTION_MAX``): the vertical force limit holds for the sheath's contact floor
    ``vertical − this·|feed|``. Larger is tighter; below the hard bound it loosens and is rejected."""
    sensor_period_s: float = 0.005
    loop_period_s: float = 0.005
    spindle_at_speed_fraction: float = 0.95
    arm_time_constant_s: float = DEFAULT_ARM_TIME_CONSTANT_S
    arm_tracking_limit_mm: float = ARM_TRACKING_LIMIT_MM
    arm_tracking_persist_s: float = ARM_TRACKING_PERSIST_S
    frozen_samples: int | None = None
    """Repeats that make the sensor frozen; None: derived from ``channel_accuracy``'s stated F/T noise
    and resolution at ``sensor_period_s`` (``safety.frozen``)."""
    channel_accuracy: ChannelAccuracy = field(default_factory=ChannelAccuracy)
    """The F/T sensor's and the arm estimate's stated accuracies, for the cross-check."""
    surface_rise_mm: float = 0.5
    """How far the lower surface may rise above the entry's along the path (the profile's
    ``surface_range_mm`` high end), for the kinematic dura floor."""
    loop_gap_limit_s: float = DEFAULT_GAP_LIMIT_S
    """The longest gap between two commands that is not a ``loop_overrun`` (``safety.overrun``: from the
    feed force's margin, the feed-velocity limit and the bone's stiffness). Longer than a period."""

    def __post_init__(self) -> None:
        # Loosening first (an infinite limit loosens), then what comparisons cannot see (NaN).
        if self.feed_force_limit_n > limits.FEED_FORCE_LIMIT_N:
            raise ValueError(
                f"feed force limit {self.feed_force_limit_n} N loosens {limits.FEED_FORCE_LIMIT_N} N"
            )
        if self.vertical_force_limit_n < limits.VERTICAL_FORCE_LIMIT_N:
            raise ValueError(
                f"vertical force limit {self.vertical_force_limit_n} N loosens "
                f"{limits.VERTICAL_FORCE_LIMIT_N} N"
            )
        if self.vertical_travel_limit_mm > limits.VERTICAL_TRAVEL_LIMIT_MM:
            raise ValueError("vertical travel limit loosens the hard limit")
        if not self.cut_vertical_fraction_max >= limits.CUT_VERTICAL_FRACTION_MAX:  # NaN: rejected too
            raise ValueError(
                f"cut vertical fraction bound {self.cut_vertical_fraction_max} loosens "
                f"{limits.CUT_VERTICAL_FRACTION_MAX}"
            )
        if self.vertical_descent_limit_mm > limits.VERTICAL_DESCENT_LIMIT_MM:
            raise ValueError("vertical descent limit loosens the hard limit")
        for name in (
            "feed_force_limit_n",
            "vertical_force_limit_n",
            "vertical_travel_limit_mm",
            "vertical_descent_limit_mm",
            "cut_vertical_fraction_max",
            "sensor_period_s",
            "loop_period_s",
            "spindle_at_speed_fraction",
            "arm_time_constant_s",
            "arm_tracking_limit_mm",
            "arm_tracking_persist_s",
            "surface_rise_mm",
            "loop_gap_limit_s",
        ):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        for name in (
            "feed_force_limit_n",
            "vertical_travel_limit_mm",
            "sensor_period_s",
            "loop_period_s",
            "arm_time_constant_s",
            "arm_tracking_limit_mm",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive")
        if not self.loop_gap_limit_s > self.loop_period_s:
            raise ValueError("loop_gap_limit_s must be longer than the loop period (every tick would trip)")
        if not self.arm_tracking_persist_s >= 0.0:
            raise ValueError("arm_tracking_persist_s must be ≥ 0")
        if not self.surface_rise_mm >= 0.0:
            raise ValueError("surface_rise_mm must be ≥ 0")
        if not 0.0 < self.spindle_at_speed_fraction <= 1.0:
            raise ValueError("spindle_at_speed_fraction must be in (0, 1]")
        if not self.vertical_force_limit_n < 0.0:
            raise ValueError("vertical_force_limit_n must be negative")
        # None (derived) or an integer ≥ 1: no value switches the frozen-sensor check off.
        if self.frozen_samples is None:
            return
        if isinstance(self.frozen_samples, bool) or not isinstance(self.frozen_samples, int):
            raise ValueError(f"frozen_samples must be an integer, got {self.frozen_samples!r}")
        if self.frozen_samples < 1:
            raise ValueError(f"frozen_samples must be at least 1, got {self.frozen_samples}")


@dataclass(slots=True)
class MonitorInputs:
    """One tick's inputs as plain values. Built anew every tick and read only by ``check``, so not
    frozen: a frozen dataclass sets each of its 30 fields through ``object.__setattr__`` (measured
    here, loaded: 12.5 µs per build frozen, 3.5 µs not).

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
    tool_jacobian_m_per_rad: Sequence[Sequence[float]] | None = None
    """The tool tip's linear Jacobian rows (x, y, z; m per rad) at the measured joints, for tracking
    supervision in mm at the tool (None: ``safety.tracking.FALLBACK_LEVER_MM``)."""


@dataclass(frozen=True, slots=True)
class Trip:
    code: FaultCode
    detail: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Verdict:
    """``trips``: faults that showed in this check (or this report), most severe first. ``latched``:
    the code held until acknowledged (None when clear); when the monitor was clear it is
    ``trips[0].code``, and the other trips are further faults. ``stop``: motion must stop this tick."""

    trips: tuple[Trip, ...]
    latched: FaultCode | None

    @property
    def stop(self) -> bool:
        return self.latched is not None


CLEAR = Verdict((), None)


class SafetyMonitor:
    def __init__(self, config: MonitorConfig) -> None:
        self.config = config
        self._latched: FaultCode | None = None
        self._last_values: tuple[float, ...] = ()
        self._repeats = 0
        self._travel_reference_mm: float | None = None
        self._tracking = TrackingObserver(
            time_constant_range_s(config.arm_time_constant_s),
            config.arm_tracking_limit_mm,
            config.arm_tracking_persist_s,
        )
        self.channel_check = ChannelCheck(config.channel_accuracy)
        accuracy = config.channel_accuracy
        self.stale_limit_s = stale_limit_s(
            config.loop_gap_limit_s, accuracy.ft_latency_s, config.loop_period_s, config.sensor_period_s
        )
        """The newest sample's longest age that is not ``sensor_stale`` (``safety.stale``)."""
        self.frozen_samples = (
            config.frozen_samples
            if config.frozen_samples is not None
            else frozen_samples_for(
                accuracy.ft_noise_n, accuracy.ft_resolution_n, 1.0 / config.sensor_period_s
            )
        )
        """The repeats that make the sensor frozen in this run (``MonitorConfig.frozen_samples``)."""
        # The stopping horizons (safety.margins): the force limits trip on the force predicted over
        # them as well as on the sample.
        self.horizons = Horizons.of(
            config.channel_accuracy.ft_latency_s,
            config.sensor_period_s,
            config.loop_period_s,
            config.arm_time_constant_s,
        )
        self._margin = StoppingMargin(self.horizons, config.sensor_period_s)

    @property
    def latched(self) -> FaultCode | None:
        """The latched fault's code, None when clear."""
        return self._latched

    def acknowledge(self) -> None:
        """The operator acknowledged the latched fault; the next check starts clear."""
        self._latched = None
        self._tracking.reset()

    def report(
        self, code: FaultCode, detail: str, t_s: float, values: Mapping[str, float] | None = None
    ) -> Verdict:
        """A fault found outside the monitor's own checks: a phase's own fault (``ProcedureError``), a
        controller that raised (``controller_error``), a bug in the core (``internal_error``), the
        watchdog's trip (``loop_overrun``). Decided as a check's trips are: latched when the monitor is
        clear, otherwise a further fault. ``t_s`` is the loop time it was found at (recorded in the
        procedure's fault record, not here: the monitor holds no log). Returns the verdict."""
        del t_s  # part of the contract (time passed in); the decision does not depend on it
        return self._decide([Trip(FaultCode(code), detail, dict(values or {}))])

    def commanded(self, joint_velocities_rad_s: Sequence[float] | None) -> None:
        """The joint velocities the gate let through this tick (None: hold), for tracking supervision."""
        self._tracking.commanded(joint_velocities_rad_s)

    def check(self, i: MonitorInputs) -> Verdict:
        """Check one tick's inputs; the verdict's trips are the faults they show, most severe first."""
        return self._decide(self._find(i))

    def _decide(self, trips: list[Trip]) -> Verdict:
        """The one decision: order by severity, latch the most severe when clear."""
        if not trips:
            return CLEAR if self._latched is None else Verdict((), self._latched)
        trips.sort(key=lambda t: SEVERITY[t.code], reverse=True)
        if self._latched is None:
            self._latched = trips[0].code
        return Verdict(tuple(trips), self._latched)

    # ------------------------------------------------------------------ checks
    def _find(self, i: MonitorInputs) -> list[Trip]:
        found: list[Trip] = []
        if i.overrun_s > OVERRUN_PERIODS * self.config.loop_period_s:
            # Across an overrun gap the arm got no command and held by itself (its own command timeout):
            # no tracking verdict across it, or a healthy arm is blamed for the loop's lateness.
            self._tracking.reset()
        self._operator(i, found)
        self._sensor(i, found)
        self._arm(i, found)
        self._cutter(i, found)
        self._travel(i, found)
        self._plausibility(i, found)
        # A late tick is counted by the clock; only an unsafe gap is a fault (safety.overrun).
        gap = gap_s(i.overrun_s, self.config.loop_period_s)
        if gap > self.config.loop_gap_limit_s or not math.isfinite(i.overrun_s):
            found.append(
                Trip(
                    FaultCode.LOOP_OVERRUN,
                    f"tick finished {i.overrun_s * 1000:.1f} ms late: {gap * 1000:.1f} ms on one command, "
                    f"more than the {self.config.loop_gap_limit_s * 1000:.1f} ms limit",
                    {"overrun_s": i.overrun_s},
                )
            )
        if not math.isfinite(i.t_s):
            found.append(Trip(FaultCode.CONTROLLER_ERROR, "non-finite loop time"))
        return found

    def _operator(self, i: MonitorInputs, found: list[Trip]) -> None:
        if i.estop_pressed:
            found.append(Trip(FaultCode.ESTOP, "emergency stop pressed"))
        if not i.console_ok:
            found.append(Trip(FaultCode.ESTOP, "operator console lost: treated as an emergency stop"))
        if i.abort_requested:
            found.append(Trip(FaultCode.OPERATOR_ABORT, "operator abort"))

    def _sensor(self, i: MonitorInputs, found: list[Trip]) -> None:
        c = self.config
        values = i.sample_values
        finite = all(map(math.isfinite, values))
        if not finite or i.sample_overrange:
            what = "overrange" if i.sample_overrange else "non-finite"
            found.append(Trip(FaultCode.SENSOR_INVALID, f"force sample is {what}"))
        elif i.forces_tared:
            if not (math.isfinite(i.feed_force_n) and math.isfinite(i.vertical_force_n)):
                found.append(Trip(FaultCode.SENSOR_INVALID, "tared force is non-finite"))
            if abs(i.feed_force_n) > c.feed_force_limit_n:
                found.append(
                    Trip(
                        FaultCode.FEED_FORCE_LIMIT,
                        f"|feed force| {abs(i.feed_force_n):.2f} N > {c.feed_force_limit_n} N",
                        {"feed_force_n": i.feed_force_n},
                    )
                )
            # The limit is the dura's: it holds for the sheath's contact, which the sensor reads plus the
            # cut's vertical component (at most cut_vertical_fraction_max·|feed| up; limits.py).
            # A burr at rest has no cut component (limits.SPINDLE_TURNING_RPM); an unknown speed (NaN)
            # counts as turning.
            turning = not i.spindle_speed_rpm <= limits.SPINDLE_TURNING_RPM
            floor_n = limits.contact_floor_n(
                i.vertical_force_n,
                i.feed_force_n if turning else 0.0,
                c.cut_vertical_fraction_max,
                c.feed_force_limit_n,
            )
            # A floor below the limit only through the cut's margin, while the feed force itself is
            # over its limit and the vertical reading within its own: the feed is the cause, and its
            # reaction (stop the feed, back off) takes the cut's vertical component away with the cut,
            # so the feed's code is the one latched (the prediction follows the same rule).
            margin_only = i.vertical_force_n >= c.vertical_force_limit_n and abs(i.feed_force_n) > (
                c.feed_force_limit_n
            )
            if floor_n < c.vertical_force_limit_n and not margin_only:
                found.append(
                    Trip(
                        FaultCode.VERTICAL_FORCE_LIMIT,
                        f"vertical force {i.vertical_force_n:.2f} N (sheath contact ≥ {floor_n:.2f} N at "
                        f"|feed| {abs(i.feed_force_n):.2f} N) < {c.vertical_force_limit_n} N",
                        {"vertical_force_n": i.vertical_force_n, "contact_floor_n": floor_n},
                    )
                )
            self._predicted(i, found, floor_n, margin_only)
        else:
            self._margin.reset()
        if is_stale(i.sample_age_s, self.stale_limit_s, bool(values)):
            found.append(
                Trip(
                    FaultCode.SENSOR_STALE,
                    f"no new force sample for {i.sample_age_s * 1000:.1f} ms "
                    f"(limit {self.stale_limit_s * 1000:.1f} ms)",
                    {"sample_age_s": i.sample_age_s},
                )
            )
        if i.sample_new and values:
            self._repeats = self._repeats + 1 if values == self._last_values else 0
            self._last_values = values
            if self._repeats >= self.frozen_samples:
                found.append(
                    Trip(
                        FaultCode.SENSOR_STALE,
                        f"force sample frozen: {self._repeats + 1} identical samples in a row",
                    )
                )

    def _predicted(self, i: MonitorInputs, found: list[Trip], floor_n: float, margin_only: bool) -> None:
        """The stopping margin (``safety.margins``): a force limit trips on the force predicted over the
        stopping horizon too, while the sample itself is still within it. The vertical prediction is of
        the sheath's contact floor ``floor_n`` (the quantity the vertical limit holds for); like the
        sampled floor it does not trip while ``margin_only`` (the feed itself is over its limit, so the
        floor's fall is the cut's margin growing with it: a −40 N feed spike moves the floor by up to
        0.3 × 30 N in one sample, which the clamped vertical rate extrapolates past the limit)."""
        c = self.config
        p = self._margin.prediction
        if i.sample_new:
            p = self._margin.add(i.t_s, i.feed_force_n, floor_n)
        h = self.horizons
        if abs(i.feed_force_n) <= c.feed_force_limit_n and p.feed_magnitude_n > c.feed_force_limit_n:
            found.append(
                Trip(
                    FaultCode.FEED_FORCE_LIMIT,
                    f"|feed force| predicted {p.feed_magnitude_n:.2f} N > {c.feed_force_limit_n} N within "
                    f"{h.feed_s * 1000:.0f} ms (sample {i.feed_force_n:+.2f} N, rising "
                    f"{p.feed_magnitude_rate_n_s:.0f} N/s)",
                    {"feed_force_n": i.feed_force_n, "predicted_abs_feed_force_n": p.feed_magnitude_n},
                )
            )
        if (
            not margin_only
            and floor_n >= c.vertical_force_limit_n
            and p.vertical_n < c.vertical_force_limit_n
        ):
            found.append(
                Trip(
                    FaultCode.VERTICAL_FORCE_LIMIT,
                    f"sheath contact predicted ≥ {p.vertical_n:.2f} N < {c.vertical_force_limit_n} N within "
                    f"{h.vertical_s * 1000:.0f} ms (sample {i.vertical_force_n:+.2f} N, "
                    f"{p.vertical_rate_n_s:+.0f} N/s)",
                    {"vertical_force_n": i.vertical_force_n, "predicted_vertical_force_n": p.vertical_n},
                )
            )

    def _arm(self, i: MonitorInputs, found: list[Trip]) -> None:
        if not i.arm_comm_ok:
            found.append(Trip(FaultCode.ARM_COMM_LOST, "arm does not answer"))
            self._tracking.reset()
            return
        if i.arm_fault:
            found.append(Trip(FaultCode.ARM_FAULT, "arm controller reports a fault"))
        positions, velocities = i.joint_positions_rad, i.joint_velocities_rad_s
        if positions is not None and velocities is not None:
            if not (all(map(math.isfinite, positions)) and all(map(math.isfinite, velocities))):
                found.append(Trip(FaultCode.ARM_FAULT, "arm reports a non-finite joint state"))
                self._tracking.reset()
                return
            if not self._tracking.accepts(positions, velocities):
                found.append(Trip(FaultCode.ARM_FAULT, "joint state does not match the commanded joints"))
                self._tracking.reset()
                return
            seen = self._tracking.check(i.t_s, positions, velocities, i.tool_jacobian_m_per_rad)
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

    def _cutter(self, i: MonitorInputs, found: list[Trip]) -> None:
        c = self.config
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

    def _plausibility(self, i: MonitorInputs, found: list[Trip]) -> None:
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

    def _travel(self, i: MonitorInputs, found: list[Trip]) -> None:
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
