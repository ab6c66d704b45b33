"""Core exceptions. ``InputError`` means bad input from the operator (exit status 2, nothing started)."""

from __future__ import annotations

from safety.codes import FaultCode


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

    def __reduce__(self) -> tuple[type[InputError], tuple[str, str, str]]:
        # Picklable with its three parts: a campaign's or a test's worker process raises it across a
        # process boundary (without this the pool could not unpickle it and broke).
        return (type(self), (self.source, self.key, self.reason))


class ProcedureError(CranifsmError):
    """The procedure cannot go on: raised by a phase with the fault it found (``code``), reported by
    the loop into the safety monitor, which decides."""

    def __init__(self, code: FaultCode, detail: str) -> None:
        self.code = code
        self.detail = detail
        super().__init__(f"{code}: {detail}")

    def __reduce__(self) -> tuple[type[ProcedureError], tuple[FaultCode, str]]:
        return (type(self), (self.code, self.detail))  # picklable across a worker process, like InputError


class ControllerError(CranifsmError):
    """The milling controller raised (fault ``controller_error``). ``__cause__`` is what it raised;
    ``detail`` names it. Every call into a controller goes through ``control.guard.GuardedController``,
    so any other exception in the procedure's step is a bug in the core (``internal_error``)."""

    @property
    def detail(self) -> str:
        cause = self.__cause__ if self.__cause__ is not None else self
        return f"{type(cause).__name__}: {cause}"
