"""The watchdog: stepped with a fake clock, then for real on its own thread against a control loop
that hangs, and through the real simulated pipeline (``cranifsm.run.execute``'s wiring) with a milling
controller that blocks.

Reaction bound under test (safety/watchdog.py): the stop actions run at most ``timeout_s + poll_s``
after the last kick, plus the time the OS takes to wake the thread; this file allows
``SCHEDULING_MARGIN_S`` for that on a loaded two-core test machine.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from safety.watchdog import DEFAULT_POLL_FRACTION, Watchdog

SCHEDULING_MARGIN_S = 0.05
"""Allowed on top of timeout + poll for the OS to wake the watchdog's thread."""


class FakeClock:
    def __init__(self, t_s: float = 100.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        self.t_s += dt_s


class Recorder:
    """A stop action that counts and timestamps its calls (and can raise)."""

    def __init__(
        self, name: str, clock: Callable[[], float] = time.monotonic, error: BaseException | None = None
    ):
        self.name = name
        self.clock = clock
        self.error = error
        self.calls: list[float] = []
        self.threads: list[str] = []
        self.called = threading.Event()

    def __call__(self) -> None:
        self.calls.append(self.clock())
        self.threads.append(threading.current_thread().name)
        self.called.set()
        if self.error is not None:
            raise self.error


# ---------------------------------------------------------------------- fake clock
def fake_watchdog(timeout_s: float = 0.1, *actions: Recorder) -> tuple[Watchdog, FakeClock, list[Recorder]]:
    clock = FakeClock()
    recorders = list(actions) or [Recorder("hold", clock), Recorder("stop", clock)]
    return Watchdog(timeout_s, recorders, clock=clock), clock, recorders


def test_no_trip_while_kicked() -> None:
    wd, clock, (hold, stop) = fake_watchdog(0.1)
    for _ in range(1000):  # 100 s of kicks every 0.1 s, exactly at the timeout
        clock.advance(0.1)
        assert wd.check() is False
        wd.kick()
    assert not wd.tripped and hold.calls == [] and stop.calls == []


def test_trips_once_just_after_the_timeout() -> None:
    wd, clock, (hold, stop) = fake_watchdog(0.1)
    wd.kick()
    clock.advance(0.1)
    assert wd.check() is False  # exactly at the timeout: still fine
    clock.advance(1e-6)
    assert wd.check() is True
    assert wd.tripped
    assert hold.calls == [clock.t_s] and stop.calls == [clock.t_s]
    assert wd.stalled_s == pytest.approx(0.100001)
    for _ in range(10):
        clock.advance(1.0)
        assert wd.check() is True
    assert len(hold.calls) == 1 and len(stop.calls) == 1  # once


def test_calls_every_stop_action_even_if_one_raises() -> None:
    clock = FakeClock()
    boom = RuntimeError("arm driver broke")
    interrupt = KeyboardInterrupt()
    first = Recorder("first", clock, error=boom)
    second = Recorder("second", clock)
    third = Recorder("third", clock, error=interrupt)
    fourth = Recorder("fourth", clock)
    wd = Watchdog(0.1, [first, second, third, fourth], clock=clock)
    clock.advance(0.2)
    assert wd.check() is True
    assert [len(r.calls) for r in (first, second, third, fourth)] == [1, 1, 1, 1]
    assert wd.action_errors == [boom, interrupt]


def test_stays_tripped_until_reset_and_kicks_do_not_clear_it() -> None:
    wd, clock, (hold, stop) = fake_watchdog(0.1)
    clock.advance(0.5)
    assert wd.check()
    assert len(stop.calls) == 1
    for _ in range(20):
        wd.kick()
        clock.advance(0.01)
        assert wd.check() is True and wd.tripped
    assert len(hold.calls) == 1 and len(stop.calls) == 1


def test_reset_re_arms() -> None:
    wd, clock, (hold, stop) = fake_watchdog(0.1)
    clock.advance(0.5)
    assert wd.check()
    clock.advance(10.0)
    wd.reset()  # the kick timer restarts now, not at the old kick
    assert not wd.tripped
    assert wd.check() is False
    for _ in range(50):
        clock.advance(0.05)
        wd.kick()
        assert wd.check() is False
    clock.advance(0.1 + 1e-6)
    assert wd.check() is True
    assert len(hold.calls) == 2 and len(stop.calls) == 2
    assert wd.stalled_s == pytest.approx(0.100001)


def test_start_restarts_the_kick_timer() -> None:
    """Built long before the loop starts: start() must not trip on the time spent in between."""
    clock = FakeClock()
    hold = Recorder("hold", clock)
    wd = Watchdog(0.1, [hold], clock=clock, poll_s=0.001)
    clock.advance(60.0)
    wd.start()
    try:
        time.sleep(0.05)  # ~50 polls on a clock that does not move
        assert not wd.tripped and hold.calls == []
        clock.advance(0.2)
        assert hold.called.wait(5.0)
        assert hold.threads == ["cranifsm-watchdog"]
    finally:
        wd.stop()


def test_poll_defaults_to_a_tenth_of_the_timeout() -> None:
    assert Watchdog(0.5, []).poll_s == pytest.approx(0.5 * DEFAULT_POLL_FRACTION)
    assert Watchdog(0.5, [], poll_s=0.02).poll_s == 0.02


@pytest.mark.parametrize("timeout_s", [0.0, -1.0, float("nan")])
def test_refuses_a_timeout_that_is_not_positive(timeout_s: float) -> None:
    with pytest.raises(ValueError):
        Watchdog(timeout_s, [])


def test_stop_without_start_is_harmless() -> None:
    Watchdog(0.1, []).stop()


def test_stop_returns_only_once_the_thread_has_ended() -> None:
    """After stop() no check can run any more (a late trip would stop a procedure that has ended)."""
    wd = Watchdog(10.0, [], poll_s=0.001)
    before = set(threading.enumerate())
    wd.start()
    started = [t for t in set(threading.enumerate()) - before if t.name == "cranifsm-watchdog"]
    assert len(started) == 1
    wd.stop()
    assert not started[0].is_alive()


# ---------------------------------------------------------------------- a real loop that hangs
@dataclass
class HangingLoop:
    """A control loop on its own thread: kicks every ``period_s`` for ``ticks`` ticks, then its tick's
    work blocks on ``hang`` (never set by the loop itself)."""

    watchdog: Watchdog
    ticks: int
    period_s: float = 0.005
    hang: threading.Event = field(default_factory=threading.Event)
    hanging: threading.Event = field(default_factory=threading.Event)
    kicks: list[float] = field(default_factory=list)
    returned: bool = False

    def run(self) -> None:
        for _ in range(self.ticks):
            time.sleep(self.period_s)  # the tick's work
            self.kicks.append(time.monotonic())  # taken before the kick: never later than it
            self.watchdog.kick()
        self.hanging.set()
        self.hang.wait()  # a hang inside the next tick
        self.returned = True


@pytest.mark.timeout(30)
def test_real_watchdog_stops_a_hung_loop_within_timeout_plus_poll() -> None:
    timeout_s = 0.1
    hold, stop = Recorder("hold"), Recorder("stop")
    watchdog = Watchdog(timeout_s, [hold, stop])
    loop = HangingLoop(watchdog, ticks=60)  # 0.3 s of healthy ticks: longer than the timeout
    thread = threading.Thread(target=loop.run, name="loop", daemon=True)
    watchdog.start()
    thread.start()
    try:
        assert loop.hanging.wait(10.0)
        assert not watchdog.tripped, "tripped while the loop was still kicking"
        assert hold.called.wait(5.0) and stop.called.wait(5.0)
        assert thread.is_alive() and not loop.returned  # the loop never came back on its own
        last_kick = loop.kicks[-1]
        bound = timeout_s + watchdog.poll_s + SCHEDULING_MARGIN_S
        for action in (hold, stop):
            assert action.threads == ["cranifsm-watchdog"]
            reaction = action.calls[0] - last_kick
            assert timeout_s < reaction <= bound, f"{action.name} after {reaction * 1000:.1f} ms"
        time.sleep(0.05)
        assert len(hold.calls) == 1 and len(stop.calls) == 1
    finally:
        loop.hang.set()
        thread.join(5.0)
        watchdog.stop()
    assert loop.returned and not thread.is_alive()


# ---------------------------------------------------------------------- through the real pipeline
REPO = Path(__file__).resolve().parents[3]
PIPELINE_TIMEOUT_S = 0.25
"""The simulated clock runs ticks as fast as the CPU allows (well under 1 ms each); 0.25 s keeps a
busy two-core machine from tripping the watchdog before the hang, while staying far below the 1 s a
simulated run uses."""


class KickRecordingWatchdog(Watchdog):
    def kick(self) -> None:
        self.last_kick_s = time.monotonic()  # before the kick itself: never later than it
        super().kick()


class BlockingController:
    """A real milling controller whose ``block_at``-th ``mill()`` call hangs until ``release`` is set.
    Just before hanging it snapshots what the loop last wrote to the simulated devices."""

    def __init__(self, inner: Any, block_at: int, snapshot: Callable[[], dict[str, Any]]) -> None:
        self.inner = inner
        self.name = inner.name
        self.block_at = block_at
        self.snapshot = snapshot
        self.mill_calls = 0
        self.at_block: dict[str, Any] = {}
        self.blocked = threading.Event()
        self.release = threading.Event()

    def reset(self, t_s: float) -> None:
        self.inner.reset(t_s)

    def engage(self, t_s: float, vertical_n: float) -> float:
        return self.inner.engage(t_s, vertical_n)

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> Any:
        self.mill_calls += 1
        if self.mill_calls == self.block_at:
            self.at_block = self.snapshot()
            self.blocked.set()
            self.release.wait()
        return self.inner.mill(t_s, feed_n, vertical_n)


@dataclass
class PipelineRun:
    hardware: Any
    world: Any
    loop: Any
    procedure: Any
    watchdog: KickRecordingWatchdog
    controller: BlockingController
    hold: Recorder
    stop: Recorder
    writes: list[tuple[float, str, Any, bool]]
    """(monotonic time, "arm" or "cutter", what, watchdog tripped at the time) of every loop write."""
    error: BaseException | None = None
    thread: threading.Thread | None = None

    def run(self) -> None:
        """``execute``'s run: the loop run (it starts and stops its watchdog), devices stopped and closed."""
        try:
            self.loop.run()
        except BaseException as exc:
            self.error = exc
        finally:
            self.hardware.arm.hold()
            self.hardware.cutter.stop()
            self.hardware.close()

    def start(self) -> None:
        self.thread = threading.Thread(target=self.run, name="control-loop", daemon=True)
        self.thread.start()

    def finish(self) -> None:
        self.controller.release.set()
        assert self.thread is not None
        self.thread.join(30.0)
        assert not self.thread.is_alive()


def build_pipeline(block_at_mill_call: int, timeout_s: float = PIPELINE_TIMEOUT_S) -> PipelineRun:
    """The wiring of ``cranifsm.run.execute`` (copied; simulated hardware, simulated clock), with the
    milling controller wrapped in a ``BlockingController`` and the watchdog's stop actions (the arm's
    ``hold`` and the cutter box's ``stop``, as in ``execute``) wrapped in recorders."""
    from cranifsm.clock import SimClock
    from cranifsm.control import registry as controllers
    from cranifsm.loop import ControlLoop, InjectableController, LoopOptions
    from cranifsm.motion.frame import PathFrame
    from cranifsm.motion.kinematics import ResolvedRateController, diagonal_gain_1_s
    from cranifsm.motion.reference import Motion
    from cranifsm.procedure import Procedure
    from cranifsm.record import RunRecord
    from cranifsm.run import RunRequest, prepare
    from cranifsm.sensing import ForceTare, Sensing
    from drivers.registry import DriverSession, open_hardware
    from drivers.world import WorldSetup
    from safety.gate import CommandGate
    from safety.monitor import MonitorConfig, SafetyMonitor

    prepared = prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.1))
    req = prepared.request
    hw_profile = prepared.hardware
    assert hw_profile.simulated
    model = hw_profile.arm.model()
    rate_hz = hw_profile.loop.rate_hz
    period_s = 1.0 / rate_hz
    setup = hw_profile.setup
    world_setup = WorldSetup(
        skull=prepared.skull,
        scenario=prepared.scenario,
        entry_point_m=setup.entry_point_m,
        feed_direction=setup.feed_direction,
        seed=req.seed,
        loop_rate_hz=rate_hz,
    )
    session = DriverSession(arm_model=model, loop_rate_hz=rate_hz, world=world_setup, seed=req.seed)
    roles = {role: (name, hw_profile.role_options(role)) for role, name in hw_profile.drivers.items()}
    hardware = open_hardware(roles, session)
    record = RunRecord()
    world = hardware.world

    def emit(event: str, t_s: float, values: dict[str, Any]) -> None:
        record.add_event(event, t_s, values)
        if event == "state_entered" and world is not None:
            world.enter_phase(values["state"], t_s)

    frame = PathFrame(setup.entry_point_m, setup.feed_direction)
    limits = prepared.profile.limits
    rr_gains = prepared.profile.controller.resolved_rate
    resolved_rate = ResolvedRateController(
        model,
        diagonal_gain_1_s(rr_gains.position_gain_per_s, rr_gains.orientation_gain_per_s),
        max_velocity_rad_s=np.minimum(model.max_velocity_rad_s, limits.joint_velocity_limit_rad_s),
    )
    tare = ForceTare()

    def snapshot() -> dict[str, Any]:
        return {
            "t": time.monotonic(),
            "arm_command": world.arm.command_rad_s,
            "spindle_command": world.spindle.command,
            "spindle_enabled": world.spindle.enabled,
            "tripped": watchdog.tripped,
            "state": procedure.state,
        }

    blocking = BlockingController(
        controllers.build(req.controller, prepared.controller_settings, prepared.config.setpoints, period_s),
        block_at_mill_call,
        snapshot,
    )
    controller = InjectableController(blocking)
    procedure = Procedure(prepared.config, controller, Motion(frame, resolved_rate), tare, period_s, emit)
    monitor = SafetyMonitor(
        MonitorConfig(
            feed_force_limit_n=limits.feed_force_limit_n,
            vertical_force_limit_n=limits.vertical_force_limit_n,
            sensor_period_s=1.0 / hardware.force_sensor.rate_hz,
            loop_period_s=period_s,
            spindle_at_speed_fraction=prepared.profile.engagement.at_speed_fraction,
            vertical_travel_limit_mm=limits.vertical_travel_limit_mm,
            arm_time_constant_s=hw_profile.arm.time_constant_s,
        )
    )
    gate = CommandGate(
        joint_velocity_limit_rad_s=limits.joint_velocity_limit_rad_s,
        feed_velocity_limit_mm_s=limits.feed_velocity_limit_mm_s,
        feed_force_limit_n=limits.feed_force_limit_n,
    )
    clock = SimClock(period_s)
    world.enter_phase("idle", 0.0)
    options = LoopOptions()
    options.watchdog_timeout_s = timeout_s
    hold, stop = Recorder("arm.hold"), Recorder("cutter.stop")

    def watchdog_hold() -> None:
        hold()
        hardware.arm.hold()

    def watchdog_stop() -> None:
        stop()
        hardware.cutter.stop()

    watchdog = KickRecordingWatchdog(options.watchdog_timeout_s, (watchdog_hold, watchdog_stop))
    sensing = Sensing(hardware, model, frame, tare)
    loop = ControlLoop(
        hardware,
        sensing,
        monitor,
        procedure,
        controller,
        gate,
        record,
        clock,
        options,
        watchdog=watchdog,
        emit=emit,
    )

    # Record every write the loop makes (the watchdog calls the drivers' hold/stop, not these).
    writes: list[tuple[float, str, Any, bool]] = []
    arm_command, cutter_command = hardware.arm.command_velocity, hardware.cutter.command

    def record_arm(command: Any) -> None:
        writes.append(
            (time.monotonic(), "arm", np.asarray(command.joint_velocities_rad_s).copy(), watchdog.tripped)
        )
        arm_command(command)

    def record_cutter(command: Any) -> None:
        writes.append(
            (time.monotonic(), "cutter", (command.enabled, command.spindle_speed_rpm), watchdog.tripped)
        )
        cutter_command(command)

    hardware.arm.command_velocity = record_arm
    hardware.cutter.command = record_cutter
    return PipelineRun(hardware, world, loop, procedure, watchdog, blocking, hold, stop, writes)


