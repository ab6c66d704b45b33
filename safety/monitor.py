"""The safety monitor: pure logic, time and plain numbers in, a verdict out; no I/O, no clock reads.

It is the one place a fault is decided. It checks every tick's inputs (``check``) and takes the faults
found elsewhere (``report``: a phase's own fault, a controller that raised, a bug in the core, the
watchdog's trip), orders them by severity (``codes.SEVERITY``) and latches the most severe until
``acknowledge``. Its latch is the only one: the gate's mode and the procedure's fault records follow
its verdicts. A force limit is acted on in the tick whose sample shows the breach: the loop trips the
procedure and the command gate stops the motion before anything is written.

The parts, one job each (every public name is importable from here too):

- ``safety.monitor_config``: the named bounds (``FROZEN_SAMPLES``,
  ``OVERRUN_PERIODS``, ``DEFAULT_ARM_TIME_CONSTANT_S``) and ``MonitorConfig``;
- ``safety.monitor_inputs``: ``MonitorInputs``, one tick's inputs;
- ``safety.sensor_checks``: the force sample's checks (validity, force limits sampled and predicted,
  staleness, frozen);
- ``safety.checks``: the operator, the arm, the cutter box, the vertical travel, the force's
  plausibility and the loop's timing;
- ``safety.verdict``: ``Trip``, ``Verdict``, ``CLEAR`` and the one decision ordered by severity;
- here: ``SafetyMonitor``, which runs the checks in a fixed order each tick and keeps the latch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from math import isfinite

from safety.checks import (
    ArmCheck,
    PlausibilityCheck,
    TravelCheck,
    cutter_trips,
    loop_trips,
    operator_trips,
)
from safety.codes import FaultCode
from safety.cross_check import ChannelCheck
from safety.frozen import frozen_samples_for
from safety.margins import Horizons
from safety.monitor_config import (
    DEFAULT_ARM_TIME_CONSTANT_S,
    FROZEN_SAMPLES,
    OVERRUN_PERIODS,
    MonitorConfig,
)
from safety.monitor_inputs import MonitorInputs
from safety.sensor_checks import SensorCheck
from safety.stale import stale_limit_s
from safety.verdict import CLEAR, Trip, Verdict, decide

__all__ = [
    "CLEAR",
    "DEFAULT_ARM_TIME_CONSTANT_S",
    "FROZEN_SAMPLES",
    "OVERRUN_PERIODS",
    "MonitorConfig",
    "MonitorInputs",
    "SafetyMonitor",
    "Trip",
    "Verdict",
]


class SafetyMonitor:
    def __init__(self, config: MonitorConfig) -> None:
        self.config = config
        self._latched: FaultCode | None = None
        self._arm = ArmCheck(config)
        self._travel = TravelCheck(config)
        self._plausibility = PlausibilityCheck(config)
        accuracy = config.channel_accuracy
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
        self.stale_limit_s = stale_limit_s(
            config.loop_gap_limit_s, accuracy.ft_latency_s, config.loop_period_s, config.sensor_period_s
        )
        """The newest sample's longest age that is not ``sensor_stale`` (``safety.stale``)."""
        self._sensor = SensorCheck(config, self.frozen_samples, self.horizons, self.stale_limit_s)
        self._overrun_reset_s = OVERRUN_PERIODS * config.loop_period_s
        """The lateness beyond which the tracking supervision restarts (``OVERRUN_PERIODS``)."""

    @property
    def channel_check(self) -> ChannelCheck:
        """The F/T-against-arm cross-check of this run (its arm channel's standing and note)."""
        return self._plausibility.channel_check

    @property
    def latched(self) -> FaultCode | None:
        """The latched fault's code, None when clear."""
        return self._latched

    def acknowledge(self) -> None:
        """The operator acknowledged the latched fault; the next check starts clear."""
        self._latched = None
        self._arm.tracking.reset()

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
        self._arm.tracking.commanded(joint_velocities_rad_s)

    def check(self, i: MonitorInputs) -> Verdict:
        """Check one tick's inputs; the verdict's trips are the faults they show, most severe first."""
        found = self._find(i)
        if not found and self._latched is None:
            return CLEAR  # what decide() gives for no trips while clear, without the call
        return self._decide(found)

    def _decide(self, trips: list[Trip]) -> Verdict:
        verdict = decide(trips, self._latched)
        self._latched = verdict.latched
        return verdict

    def _find(self, i: MonitorInputs) -> list[Trip]:
        """Every check, in a fixed order (the order of equally severe trips in the verdict)."""
        found: list[Trip] = []
        overrun_s = i.overrun_s
        if overrun_s > self._overrun_reset_s:
            # Across an overrun gap the arm got no command and held by itself (its own command timeout):
            # no tracking verdict across it, or a healthy arm is blamed for the loop's lateness.
            self._arm.tracking.reset()
        # The operator's, the cutter box's and the loop's checks are called only when one of their
        # inputs is not the all-clear one (each guard is implied by every trip of its check).
        if i.estop_pressed or not i.console_ok or i.abort_requested:
            operator_trips(i, found)
        self._sensor.check(i, found)
        self._arm.check(i, found)
        if not i.cutter_comm_ok or i.cutter_fault or i.spindle_required or i.pedal_required:
            cutter_trips(i, self.config, found)
        self._travel.check(i, found)
        self._plausibility.check(i, found)
        # On time (0 late) the gap is one period, within the gap limit (MonitorConfig: longer than a
        # period): only a late, non-finite or non-finite-time tick can trip.
        if overrun_s != 0.0 or not isfinite(i.t_s):
            loop_trips(i, self.config, found)
        return found
