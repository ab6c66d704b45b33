"""Exit statuses of the command line and the operator scripts (DESIGN.md section 5), and the argument
parser they share, whose errors are one line on stderr with the bad-input status (no usage block)."""

from __future__ import annotations

import argparse
from typing import NoReturn

EXIT_DONE = 0
"""The procedure reached ``done`` (or every check passed)."""
EXIT_ERROR = 1
"""Any other error."""
EXIT_BAD_INPUT = 2
"""Bad input: one line on stderr naming where, what and why; nothing was started."""
EXIT_FAULT = 3
"""The procedure ended in ``fault`` (or ``aborted`` after one), or a check failed."""


class OneLineParser(argparse.ArgumentParser):
    """An argument error is one line on stderr and exit status ``EXIT_BAD_INPUT``."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")
