"""ATI Net F/T over UDP (RDT): ``codec`` (bytes ⇄ values), ``driver`` (``NetFTSensor``), ``emulator``
(``NetFTEmulator``, a box on 127.0.0.1 serving a force source) and ``family`` (``NetFTFamily``, the
entry point ``ati_netft``)."""

from drivers.ati_netft.family import NetFTFamily

__all__ = ["NetFTFamily"]
