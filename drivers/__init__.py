"""Driver interfaces, shared data types, driver exceptions and the driver registry.

Concrete drivers live in one sub-package per device family (``drivers.sim`` is the simulated world) and
are loaded by name through the entry-point group ``cranifsm.drivers``; importing ``drivers`` imports no
concrete driver. This package imports nothing from ``cranifsm`` or ``safety``.
"""
