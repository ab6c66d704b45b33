"""The simulated hardware (DESIGN.md section 4): a world of skull, arm, spindle, sensor and supervisor,
and the device drivers that read from and write to it. Loaded through the entry point ``sim``.

Modules, one job each: ``tables`` (piecewise tables), ``skull`` (the skull along the path),
``physics`` (pure force laws), ``noise`` (seeded random streams), ``faults`` (the fault schedule),
``arm`` (joint dynamics and the tool tip), ``spindle`` (the cutter's drive), ``supervisor`` (the pedal),
``sensor`` (the F/T sensor's samples), ``records`` (fast constructors of the shared records),
``world`` (``SimWorld``), ``devices`` (the drivers) and ``family`` (``SimFamily``).
"""

from drivers.sim.family import SimFamily
from drivers.sim.world import SimWorld

__all__ = ["SimFamily", "SimWorld"]