@pytest.mark.timeout(60)
def test_watchdog_holds_the_simulated_arm_and_stops_the_spindle_while_the_loop_hangs() -> None:
    run = build_pipeline(block_at_mill_call=200)  # 1 s into milling
    run.start()
    try:
        assert run.controller.blocked.wait(40.0), f"never reached milling: {run.procedure.state}, {run.error}"
        before = run.controller.at_block
        # The tick before the hang wrote motion and the spindle; the watchdog had not tripped.
        assert before["state"] == "milling" and not before["tripped"]
        assert any(v != 0.0 for v in before["arm_command"])
        assert before["spindle_command"][0] is True and before["spindle_enabled"]

        assert run.hold.called.wait(10.0) and run.stop.called.wait(10.0)
        # The loop is still stuck inside mill(): only the watchdog can have stopped the devices.
        assert run.thread is not None and run.thread.is_alive()
        assert not run.controller.release.is_set()
        world = run.world
        assert world.arm.command_rad_s == (0.0,) * world.arm.dof  # told to hold
        assert world.spindle.command[0] is False  # quick-stopped
        assert not world.spindle.enabled
        assert run.hold.threads == ["cranifsm-watchdog"] and run.stop.threads == ["cranifsm-watchdog"]

        bound = PIPELINE_TIMEOUT_S + run.watchdog.poll_s + SCHEDULING_MARGIN_S
        for action in (run.hold, run.stop):
            reaction = action.calls[0] - run.watchdog.last_kick_s
            assert PIPELINE_TIMEOUT_S < reaction <= bound, f"{action.name} after {reaction * 1000:.1f} ms"
        assert run.watchdog.stalled_s > PIPELINE_TIMEOUT_S
    finally:
        run.finish()

    # Released, the loop latches the watchdog's trip as loop_overrun and ends in fault.
    assert run.error is None, run.error
    assert run.procedure.state == "fault"
    assert run.procedure.faults[0].code == "loop_overrun"
    assert "watchdog" in run.procedure.faults[0].detail
    # The safety monitor holds the latch too: the gate stays latched until an acknowledgement.
    assert run.loop.monitor.latched == "loop_overrun"
    # The run stopped its watchdog on the way out: no watchdog thread outlives it.
    assert not any(t.name == "cranifsm-watchdog" and t.is_alive() for t in threading.enumerate())
    assert len(run.hold.calls) == 1 and len(run.stop.calls) == 1


