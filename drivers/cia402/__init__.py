"""The cutter box as a CiA 402 profile-velocity drive over CANopen (the ``canopen`` package).

Modules, one job each: ``cutter.eds`` (our object dictionary), ``objects`` (its indices and
constants), ``statemachine`` (the CiA 402 power state machine, both sides, pure), ``pdo_codec`` (PDO
payloads, pure), ``options`` (the hardware profile's ``[cutter]`` section), ``bringup`` (bus, SDO
set-up, NMT start), ``driver`` (``CiA402CutterBox``), ``emulator`` (``CutterDriveEmulator``, a canopen
``LocalNode`` over the simulated spindle) and ``family`` (``CiA402Family``, entry point ``cia402``).
"""

from drivers.cia402.family import CiA402Family

__all__ = ["CiA402Family"]
