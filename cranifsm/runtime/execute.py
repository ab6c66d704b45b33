"""Run one prepared procedure: the recording's life cycle, the hardware opened and closed, the
pipeline built (``build_pipeline``) and run to its end, and the summary.

``execute(prepared)`` is the whole run in one call. ``Run`` is the same run as an object that another
thread may stop (``Run.stop``): the guided script's quit.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from cranifsm.errors import InputError
from cranifsm.loop.loop import ControlLoop, LoopOptions
from cranifsm.loop.realtime import restore as restore_realtime
from cranifsm.loop.timing import TickTimer
from cranifsm.procedure import Procedure
from cranifsm.recording.errors import RecordingWriteError
from cranifsm.recording.process import RecorderProcess
from cranifsm.recording.writer import Recorder
from cranifsm.results.summary import RunSummary, run_summary
from cranifsm.results.table import RunRecord
from cranifsm.runtime.devices import close_devices, open_devices
from cranifsm.runtime.pipeline import PipelineHooks, TickHook, build_pipeline
from cranifsm.runtime.request import PreparedRun
from cranifsm.runtime.run_info import run_metadata, run_start
from drivers.errors import DriverConfigError


@dataclass
class RunResult:
    summary: dict[str, Any]
    """The JSON summary (DESIGN.md section 5, ``typed_summary.to_json_dict()``) with ``overruns``."""
    record: RunRecord
    procedure: Procedure
    overruns: int = 0
    extras: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    """Wall time from the start of ``execute`` to the summary, s."""
    typed_summary: RunSummary | None = None
    """The same summary, typed."""


class Run:
    """One run of a prepared procedure (arguments as ``execute`` takes them). ``execute`` runs it once,
    on the calling thread; ``stop`` may be called from any thread, before or during it."""

    def __init__(
        self,
        prepared: PreparedRun,
        *,
        options: LoopOptions | None = None,
        on_tick: TickHook | None = None,
        stage_timer: TickTimer | None = None,
        tick_starts_s: list[float] | None = None,
        record_path: Path | None = None,
        status_view: str | None = None,
    ) -> None:
        """``status_view`` (``MODULE:CLASS``): under ``--realtime``, the recording process draws the
        operator's status view with it, fed through ``status_sink`` while the run executes."""
        self.prepared = prepared
        self.status_view = status_view
        self.status_sink: Callable[[bytes], bool] | None = None
        self.options = options
        self.hooks = PipelineHooks(on_tick=on_tick, stage_timer=stage_timer, tick_starts_s=tick_starts_s)
        self.record_path = record_path
        self._stop_requested = threading.Event()
        self._loop: ControlLoop | None = None

    def stop(self) -> None:
        """End the run at the next tick (``ControlLoop.request_stop``): the arm holds and the spindle
        stops, whatever the state (the guided script's quit, in ``fault``). Thread-safe; a stop asked
        for before the loop exists ends it before its first tick."""
        self._stop_requested.set()
        loop = self._loop
        if loop is not None:
            loop.request_stop()

    def execute(self) -> RunResult:
        """Open the hardware, run the procedure to its end, close the hardware, and summarize.

        With a ``record_path`` the run's recording (``cranifsm.recording``: every tick, the event log,
        the profile and scenario) is created before the hardware opens and finished even when the run
        raises, with the error in its end message. ``RunResult.wall_s``: wall time from the start of
        this call to the summary.
        """
        started = time.perf_counter()
        prepared = self.prepared
        period_s = 1.0 / prepared.hardware.loop.rate_hz
        recorder: Recorder | RecorderProcess | None = None
        service: RecorderProcess | None = None
        if prepared.request.realtime:
            # Under the wall clock the recording and the log lines are written by another process
            # (``recording.process``), fed through a pipe that never blocks the tick; the log lines
            # are rendered there too (``ship_logs``).
            service = RecorderProcess(self.record_path, period_s, self.status_view)
            self.status_sink = service.status
            recorder = service if self.record_path is not None else None
            if recorder is None:
                service.wait_ready()
        elif self.record_path is not None:
            # Simulated: in this process (its worker thread compresses and writes), the faster form when
            # the loop runs on no deadline (README, "Real time").
            try:
                recorder = Recorder(self.record_path, period_s)
            except OSError as exc:
                raise RecordingWriteError(
                    self.record_path, f"cannot create it: {type(exc).__name__}: {exc}"
                ) from None
        if recorder is not None:
            begin = run_start(prepared, period_s, prepared.hardware.arm.model().dof)
            self._start_recording(recorder, begin, run_metadata(prepared))
            self.hooks.recorder = recorder
        try:
            with service.ship_logs() if service is not None else contextlib.nullcontext():
                result = self._run(started)
        except BaseException as exc:
            self.status_sink = None
            if service is not None and recorder is None:
                service.finish({})
            if recorder is not None:
                recorder.finish(
                    {
                        "final_state": None,
                        "ticks": recorder.ticks,
                        "overruns": None,
                        "wall_s": time.perf_counter() - started,
                        "error": f"{type(exc).__name__}: {exc}",
                    }
                )
            raise
        self.status_sink = None
        if service is not None:
            result.summary["recording_dropped"] = service.dropped_ticks
            # Extension: log lines the full pipe did not take (a ``log_dropped`` line names them too).
            result.summary["log_dropped"] = service.dropped_log_lines
            if recorder is None:
                service.finish({})
        if recorder is not None:
            t_s = result.record.columns["t_s"]
            recorder.finish(
                {
                    "t_s": t_s[-1] if t_s else 0.0,
                    "final_state": result.procedure.state,
                    "ticks": len(t_s),
                    "overruns": result.overruns,
                    "wall_s": result.wall_s,
                    "error": None,
                }
            )
        return result

    def _start_recording(
        self, recorder: Recorder | RecorderProcess, begin: dict[str, Any], metadata: dict[str, dict[str, str]]
    ) -> None:
        """Write the recording's start, or refuse the run before its devices open
        (``RecordingWriteError``): a run the operator asked to record never runs unrecorded."""
        assert self.record_path is not None
        try:
            recorder.start(begin, metadata)
        except OSError as exc:  # in this process: the header's own write
            raise RecordingWriteError(
                self.record_path, f"cannot write its start: {type(exc).__name__}: {exc}"
            ) from None
        if isinstance(recorder, RecorderProcess) and recorder.failed is not None:
            self.status_sink = None
            recorder.finish({})
            raise RecordingWriteError(self.record_path, f"cannot write its start: {recorder.failed}")

    def _run(self, started: float) -> RunResult:
        """``execute`` between opening its recording and finishing it; ``started``: its perf_counter."""
        prepared = self.prepared
        try:
            hardware = open_devices(
                prepared.hardware,
                prepared.skull,
                prepared.scenario,
                prepared.request.seed,
                prepared.request.realtime,
            )
        except DriverConfigError as exc:
            # A driver refused its options from the hardware profile before anything moved: bad input.
            raise InputError(str(prepared.request.hardware_path), exc.key, exc.reason) from None
        record = RunRecord()
        try:
            loop = build_pipeline(prepared, hardware, self.hooks, self.options, record)
            self._loop = loop
            if self._stop_requested.is_set():
                loop.request_stop()
            loop.run()  # starts and stops the watchdog; holds the arm and stops the spindle at its end
        finally:
            close_devices(hardware)
            restore_realtime()
        typed = run_summary(record, loop.procedure, prepared.config.setpoints)
        summary = typed.to_json_dict()
        summary["overruns"] = loop.clock.overruns
        # Extension: what each latched fault's reaction did (safety.reaction; README, safety section).
        summary["reactions"] = [asdict(r) for r in loop.relief.summary()]
        wall_s = time.perf_counter() - started
        extras: dict[str, Any] = {}
        duty = getattr(loop.clock, "duty_max", None)
        if duty is not None:
            # The wall clock's largest CPU share of the loop's thread over a second (loop.clock).
            extras["cpu_duty_max"] = duty
        return RunResult(
            summary,
            record,
            loop.procedure,
            overruns=loop.clock.overruns,
            extras=extras,
            wall_s=wall_s,
            typed_summary=typed,
        )


def execute(
    prepared: PreparedRun,
    *,
    options: LoopOptions | None = None,
    on_tick: TickHook | None = None,
    stage_timer: TickTimer | None = None,
    tick_starts_s: list[float] | None = None,
    record_path: Path | None = None,
) -> RunResult:
    """Run ``prepared`` to its end (``Run.execute``).

    ``options`` default to an unattended run (start at once, end 1 s after a fault). ``on_tick`` is
    called every tick after the safety monitor, with the tick's inputs, the procedure and the opened
    hardware. ``stage_timer`` (the benchmark's) times every stage of every tick; ``tick_starts_s``,
    given a list, collects the wall time each tick starts at under ``--realtime``. ``record_path``:
    also write the run's recording there.
    """
    return Run(
        prepared,
        options=options,
        on_tick=on_tick,
        stage_timer=stage_timer,
        tick_starts_s=tick_starts_s,
        record_path=record_path,
    ).execute()
