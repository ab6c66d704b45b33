"""The independent safety layer: limits, monitor, command gate and watchdog.

Imports nothing from ``cranifsm`` or ``drivers``; it takes plain numbers and its own small types so it
can be reviewed, tested and later run in its own process without the code it guards.
"""
