"""Software-fault glue for simulated runs: a scenario's ``controller_error`` makes the controller raise.

Only the loop sets ``InjectableController.fail`` (from the simulated world's ``software_faults``); with
real hardware there is no world and it stays False.
"""

from __future__ import annotations

from collections.abc import Iterable

from cranifsm.control.base import MillingController, MillingOutput, observe_arm, sheath_drag, start_cut
from cranifsm.errors import ControllerError


class InjectedControllerError(ControllerError):
    """Raised by the controller when a scenario injects ``controller_error``."""


class InjectableController:
    """Wraps a milling controller so a simulated ``controller_error`` fault makes it raise."""

    def __init__(self, inner: MillingController) -> None:
        self.inner = inner
        self.name = inner.name
        self.fail = False

    def reset(self, t_s: float) -> None:
        self.inner.reset(t_s)

    def engage(self, t_s: float, vertical_n: float) -> float:
        if self.fail:
            raise InjectedControllerError("injected controller_error")
        return self.inner.engage(t_s, vertical_n)

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        if self.fail:
            raise InjectedControllerError("injected controller_error")
        return self.inner.mill(t_s, feed_n, vertical_n)

    def start_cut(self, t_s: float, feed_velocity_mm_s: float, feed_magnitude_n: float) -> None:
        """The inner controller's ``start_cut`` hook, if it has one (``control.base.CutStart``)."""
        start_cut(self.inner, t_s, feed_velocity_mm_s, feed_magnitude_n)

    def sheath_drag(self, drag_n: float) -> None:
        """The inner controller's ``sheath_drag`` hook, if it has one (``control.base.SheathDrag``)."""
        sheath_drag(self.inner, drag_n)

    def observe_arm(
        self, t_s: float, commanded_rad_s: Iterable[float], measured_rad_s: Iterable[float]
    ) -> None:
        """The inner controller's ``observe_arm`` hook, if it has one (``control.base.ArmObserver``)."""
        observe_arm(self.inner, t_s, commanded_rad_s, measured_rad_s)
