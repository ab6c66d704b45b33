"""The interface every milling force controller implements (the PID baseline, the hybrid).

Pure: time and measured forces in, path-frame velocities out; no I/O, no clock reads. Forces use the
sensor's signs (feed force negative against the feed); set-points are given as magnitudes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True, slots=True)
class ForceSetpoints:
    vertical_n: float
    """Desired vertical force (positive: the sheath pressed up against the lower surface)."""
    feed_magnitude_n: float
    """Desired |feed force|; the measured feed force is negative while cutting."""
    vref_mm_s: float
    """Reference feed velocity V_ref."""


@dataclass(frozen=True, slots=True)
class MillingOutput:
    feed_velocity_mm_s: float
    vertical_velocity_mm_s: float
    cut_vertical_fraction: float = 0.0
    """k̂: the cut's vertical component per N of |feed force| that the vertical loop took off the
    reading this tick (``cranifsm.control.contact``; 0 while it is being identified, and for a
    controller that holds the reading itself)."""
    sheath_drag_n: float = 0.0
    """D̂: the sheath's drag the contact estimate takes off |feed force| with k̂ (N; measured by the
    approach, or from the identification's intercept: ``cranifsm.control.contact``)."""


class MillingController(Protocol):
    """Holds the vertical force during engagement and both forces while milling."""

    name: str

    def reset(self, t_s: float) -> None:
        """Forget all state; the next call starts fresh at ``t_s``."""

    def engage(self, t_s: float, vertical_n: float) -> float:
        """Vertical velocity (mm/s, up positive) that brings the vertical force to its set-point while
        the feed is stopped."""

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        """Feed and vertical velocities (mm/s) that hold both forces at their set-points."""


@runtime_checkable
class CutStart(Protocol):
    """The optional hook of a milling controller told where its cut starts (``procedure.phases.milling``:
    the approach): at bone contact, ``t_s``, with the feed at ``feed_velocity_mm_s`` and the measured
    feed force's magnitude ``feed_magnitude_n``; its next ``mill`` is the cut's first tick. A controller
    without it starts from its own state at its first ``mill``."""

    def start_cut(self, t_s: float, feed_velocity_mm_s: float, feed_magnitude_n: float) -> None: ...


def start_cut(controller: object, t_s: float, feed_velocity_mm_s: float, feed_magnitude_n: float) -> None:
    """Call ``controller``'s :class:`CutStart` hook if it has one (a wrapper forwards through this)."""
    if isinstance(controller, CutStart):
        controller.start_cut(t_s, feed_velocity_mm_s, feed_magnitude_n)


@runtime_checkable
class SheathDrag(Protocol):
    """The optional hook of a milling controller told the sheath's sliding drag in the feed reading
    (``procedure.bone_contact``: measured in the approach, N), before its cut starts: the part of
    |F_feed| that is no cut and so has no vertical component (``control.contact``)."""

    def sheath_drag(self, drag_n: float) -> None: ...


def sheath_drag(controller: object, drag_n: float) -> None:
    """Call ``controller``'s :class:`SheathDrag` hook if it has one (a wrapper forwards through this)."""
    if isinstance(controller, SheathDrag):
        controller.sheath_drag(drag_n)


@runtime_checkable
class ArmObserver(Protocol):
    """The optional hook of a milling controller shown the arm moving (``procedure.phases.positioning``):
    each tick, the joint velocities ``measured_rad_s`` and the command ``commanded_rad_s`` sent this tick,
    from which it can measure the arm's lag (``control.arm_lag``) before its cut starts."""

    def observe_arm(
        self, t_s: float, commanded_rad_s: Iterable[float], measured_rad_s: Iterable[float]
    ) -> None: ...


@runtime_checkable
class TrackingGainAware(Protocol):
    """The optional hook of a milling controller whose design depends on the resolved-rate position
    gain K_p the run's arm is driven with (eq. 17, the profile's ``[controller.resolved_rate]``): the
    pipeline calls it once, before the run, with the gain in force."""

    def use_position_gain(self, position_gain_per_s: float) -> None: ...


@runtime_checkable
class SensorLatencyAware(Protocol):
    """The optional hook of a milling controller whose design depends on the F/T sensor's latency: the
    pipeline calls it once, before the run, with the latency the hardware profile states for the
    sensor at hand (``[channels] ft_latency_s``), or None when no statement describes it."""

    def use_sensor_latency(self, latency_s: float | None) -> None: ...


def use_sensor_latency(controller: object, latency_s: float | None) -> None:
    """Call ``controller``'s :class:`SensorLatencyAware` hook if it has one."""
    if isinstance(controller, SensorLatencyAware):
        controller.use_sensor_latency(latency_s)


def use_position_gain(controller: object, position_gain_per_s: float) -> None:
    """Call ``controller``'s :class:`TrackingGainAware` hook if it has one."""
    if isinstance(controller, TrackingGainAware):
        controller.use_position_gain(position_gain_per_s)


def observe_arm(
    controller: object, t_s: float, commanded_rad_s: Iterable[float], measured_rad_s: Iterable[float]
) -> None:
    """Call ``controller``'s :class:`ArmObserver` hook if it has one (a wrapper forwards through this)."""
    if isinstance(controller, ArmObserver):
        controller.observe_arm(t_s, commanded_rad_s, measured_rad_s)
