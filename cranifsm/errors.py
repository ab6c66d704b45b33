"""Core exceptions. ``InputError`` means bad input from the operator (exit status 2, nothing started)."""

from __future__ import annotations


class CranifsmError(Exception):
    """Base class of the core's errors."""


class InputError(CranifsmError):
    """A profile, scenario or command-line value is invalid: ``str()`` is one line naming where
    (file or option), the key and the reason."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(f"{source}: {key}: {reason}")


class ProcedureError(CranifsmError):
    """The procedure cannot go on (raised by the state machine's phase logic, turned into a fault)."""

    def __init__(self, code: str, detail: str) -> None:
        self.code = code
        self.detail = detail
        super().__init__(f"{code}: {detail}")
