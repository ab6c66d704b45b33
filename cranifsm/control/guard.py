"""``GuardedController``: every call into a milling controller passes here, and whatever the controller
raises comes out as ``ControllerError`` (fault ``controller_error``). The loop can then tell a
controller's failure from a bug in the core's own code (``internal_error``) exactly, by type."""

from __future__ import annotations

from collections.abc import Iterable

from cranifsm.control.base import MillingController, MillingOutput, observe_arm, sheath_drag, start_cut
from cranifsm.errors import ControllerError


class GuardedController:
    """A ``MillingController`` around ``inner``; any exception of ``inner`` is re-raised as
    ``ControllerError`` with the original as its cause (a ``ControllerError`` passes unchanged)."""

    def __init__(self, inner: MillingController) -> None:
        self.inner = inner
        self.name = inner.name

    def reset(self, t_s: float) -> None:
        try:
            self.inner.reset(t_s)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(str(exc)) from exc

    def engage(self, t_s: float, vertical_n: float) -> float:
        try:
            return self.inner.engage(t_s, vertical_n)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(str(exc)) from exc

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        try:
            return self.inner.mill(t_s, feed_n, vertical_n)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(str(exc)) from exc

    def start_cut(self, t_s: float, feed_velocity_mm_s: float, feed_magnitude_n: float) -> None:
        """``inner.start_cut`` if ``inner`` has that hook (``control.base.CutStart``), else nothing."""
        try:
            start_cut(self.inner, t_s, feed_velocity_mm_s, feed_magnitude_n)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(str(exc)) from exc

    def sheath_drag(self, drag_n: float) -> None:
        """``inner.sheath_drag`` if ``inner`` has that hook (``control.base.SheathDrag``), else nothing."""
        try:
            sheath_drag(self.inner, drag_n)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(str(exc)) from exc

    def observe_arm(
        self, t_s: float, commanded_rad_s: Iterable[float], measured_rad_s: Iterable[float]
    ) -> None:
        """``inner.observe_arm`` if ``inner`` has that hook (``control.base.ArmObserver``), else nothing."""
        try:
            observe_arm(self.inner, t_s, commanded_rad_s, measured_rad_s)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(str(exc)) from exc
