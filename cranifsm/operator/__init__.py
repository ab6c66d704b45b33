"""Operator-facing helpers for the scripts in ``scripts/``: opening and checking the hardware outside a
run, pacing device time, the tare check and the self-test, and the guided procedure's terminal, status
line, step texts and operator hook.

Everything here uses the run's wiring and the driver interfaces only; the scripts reach this package
through the public API, ``cranifsm.api``, alone.
"""
