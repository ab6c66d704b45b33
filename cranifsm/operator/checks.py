"""Check results of the operator scripts: one line each, ``PASS``/``FAIL``/``SKIP``, and the exit status
they add up to (0 when nothing failed, 3 otherwise, as ``cranifsm simulate`` exits 3 on a fault)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum

EXIT_ALL_PASSED = 0
EXIT_CHECK_FAILED = 3
NAME_WIDTH = 16
"""Check names are padded to this width so the details line up."""


class Verdict(StrEnum):
    PASS = "PASS"
    FAIL = "FAIL"
    SKIP = "SKIP"
    """Not run, and not a failure (the reason is in the detail): e.g. the spindle run without a pedal."""


@dataclass(frozen=True, slots=True)
class Check:
    name: str
    verdict: Verdict
    detail: str

    @staticmethod
    def of(name: str, passed: bool, detail: str) -> Check:
        return Check(name, Verdict.PASS if passed else Verdict.FAIL, detail)

    @property
    def failed(self) -> bool:
        return self.verdict is Verdict.FAIL

    def line(self) -> str:
        """``PASS  name            detail``."""
        return f"{self.verdict.value}  {self.name:<{NAME_WIDTH}}  {self.detail}"


def exit_status(checks: Iterable[Check]) -> int:
    """0 when no check failed (skips do not fail), else 3."""
    return EXIT_CHECK_FAILED if any(c.failed for c in checks) else EXIT_ALL_PASSED


def verdict_line(what: str, checks: list[Check]) -> str:
    """The closing line: ``Self-test: PASS (6 passed, 1 skipped)``."""
    passed = sum(c.verdict is Verdict.PASS for c in checks)
    failed = sum(c.failed for c in checks)
    skipped = sum(c.verdict is Verdict.SKIP for c in checks)
    overall = "FAIL" if failed else "PASS"
    counts = (
        f"{passed} passed"
        + (f", {failed} failed" if failed else "")
        + (f", {skipped} skipped" if skipped else "")
    )
    return f"{what}: {overall} ({counts})"
