"""The tare check: tare the force sensor at rest, then check what the procedure relies on.

1. The arm holds; the tare is the mean of ``tare_samples`` new samples per force axis (Fx, Fy, Fz; the
   procedure's ``ForceTare`` takes the same mean of Fx and Fz, at rest on the approach pose).
2. Over the next ``check_samples`` new samples, tared by that mean, it checks:
   - ``at_rest``: every joint slower than ``ARM_AT_REST_RAD_S`` before and after (a tare in motion lies);
   - ``valid``: no read errors, every sample finite and none overrange;
   - ``residual_offset``: |mean| of each tared axis ≤ ``max_offset_n`` (a drifting or settling sensor);
   - ``noise``: the standard deviation of each axis ≤ ``max_noise_n``;
   - ``sample_rate``: the arrival rate within ``RATE_TOLERANCE_FRACTION`` of the sensor's nominal rate;
   - ``staleness``: no gap between new samples longer than the safety monitor's staleness bound
     (``sampling.staleness_limit_s``: 20 ms at 200 Hz with a 5 ms latency).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cranifsm.operator.checks import Check
from cranifsm.operator.pacing import DeviceClock
from cranifsm.operator.sampling import DEFAULT_SENSOR_LATENCY_S, SampleWindow, collect, staleness_limit_s
from cranifsm.procedure.machine import ARM_AT_REST_RAD_S
from drivers.errors import DriverError
from safety.stale import StaleLimitError

TARE_SAMPLES = 200
"""1 s at 200 Hz: five times the procedure's tare (40), for a steadier reference."""
CHECK_SAMPLES = 400
MAX_RESIDUAL_OFFSET_N = 0.05
"""A tared axis whose mean moves more than this within seconds is drifting or still settling (the
procedure's vertical set-point is 2 N: 0.05 N is 2.5 %)."""
MAX_NOISE_N = 0.10
"""Per-axis standard deviation at rest (an ATI Mini45-class sensor: about 0.02 N plus 1/16 N steps)."""
RATE_TOLERANCE_FRACTION = 0.05
AXES = ("Fx", "Fy", "Fz")


@dataclass(frozen=True)
class TareSettings:
    tare_samples: int = TARE_SAMPLES
    check_samples: int = CHECK_SAMPLES
    max_offset_n: float = MAX_RESIDUAL_OFFSET_N
    max_noise_n: float = MAX_NOISE_N
    sensor_latency_s: float = DEFAULT_SENSOR_LATENCY_S
    """The hardware profile's ``[channels] ft_latency_s``, for the staleness bound."""


@dataclass(frozen=True)
class TareReport:
    offset_n: tuple[float, float, float]
    """The tare (mean of the tare window), per axis; NaN if it had no finite sample."""
    checks: list[Check]


def run_tare_check(clock: DeviceClock, settings: TareSettings) -> TareReport:
    """Hold the arm, tare, check. Commands nothing but ``hold()``."""
    hw = clock.hardware
    hw.arm.hold()
    rest_before = _joint_speed(clock)
    tare, last = collect(clock, settings.tare_samples)
    offset = _finite_mean(tare)
    clock.tick()
    window, _ = collect(clock, settings.check_samples, last_sequence=last)
    rest_after = _joint_speed(clock)

    checks = [_at_rest(rest_before, rest_after), _valid(tare, window)]
    forces = window.forces_n()
    finite = forces[np.all(np.isfinite(forces), axis=1)]
    if len(finite) >= 2 and np.all(np.isfinite(offset)):
        residual = np.mean(finite - offset, axis=0)
        noise = np.std(finite, axis=0, ddof=1)
        worst = int(np.argmax(np.abs(residual)))
        checks.append(
            Check.of(
                "residual_offset",
                bool(np.all(np.abs(residual) <= settings.max_offset_n)),
                f"max |mean| {abs(residual[worst]):.4f} N ({AXES[worst]}) over {len(finite)} tared samples "
                f"(limit {settings.max_offset_n:.3f} N)",
            )
        )
        loudest = int(np.argmax(noise))
        checks.append(
            Check.of(
                "noise",
                bool(np.all(noise <= settings.max_noise_n)),
                f"max std {noise[loudest]:.4f} N ({AXES[loudest]}) (limit {settings.max_noise_n:.3f} N)",
            )
        )
    else:
        checks.append(Check.of("residual_offset", False, "too few finite samples to check"))
        checks.append(Check.of("noise", False, "too few finite samples to check"))
    checks.append(_rate(window, hw.force_sensor.rate_hz))
    checks.append(_staleness([tare, window], clock, hw.force_sensor.rate_hz, settings.sensor_latency_s))
    return TareReport((float(offset[0]), float(offset[1]), float(offset[2])), checks)


def _finite_mean(window: SampleWindow) -> np.ndarray:
    forces = window.forces_n()
    finite = forces[np.all(np.isfinite(forces), axis=1)]
    return np.mean(finite, axis=0) if len(finite) else np.full(3, np.nan)


def _joint_speed(clock: DeviceClock) -> float | None:
    try:
        state = clock.hardware.arm.read_state()
    except DriverError:
        return None
    return float(np.max(np.abs(state.velocities_rad_s)))


def _at_rest(before: float | None, after: float | None) -> Check:
    if before is None or after is None:
        return Check.of("at_rest", False, "the arm did not answer")
    speed = max(before, after)
    return Check.of(
        "at_rest", speed < ARM_AT_REST_RAD_S, f"max joint speed {speed:.4f} rad/s (limit {ARM_AT_REST_RAD_S})"
    )


def _valid(*windows: SampleWindow) -> Check:
    errors = sum(len(w.read_errors) for w in windows)
    nonfinite = sum(w.nonfinite for w in windows)
    overrange = sum(w.overrange for w in windows)
    count = sum(w.count for w in windows)
    timed_out = any(w.timed_out for w in windows)
    ok = not (errors or nonfinite or overrange or timed_out)
    detail = f"{count} samples: {errors} read errors, {nonfinite} non-finite, {overrange} overrange"
    if timed_out:
        detail += ", too few samples arrived"
    return Check.of("valid", ok, detail)


def _rate(window: SampleWindow, nominal_hz: float) -> Check:
    rate = window.rate_hz
    ok = bool(np.isfinite(rate)) and abs(rate - nominal_hz) <= RATE_TOLERANCE_FRACTION * nominal_hz
    return Check.of(
        "sample_rate",
        ok,
        f"{rate:.1f} Hz (nominal {nominal_hz:.1f} Hz ± {RATE_TOLERANCE_FRACTION * 100:.0f} %)",
    )


def _staleness(windows: list[SampleWindow], clock: DeviceClock, nominal_hz: float, latency_s: float) -> Check:
    gap_s = max(w.longest_gap_s for w in windows)
    try:
        limit_s = staleness_limit_s(clock, nominal_hz, latency_s)
    except StaleLimitError as exc:
        return Check.of("staleness", False, f"longest gap {gap_s * 1000:.1f} ms; {exc}")
    return Check.of(
        "staleness",
        gap_s <= limit_s + 1e-9,
        f"longest gap {gap_s * 1000:.1f} ms (limit {limit_s * 1000:.1f} ms, the safety monitor's "
        "staleness bound)",
    )
