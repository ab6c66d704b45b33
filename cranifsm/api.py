"""The public API: what the operator scripts (``scripts/``) and other outside code may import.

Everything a script needs is named here, once; the modules behind it may move without breaking a
script. ``scripts/`` imports ``cranifsm.api`` only (an import-linter contract and
``tests/scripts/test_public_api.py`` check it). Grouped by job:

- a run: ``RunRequest`` → ``prepare`` → ``PreparedRun`` → ``execute`` → ``RunResult``, with
  ``LoopOptions`` and the defaults ``DEFAULT_HARDWARE`` and ``DEFAULT_CONTROLLER``;
- logs: ``configure`` and ``logger`` (structlog, text or JSON lines);
- errors and exit statuses: ``InputError`` and ``RecordingError`` (one line, exit 2), ``EXIT_*``,
  ``OneLineParser``;
- the scripts' common options and main: ``add_device_options``, ``add_realtime_option``,
  ``device_request``, ``run_main``;
- hardware outside a run: ``load_devices``, ``open_for``, ``open_run_hardware``, ``read_once``,
  ``close_safely``, ``SoftwareButtons``, ``DeviceClock``;
- checks: ``Check``, ``verdict_line``, ``exit_status``; the tare check (``TareSettings``,
  ``run_tare_check`` and its defaults) and the self-test (``SelfTestSettings``, ``run_self_test``);
- the procedure's states: ``State``;
- the guided procedure: ``prepare_guided``, ``GuidedRun``, ``limits_of``, ``Plan``, ``step_key``,
  ``step_text``, ``KEYS_FAULT``, ``format_status``, ``Terminal`` and its ``KEY_*`` names.

This module imports the whole run's wiring; ``import cranifsm`` alone stays light (it only holds
``__version__``), which is why the API is not re-exported at the package's top level.
"""

from __future__ import annotations

from cranifsm.control.registry import DEFAULT_CONTROLLER
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_BAD_INPUT, EXIT_DONE, EXIT_ERROR, EXIT_FAULT, OneLineParser
from cranifsm.logs import configure, logger
from cranifsm.loop.loop import LoopOptions
from cranifsm.operator.checks import Check, exit_status, verdict_line
from cranifsm.operator.guide import KEYS_FAULT, Plan, step_key, step_text
from cranifsm.operator.guided import GuidedRun, limits_of, prepare_guided
from cranifsm.operator.hardware import (
    SoftwareButtons,
    close_safely,
    load_devices,
    open_for,
    open_run_hardware,
    read_once,
)
from cranifsm.operator.pacing import DeviceClock
from cranifsm.operator.script import (
    add_device_options,
    add_realtime_option,
    device_request,
    run_main,
)
from cranifsm.operator.self_test import SelfTestSettings, run_self_test
from cranifsm.operator.status import STATUS_VIEW, StatusFeed, format_status
from cranifsm.operator.tare_check import AXES as TARE_AXES
from cranifsm.operator.tare_check import (
    CHECK_SAMPLES,
    MAX_NOISE_N,
    MAX_RESIDUAL_OFFSET_N,
    TARE_SAMPLES,
    TareReport,
    TareSettings,
    run_tare_check,
)
from cranifsm.operator.terminal import KEY_CTRL_C, KEY_ENTER, KEY_EOF, KEY_SPACE, Terminal
from cranifsm.recording.errors import RecordingError
from cranifsm.runtime.execute import Run, RunResult, execute
from cranifsm.runtime.request import DEFAULT_HARDWARE, PreparedRun, RunRequest, prepare
from cranifsm.vocabulary import State

__all__ = [
    "CHECK_SAMPLES",
    "DEFAULT_CONTROLLER",
    "DEFAULT_HARDWARE",
    "EXIT_BAD_INPUT",
    "EXIT_DONE",
    "EXIT_ERROR",
    "EXIT_FAULT",
    "KEYS_FAULT",
    "KEY_CTRL_C",
    "KEY_ENTER",
    "KEY_EOF",
    "KEY_SPACE",
    "MAX_NOISE_N",
    "MAX_RESIDUAL_OFFSET_N",
    "STATUS_VIEW",
    "TARE_AXES",
    "TARE_SAMPLES",
    "Check",
    "DeviceClock",
    "GuidedRun",
    "InputError",
    "LoopOptions",
    "OneLineParser",
    "Plan",
    "PreparedRun",
    "RecordingError",
    "Run",
    "RunRequest",
    "RunResult",
    "SelfTestSettings",
    "SoftwareButtons",
    "State",
    "StatusFeed",
    "TareReport",
    "TareSettings",
    "Terminal",
    "add_device_options",
    "add_realtime_option",
    "close_safely",
    "configure",
    "device_request",
    "execute",
    "exit_status",
    "format_status",
    "limits_of",
    "load_devices",
    "logger",
    "open_for",
    "open_run_hardware",
    "prepare",
    "prepare_guided",
    "read_once",
    "run_main",
    "run_self_test",
    "run_tare_check",
    "step_key",
    "step_text",
    "verdict_line",
]
