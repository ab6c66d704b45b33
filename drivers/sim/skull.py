"""The simulated skull along the milling path: bone thickness, lower-surface height and hardness.

Positions ``s_mm`` are along the path from the burr hole's edge (0) to the path's end (``path_mm``);
heights are in the path frame (z up) relative to the entry point. The tables hold their end values
beyond the path (clamped ends): the dura under the burr holes lies at the height of the nearest surface.

Two injected faults change the skull while they are active: ``surface_step`` moves the lower surface
(and the bone with it: the thickness table is unchanged, so the top moves too) by a step for every
position at or beyond the cutter's position at the fault's onset, and ``hard_bone`` multiplies the
cutting-force factor everywhere. The world sets them with ``set_injections``.
"""

from __future__ import annotations

from collections.abc import Sequence

from drivers.sim.tables import PiecewiseConstant, PiecewiseLinear
from drivers.world import SkullSpec

NO_STEPS: tuple[tuple[float, float], ...] = ()


class Skull:
    """Lookup of the skull's geometry and hardness at a path position (all lengths in mm)."""

    __slots__ = ("_hard_bone_factor", "_hard_spots", "_steps", "_surface", "_thickness", "path_mm")

    def __init__(self, spec: SkullSpec) -> None:
        self.path_mm = float(spec.path_mm)
        self._thickness = PiecewiseLinear(spec.thickness_mm)
        self._surface = PiecewiseLinear(spec.surface_mm)
        self._hard_spots = PiecewiseConstant(spec.hard_spots)
        self._steps: tuple[tuple[float, float], ...] = NO_STEPS
        self._hard_bone_factor = 1.0

    def set_injections(self, surface_steps: Sequence[tuple[float, float]], hard_bone_factor: float) -> None:
        """Apply the injected faults active now: ``surface_steps`` as (from_mm, step_mm) pairs, and the
        product of the active ``hard_bone`` factors (1.0 when none)."""
        self._steps = tuple(surface_steps)
        self._hard_bone_factor = hard_bone_factor

    def at(self, s_mm: float) -> tuple[float, float, float]:
        """(lower-surface height, thickness, cutting-force factor) at ``s_mm``, with the active injected
        faults: the three lookups of a world step in one call."""
        surface_mm = self._surface(s_mm)
        for from_mm, step_mm in self._steps:
            if s_mm >= from_mm:
                surface_mm += step_mm
        return surface_mm, self._thickness(s_mm), self._hard_spots(s_mm) * self._hard_bone_factor

    def surface_mm(self, s_mm: float) -> float:
        """Height of the lower surface at ``s_mm``, including active surface steps."""
        return self.at(s_mm)[0]