@pytest.mark.timeout(60)
def test_no_motion_or_spindle_write_after_the_watchdog_tripped() -> None:
    run = build_pipeline(block_at_mill_call=200)
    run.start()
    try:
        assert run.controller.blocked.wait(40.0), f"never reached milling: {run.procedure.state}, {run.error}"
        assert run.hold.called.wait(10.0) and run.stop.called.wait(10.0)
    finally:
        run.finish()
    assert run.error is None, run.error
    after_trip = [(kind, what) for _, kind, what, tripped in run.writes if tripped]
    motion = [what for kind, what in after_trip if kind == "arm" and np.any(what != 0.0)]
    spindle_on = [what for kind, what in after_trip if kind == "cutter" and what[0]]
    assert motion == [] and spindle_on == [], (motion[:1], spindle_on[:1])


def test_the_collection_before_the_first_tick_does_not_trip_the_watchdog(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """ControlLoop.run collects garbage before its first tick; on a large heap that takes longer than a
    real-time timeout. The watchdog supervises ticks, so it starts after the collection."""
    import gc

    import cranifsm.loop
    from cranifsm.loop import LoopOptions
    from cranifsm.run import RunRequest, execute, prepare

    collect = gc.collect

    def slow_collect(*args: Any) -> int:
        time.sleep(0.3)  # six timeouts of the watchdog below
        return collect(*args)

    monkeypatch.setattr(cranifsm.loop.gc, "collect", slow_collect)
    options = LoopOptions(end_at_s=0.5, watchdog_timeout_s=0.05)
    result = execute(prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.1)), options=options)
    assert result.summary["faults"] == []
