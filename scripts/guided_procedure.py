#!/usr/bin/env python3
"""A guided milling procedure for the supervisor at the robot.

    scripts/guided_procedure.py --profile PATH --vref MM_S [--controller hybrid|pid] [--seed N]
        [--hardware PATH] [--realtime | --no-realtime] [--log-json] [--log-file PATH]
        [--record PATH | --no-record]

1. Checks the hardware: opens the drivers, reads each once, reports PASS/FAIL per device.
2. Asks to start (Enter; q quits before anything moves), then runs the procedure and, step by step,
   says what is happening and what to do. It waits for the operator where the paper's operator acts:
   the confirm that the cutter is in the burr hole and aligned (before engagement starts the spindle),
   and the pedal held during engagement.
3. Shows a live status line: state, vertical and feed force against their set-points and limits (N),
   feed velocity (mm/s), milled length (mm), time (s).
4. a, Space or Ctrl-C stops safely at any time (the console's abort: fault ``operator_abort``, feed
   and spindle stopped, arm holding). Once the stop is confirmed it asks: Enter acknowledges (a safe
   retraction to ``aborted``), q or Ctrl-C quits (the run ends in ``fault``, the arm holding).

Every run is recorded (MCAP, ``cranifsm.recording``) to ``--record PATH``, by default
``recordings/guided_<UTC time>_<species>_<vref>.mcap`` under the working directory; ``--no-record``
only for dry runs. Every operator action is one structlog event (``operator_*``). Logs go to stderr,
drawn above the status line when stderr is the same terminal, or to ``--log-file``; JSON lines with
``--log-json``.
Exit status as ``cranifsm simulate``: 0 done; 3 fault, aborted, quit or a failed hardware check;
2 bad input (one line on stderr, nothing started); 1 any other error.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from cranifsm.api import (
    DEFAULT_CONTROLLER,
    DEFAULT_HARDWARE,
    EXIT_BAD_INPUT,
    EXIT_DONE,
    EXIT_ERROR,
    EXIT_FAULT,
    KEY_CTRL_C,
    KEY_ENTER,
    KEY_EOF,
    KEY_SPACE,
    KEYS_FAULT,
    STATUS_VIEW,
    Check,
    GuidedRun,
    InputError,
    LoopOptions,
    OneLineParser,
    Plan,
    PreparedRun,
    RecordingError,
    Run,
    RunRequest,
    RunResult,
    SoftwareButtons,
    State,
    StatusFeed,
    Terminal,
    add_realtime_option,
    close_safely,
    configure,
    format_status,
    limits_of,
    logger,
    open_run_hardware,
    prepare_guided,
    read_once,
    step_key,
    step_text,
)

PROG = "guided_procedure"
UI_POLL_S = 0.05
"""The UI thread wakes at least this often (keys and signals wake it at once)."""
STATUS_PERIOD_S = 0.1
"""The status line is redrawn at 10 Hz."""
MAX_DURATION_S = 3600.0
"""A guided run waits for people: an hour of loop time before the loop gives up."""
ACK_RESPONSE_S = 0.5
"""Loop time after an acknowledgement by which the procedure must have left fault, else it was refused."""
JOIN_TIMEOUT_S = 10.0
DEFAULT_RECORDING_DIR = "recordings"
"""Recordings go here (relative to the working directory) unless ``--record`` names a file."""

KEY_SIGINT = "sigint"
KEY_SIGTERM = "sigterm"
ABORT_KEYS = frozenset({"a", KEY_SPACE, "q", KEY_CTRL_C, KEY_SIGINT, KEY_SIGTERM, KEY_EOF})
"""Every one of them stops an active procedure; in fault the last five quit."""
QUIT_KEYS = frozenset({"q", KEY_CTRL_C, KEY_SIGINT, KEY_SIGTERM, KEY_EOF})
CONFIRM_KEYS = frozenset({KEY_ENTER, "c"})
UNATTENDED_KEYS = frozenset({KEY_SIGTERM, KEY_EOF})
"""No operator any more (killed, hung up, input closed): after the stop, quit by itself."""
ACTIVE_STATES = frozenset(
    {State.IDLE, State.POSITIONING, State.INSERTION, State.ENGAGEMENT, State.MILLING, State.RETRACTION}
)


def _parser() -> OneLineParser:
    parser = OneLineParser(prog=PROG, description="Guided milling procedure for the supervisor at the robot.")
    parser.add_argument("--profile", required=True, type=Path, help="animal profile (TOML)")
    parser.add_argument("--vref", required=True, type=float, metavar="MM_S", help="reference feed velocity")
    parser.add_argument("--controller", default=DEFAULT_CONTROLLER, help="hybrid or pid (default: hybrid)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated world (default 0)")
    parser.add_argument(
        "--hardware", type=Path, default=DEFAULT_HARDWARE, help="hardware profile (default: simulated world)"
    )
    add_realtime_option(parser)
    parser.add_argument("--log-json", action="store_true", help="log JSON lines instead of text")
    parser.add_argument("--log-file", type=Path, help="write the log here instead of stderr")
    record = parser.add_mutually_exclusive_group()
    record.add_argument(
        "--record",
        type=Path,
        help=f"recording (MCAP) to write (default: {DEFAULT_RECORDING_DIR}/guided_…mcap)",
    )
    record.add_argument("--no-record", action="store_true", help="do not record this run (dry runs only)")
    return parser


def recording_path(args: argparse.Namespace, species: str) -> Path | None:
    """Where this run's recording goes: ``--record``, else a new timestamped file under
    ``DEFAULT_RECORDING_DIR`` (created); None with ``--no-record``. A ``--record`` whose directory does
    not exist is bad input."""
    if args.no_record:
        return None
    if args.record is not None:
        if not args.record.resolve().parent.is_dir():
            raise InputError(
                "--record", str(args.record), f"directory {args.record.resolve().parent} does not exist"
            )
        return Path(args.record)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    directory = Path(DEFAULT_RECORDING_DIR)
    directory.mkdir(parents=True, exist_ok=True)
    return directory / f"guided_{stamp}_{species}_{args.vref:g}.mcap"


def _key_source(key: str) -> str:
    return {KEY_SIGINT: "sigint", KEY_CTRL_C: "sigint", KEY_SIGTERM: "sigterm", KEY_EOF: "input_closed"}.get(
        key, "key"
    )


class Guide:
    """The UI thread's side of one guided run."""

    def __init__(
        self, prepared: PreparedRun, term: Terminal, realtime: bool, record_path: Path | None = None
    ) -> None:
        self.prepared = prepared
        self.record_path = record_path
        self.term = term
        self.realtime = realtime
        self.limits = limits_of(prepared)
        profile = prepared.profile
        setpoints = prepared.config.setpoints
        self.plan = Plan(
            species=profile.species,
            path_mm=prepared.config.path_mm,
            vref_mm_s=prepared.request.vref_mm_s,
            vertical_setpoint_n=setpoints.vertical_n,
            feed_setpoint_n=setpoints.feed_magnitude_n,
            approach_height_mm=profile.positioning.approach_height_mm,
            below_surface_mm=profile.insertion_below_surface_mm,
            spindle_rpm=profile.engagement.spindle_speed_rpm,
            pedal_timeout_s=profile.engagement.pedal_timeout_s,
        )
        self.session = GuidedRun(
            self.limits, self._stop_run, realtime=realtime, period_s=1.0 / prepared.hardware.loop.rate_hz
        )
        self.run_handle = Run(
            prepared,
            options=LoopOptions(stop_after_fault_s=None, max_duration_s=MAX_DURATION_S),
            on_tick=self.session.on_tick,
            record_path=record_path,
            status_view=STATUS_VIEW if realtime else None,
        )
        if realtime:
            # The status view is drawn by the recording process, off the loop's interpreter.
            self.session.status_feed = StatusFeed(self.limits, self._send_status)
        self.log = logger("cranifsm.operator")
        self._step = ""
        self._fault_t_s: float | None = None
        self._stop_reported = False
        self._after_fault = False
        self._ack_at_s: float | None = None
        self._unattended: str | None = None
        """The source of the key that said no operator is left (the script quits after the stop)."""
        self._result: RunResult | None = None
        self._error: BaseException | None = None

    # ------------------------------------------------------------------ phases
    def run(self) -> int:
        req = self.prepared.request
        clock = "wall clock" if self.realtime else "fast simulated clock"
        self.term.message(
            f"Guided milling: {self.plan.species} profile, V_ref {req.vref_mm_s} mm/s, {req.controller} "
            f"controller, {self.prepared.hardware.name or req.hardware_path} ({clock})."
        )
        if not self.hardware_check():
            self.term.message("Hardware check failed: nothing started.")
            return EXIT_FAULT
        if not self.wait_for_start():
            return EXIT_FAULT
        return self.run_procedure()

    def hardware_check(self) -> bool:
        self.term.message("Hardware check: every device is opened and read once.")
        hardware = open_run_hardware(self.prepared)
        try:
            checks = read_once(hardware)
            buttons = isinstance(hardware.console, SoftwareButtons)
            checks.append(
                Check.of(
                    "console.buttons",
                    buttons,
                    "confirm and abort can be pressed from this terminal"
                    if buttons
                    else "the console driver has no press_confirm()/press_abort(): this terminal cannot "
                    "confirm or abort through it",
                )
            )
        finally:
            close_safely(hardware)
        for check in checks:
            self.term.message("  " + check.line())
        verdicts = {c.name: c.verdict.value for c in checks}
        self.log.info("hardware_check", passed=not any(c.failed for c in checks), **verdicts)
        return not any(c.failed for c in checks)

    def wait_for_start(self) -> bool:
        self.term.message("Press Enter to start the procedure (the arm moves), or q to quit.")
        while True:
            for key in self.term.read_keys(UI_POLL_S):
                if key in CONFIRM_KEYS:
                    self.session.log_action("operator_start", key=key)
                    return True
                if key in QUIT_KEYS:
                    self.session.log_action("operator_quit", key=key, source=_key_source(key))
                    self.term.message("Quit before the start: nothing moved.")
                    return False
            self.term.pump()

    def run_procedure(self) -> int:
        thread = threading.Thread(target=self._execute, name="cranifsm-loop")
        thread.start()
        last_status_s = 0.0
        try:
            while thread.is_alive():
                for key in self.term.read_keys(UI_POLL_S):
                    self.on_key(key)
                self.term.pump()
                s = self.session.latest
                if s is None:
                    continue
                self.follow(s)
                now = time.monotonic()
                if self.session.status_feed is None and now - last_status_s >= STATUS_PERIOD_S:
                    last_status_s = now
                    self.term.status(format_status(s, self.limits, self.term.width))
        finally:
            if thread.is_alive():  # the UI failed: stop safely, end the run
                self.session.abort("error", "")
                self.session.stop_when_faulted()
            thread.join(JOIN_TIMEOUT_S)
        self.term.pump()
        feed = self.session.status_feed
        if feed is not None:
            self.log.info("status_view", sent=feed.sent, dropped=feed.dropped)
        elif self.session.latest is not None:
            self.term.status(format_status(self.session.latest, self.limits, self.term.width))
        self.term.end_status()
        return self.report()

    def _send_status(self, payload: bytes) -> bool:
        sink = self.run_handle.status_sink
        return sink is not None and sink(payload)

    def _stop_run(self) -> None:
        self.run_handle.stop()

    def _execute(self) -> None:
        try:
            self._result = self.run_handle.execute()
        except BaseException as exc:
            self._error = exc

    # ------------------------------------------------------------------ keys and steps
    def on_key(self, key: str) -> None:
        s = self.session.latest
        state = s.state if s is not None else State.IDLE
        if key in UNATTENDED_KEYS:
            self._unattended = _key_source(key)
        if state == State.FAULT:
            if key in QUIT_KEYS:
                self.session.quit(_key_source(key), key)
                self.term.message("Quit: the run ends in fault; the arm holds, the spindle is off.")
            elif key in CONFIRM_KEYS:
                self.acknowledge(key)
            else:
                self.term.message(f"Stopped (fault). {KEYS_FAULT}")
        elif state in ACTIVE_STATES:
            if key in ABORT_KEYS:
                self.session.abort(_key_source(key), key)
                self.term.message("ABORT: stopping the feed and the spindle; the arm holds.")
            elif key in CONFIRM_KEYS:
                if s is not None and s.awaiting == "confirm_alignment":
                    self.session.confirm_alignment(key)
                    self.term.message("Confirmed: insertion and alignment. Engagement starts.")
                else:
                    self.term.message("Nothing to confirm now.")

    def acknowledge(self, key: str) -> None:
        s = self.session.latest
        if not self._stop_reported or s is None:
            self.term.message("Wait: the stop is not confirmed yet.")
            return
        self.session.acknowledge(key)
        self._ack_at_s = s.t_s
        self.term.message("Acknowledged: a safe retraction starts if no fault condition is still present.")

    def follow(self, s: Any) -> None:
        """Say what the new step is; handle a fault's stop report and a refused acknowledgement."""
        if s.state == State.FAULT:
            if self._fault_t_s != s.fault_t_s:
                self._fault_t_s = s.fault_t_s
                self._stop_reported = False
                self._after_fault = True
                self._step = "fault"
                self.term.message(
                    f"FAULT {s.fault_code} in {s.fault_state} at t {s.fault_t_s:.2f} s: {s.fault_detail}. "
                    "The feed and the spindle are stopping; the arm holds."
                )
            report = self.session.safe_stop
            if not self._stop_reported and report is not None and report.fault_t_s == s.fault_t_s:
                self._stop_reported = True
                prefix = "Stopped" if report.confirmed else "STOP NOT CONFIRMED, check the arm and spindle"
                self.term.message(f"{prefix}: {report.text()}.")
                if self._unattended is not None:
                    self.session.quit(self._unattended, "")
                else:
                    self.term.message(
                        "Press Enter to acknowledge (safe retraction: spindle off, back into the burr hole "
                        "and up), or q to quit (the run ends here, the arm holds)."
                    )
            if self._ack_at_s is not None and s.t_s - self._ack_at_s >= ACK_RESPONSE_S:
                self._ack_at_s = None
                self.term.message(
                    "Acknowledgement refused: a fault condition is still present (see the log). "
                    "Clear it, then press Enter again; q quits."
                )
            return
        self._ack_at_s = None
        key = step_key(s.state, s.awaiting, self._after_fault)
        if key != self._step:
            self._step = key
            text = step_text(key, self.plan)
            if text is not None:
                self.term.message(text)

    # ------------------------------------------------------------------ the end
    def report(self) -> int:
        if isinstance(self._error, RecordingError):
            # The run was refused before its devices opened (a recording that cannot take its start):
            # bad input, as the CLI says it, one line and exit 2.
            self.log.error("procedure_refused", error=str(self._error))
            self.term.message(f"{PROG}: error: {self._error}")
            return EXIT_BAD_INPUT
        if self._error is not None:
            exc = self._error
            self.log.error("procedure_error", error=f"{type(exc).__name__}: {exc}")
            self.term.message(f"{PROG}: error: {type(exc).__name__}: {exc}")
            return EXIT_ERROR
        assert self._result is not None
        summary = self._result.summary
        final = summary["final_state"]
        code = EXIT_DONE if final == State.DONE else EXIT_FAULT
        faults = summary["faults"]
        self.term.message(
            f"Procedure ended: {final}. Milled {summary['milled_mm']:.2f} mm; {summary['duration_s']:.1f} s "
            f"of loop time."
        )
        for fault in faults:
            self.term.message(
                f"  fault {fault['code']} in {fault['state']} at t {fault['t_s']:.2f} s: {fault['detail']}"
            )
        if self.record_path is not None:
            self.term.message(f"Recording: {self.record_path} (cranifsm report {self.record_path})")
        self.log.info(
            "procedure_finished",
            final_state=final,
            faults=[f["code"] for f in faults],
            milled_mm=summary["milled_mm"],
            duration_s=summary["duration_s"],
            exit_status=code,
        )
        self.term.pump()
        self.term.message(f"Exit status {code}.")
        return code


