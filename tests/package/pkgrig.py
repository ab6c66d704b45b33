"""Helpers of the package tests: the command line as a user runs it, from any directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
TIMING_KEYS = {"wall_s", "speedup"}
"""Summary keys that measure the machine, not the run."""


def cli(*args: str, cwd: Path = REPO, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
    """``python -m cranifsm --quiet ARGS`` in ``cwd``, with this tree's code first on the path."""
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join(filter(None, (str(REPO), os.environ.get("PYTHONPATH"))))
    )
    return subprocess.run(
        [sys.executable, "-m", "cranifsm", "--quiet", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=timeout_s,
        check=False,
    )


def summary(*args: str, cwd: Path = REPO) -> dict[str, Any]:
    """The JSON summary of ``simulate ARGS --json -`` (which must exit 0 or 3)."""
    proc = cli("simulate", *args, "--json", "-", cwd=cwd)
    assert proc.returncode in (0, 3), proc.stderr
    result: dict[str, Any] = json.loads(proc.stdout)
    return result


def untimed(s: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in s.items() if k not in TIMING_KEYS}


def one_line_error(proc: subprocess.CompletedProcess[str]) -> str:
    """The bad-input contract: exit 2, nothing on stdout, exactly one line on stderr."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]
