"""What a sensor family's emulator serves: a force source, polled once per emulated sample.

Shared by the ATI Net F/T and Bota emulators: a source returns a ``WrenchSample`` (the simulated
world's sensor, overrange and sequence included), six plain numbers (Fx Fy Fz in N, Tx Ty Tz in N·m),
or None for no sample this time.
"""

from __future__ import annotations

from collections.abc import Callable

from drivers.types import WrenchSample

Wrench6 = tuple[float, float, float, float, float, float]
ForceSource = Callable[[], "WrenchSample | Wrench6 | None"]


def wrench6(sample: WrenchSample) -> Wrench6:
    """The sample's six channels, forces then torques."""
    return (sample.fx_n, sample.fy_n, sample.fz_n, sample.tx_nm, sample.ty_nm, sample.tz_nm)
