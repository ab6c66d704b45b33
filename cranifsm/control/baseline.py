"""The PID baseline (paper Table II): one PID on the vertical force, one on the feed force.

Vertical: output = cutter velocity along its axis (mm/s, up positive), error relative to the 2 N
set-point, on the sheath's contact while milling (the reading less the cut's vertical component,
identified at the start of milling as the hybrid does: ``cranifsm.control.contact``). Feed: output = a
correction added to V_ref, on force magnitudes (too much feed force slows the feed), never below zero
feed nor above the feed-velocity cap.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict

from cranifsm.control import ranges
from cranifsm.control.base import ForceSetpoints, MillingOutput
from cranifsm.control.contact import CutComponentEstimator
from cranifsm.control.pid import Pid, PidGains
from safety.limits import FEED_VELOCITY_LIMIT_MM_S, VERTICAL_VELOCITY_LIMIT_MM_S


class PidSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    """The PID baseline (paper Table II); gains act on the relative force error (see control.pid)."""

    kp: Annotated[float, ranges.GAIN_P] = 0.8
    ki: Annotated[float, ranges.GAIN_I_PER_S] = 0.3
    kd: Annotated[float, ranges.GAIN_D_S] = 0.2
    vertical_output_scale_mm_s: Annotated[float, ranges.OUTPUT_SCALE_MM_S] = 1.0
    feed_output_scale_vref: Annotated[float, ranges.OUTPUT_SCALE_VREF] = 1.0
    """The feed loop's output scale as a multiple of V_ref (its output is a feed-velocity correction)."""
    derivative_filter_s: Annotated[float, ranges.DERIVATIVE_FILTER_S] = 0.05
    identify_cut_component: bool = True
    """As the hybrid's (``HybridSettings.identify_cut_component``): the vertical loop on the sheath's
    contact; False: on the reading (Table II's PID as written)."""


class PidMillingController:
    name = "pid"

    def __init__(self, settings: PidSettings, setpoints: ForceSetpoints, period_s: float) -> None:
        gains = PidGains(settings.kp, settings.ki, settings.kd)
        self.setpoints = setpoints
        self._identify = settings.identify_cut_component
        self._vertical = Pid(
            output_scale_mm_s=settings.vertical_output_scale_mm_s,
            output_min_mm_s=-VERTICAL_VELOCITY_LIMIT_MM_S,
            output_max_mm_s=VERTICAL_VELOCITY_LIMIT_MM_S,
            gains=gains,
            derivative_filter_time_constant_s=settings.derivative_filter_s,
        )
        self._contact = CutComponentEstimator(setpoints.feed_magnitude_n, setpoints.vertical_n)
        self._last_feed_mm_s = 0.0
        self._milling = False
        vref = setpoints.vref_mm_s
        self._feed = Pid(
            output_scale_mm_s=settings.feed_output_scale_vref * vref,
            output_min_mm_s=-vref,
            output_max_mm_s=FEED_VELOCITY_LIMIT_MM_S - vref,
            gains=gains,
            derivative_filter_time_constant_s=settings.derivative_filter_s,
        )

    @property
    def contact(self) -> CutComponentEstimator:
        """The cut's vertical component the vertical loop takes off the reading (``control.contact``)."""
        return self._contact

    def reset(self, t_s: float) -> None:
        self._vertical.reset()
        self._feed.reset()
        self._contact = CutComponentEstimator(self.setpoints.feed_magnitude_n, self.setpoints.vertical_n)
        self._last_feed_mm_s = 0.0
        self._milling = False

    def sheath_drag(self, drag_n: float) -> None:
        """The sheath's sliding drag in the feed reading (``control.base.SheathDrag``): the contact
        estimate takes it off |F_feed| before the cut's component (``control.contact``)."""
        self._contact.sheath_drag(drag_n)

    def engage(self, t_s: float, vertical_n: float) -> float:
        self._milling = False
        self._contact.held(t_s, vertical_n)  # F_0 for the drag from the intercept (control.contact)
        return self._vertical.update(t_s, self.setpoints.vertical_n, vertical_n)

    def _vertical_mm_s(self, t_s: float, feed_n: float, vertical_n: float) -> float:
        """The vertical PID on the sheath's contact, as the hybrid's (``control.contact``: the same
        estimator and constants, so that the comparison stays fair); held still while identifying."""
        contact = self._contact
        if not self._identify:
            return self._vertical.update(t_s, self.setpoints.vertical_n, vertical_n)
        if contact.update(t_s, feed_n, vertical_n, self._last_feed_mm_s):
            self._vertical.track(t_s, contact.running_contact_n(feed_n, vertical_n))
            return 0.0
        return self._vertical.update(t_s, self.setpoints.vertical_n, contact.contact_n(feed_n, vertical_n))

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        if not self._milling:
            self._milling = True
            self._contact.start(t_s)
        vertical_mm_s = self._vertical_mm_s(t_s, feed_n, vertical_n)
        # The feed force is negative while cutting: -feed_n is its magnitude without rectifying noise.
        correction_mm_s = self._feed.update(t_s, self.setpoints.feed_magnitude_n, -feed_n)
        feed_mm_s = min(max(self.setpoints.vref_mm_s + correction_mm_s, 0.0), FEED_VELOCITY_LIMIT_MM_S)
        self._last_feed_mm_s = feed_mm_s  # the contact estimator's travel (control.contact)
        return MillingOutput(
            feed_velocity_mm_s=feed_mm_s,
            vertical_velocity_mm_s=vertical_mm_s,
            cut_vertical_fraction=self._contact.fraction,
            sheath_drag_n=self._contact.drag_n,
        )