@contextlib.contextmanager
def _signals(term: Terminal) -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP become keys for the UI thread (a safe stop), never an exception in
    the middle of the control loop; the previous handlers come back afterwards."""

    def handler(signum: int, _frame: FrameType | None) -> None:
        term.inject(KEY_SIGINT if signum == signal.SIGINT else KEY_SIGTERM)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _same_terminal(a: TextIO, b: TextIO) -> bool:
    try:
        return a.isatty() and b.isatty() and os.path.samestat(os.fstat(a.fileno()), os.fstat(b.fileno()))
    except (OSError, ValueError):
        return False


def _prepare(args: argparse.Namespace) -> PreparedRun:
    request = RunRequest(
        profile_path=args.profile,
        vref_mm_s=args.vref,
        controller=args.controller,
        seed=args.seed,
        hardware_path=args.hardware,
        realtime=args.realtime,
    )
    return prepare_guided(request)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    log_file: TextIO | None = None
    try:
        prepared = _prepare(args)
        record_path = recording_path(args, prepared.profile.species)
        if args.log_file is not None:
            try:
                log_file = open(args.log_file, "w", encoding="utf-8")  # noqa: SIM115 - closed below
            except OSError as exc:
                raise InputError("--log-file", str(args.log_file), exc.strerror or str(exc)) from None
    except InputError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    term = Terminal(sys.stdin.fileno(), sys.stdout)
    stream: Any = log_file
    if stream is None:
        stream = term.log_stream(sys.stderr) if _same_terminal(sys.stdout, sys.stderr) else sys.stderr
    configure(json_lines=args.log_json, stream=stream)
    try:
        with term, _signals(term):
            return Guide(prepared, term, args.realtime, record_path).run()
    except Exception as exc:
        print(f"{PROG}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    finally:
        if log_file is not None:
            log_file.close()


if __name__ == "__main__":
    sys.exit(main())
