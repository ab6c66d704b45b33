"""cranifsm.loop.realtime: the policy logic with the OS calls injected, and one real call of each on this
machine (whichever way the OS answers, the report must say what really happened)."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from structlog.testing import capture_logs

from cranifsm.cli import main
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_BAD_INPUT
from cranifsm.loop import realtime
from cranifsm.loop.clock import WallClock
from cranifsm.loop.realtime import (
    LOOP_PRIORITY,
    MCL_CURRENT,
    OsCalls,
    RealtimeNotPermittedError,
    apply_realtime,
    choose_cpu,
    claim_cpu_file,
    cpu_preference,
    parse_cpu_list,
)
from cranifsm.profiles import Loop
from cranifsm.runtime.request import REPO_ROOT

TID = 4242


@dataclass
class FakeOs:
    """A thread's scheduling, CPU set and the process's memory lock, with switchable refusals."""

    cpus: set[int] = field(default_factory=lambda: {0, 1, 2, 3})
    isolated: set[int] = field(default_factory=set)
    policy: int = os.SCHED_OTHER
    priority: int = 0
    affinity: set[int] = field(default_factory=lambda: {0, 1, 2, 3})
    locked_flags: int = 0
    refuse_fifo: bool = False
    refuse_mlock: bool = False
    refuse_affinity: bool = False
    claimed: set[int] = field(default_factory=set)
    """CPUs another loop holds (``OsCalls.claim_cpu`` refuses them)."""
    calls: list[str] = field(default_factory=list)

    def os_calls(self) -> OsCalls:
        return OsCalls(
            get_scheduler=lambda tid: self.policy,
            get_param=lambda tid: self.priority,
            set_scheduler=self._set_scheduler,
            get_affinity=lambda tid: set(self.affinity),
            set_affinity=self._set_affinity,
            mlockall=self._mlockall,
            munlockall=self._munlockall,
            isolated_cpus=lambda: set(self.isolated),
            thread_id=lambda: TID,
            claim_cpu=self._claim_cpu,
        )

    def _claim_cpu(self, cpu: int) -> Callable[[], None] | None:
        if cpu in self.claimed:
            return None
        self.claimed.add(cpu)
        self.calls.append(f"claim {cpu}")
        return lambda: self._release(cpu)

    def _release(self, cpu: int) -> None:
        self.calls.append(f"release {cpu}")
        self.claimed.discard(cpu)

    def _set_scheduler(self, tid: int, policy: int, priority: int) -> None:
        assert tid == TID
        self.calls.append(f"sched {policy} {priority}")
        if self.refuse_fifo and policy == os.SCHED_FIFO:
            raise OSError(errno.EPERM, "Operation not permitted")
        self.policy, self.priority = policy, priority

    def _set_affinity(self, tid: int, cpus: set[int]) -> None:
        assert tid == TID
        self.calls.append(f"affinity {sorted(cpus)}")
        if self.refuse_affinity:
            raise OSError(errno.EINVAL, "Invalid argument")
        self.affinity = set(cpus)

    def _mlockall(self, flags: int) -> None:
        self.calls.append(f"mlockall {flags}")
        if self.refuse_mlock:
            raise OSError(errno.ENOMEM, "Cannot allocate memory")
        self.locked_flags = flags

    def _munlockall(self) -> None:
        self.calls.append("munlockall")
        self.locked_flags = 0


@pytest.fixture(autouse=True)
def _nothing_left_applied() -> Iterator[None]:
    yield
    realtime.restore()


def test_try_applies_all_three_when_permitted_and_restore_undoes_them() -> None:
    fake = FakeOs()
    report = apply_realtime("try", fake.os_calls())
    assert (fake.policy, fake.priority) == (os.SCHED_FIFO, LOOP_PRIORITY)
    assert fake.locked_flags == MCL_CURRENT
    assert fake.affinity == {3}
    assert report.refused == ()
    assert [m.applied for m in report.measures] == [True, True, True]
    realtime.restore()
    assert (fake.policy, fake.priority) == (os.SCHED_OTHER, 0)
    assert fake.affinity == {0, 1, 2, 3}
    assert fake.locked_flags == 0


def test_off_makes_no_call() -> None:
    fake = FakeOs()
    report = apply_realtime("off", fake.os_calls())
    assert fake.calls == []
    assert report.measures == ()


def test_try_goes_on_without_what_was_refused_and_logs_one_warning() -> None:
    fake = FakeOs(refuse_fifo=True)
    with capture_logs() as logs:
        report = apply_realtime("try", fake.os_calls())
    assert fake.policy == os.SCHED_OTHER  # refused: unchanged
    assert fake.locked_flags and fake.affinity == {3}  # the others still applied
    assert [m.name for m in report.refused] == ["sched_fifo"]
    assert "EPERM" in report.refused[0].detail and "CAP_SYS_NICE" in report.refused[0].detail
    assert [(e["event"], e["log_level"]) for e in logs] == [("realtime_not_permitted", "warning")]
    assert logs[0]["sched_fifo"].startswith("refused: EPERM")


def test_enforce_raises_one_line_naming_the_key_and_undoes_what_it_applied() -> None:
    fake = FakeOs(refuse_affinity=True)
    with pytest.raises(RealtimeNotPermittedError) as err:
        apply_realtime("enforce", fake.os_calls())
    message = str(err.value)
    assert isinstance(err.value, InputError)  # exit status 2 (cranifsm.cli)
    assert "\n" not in message and "loop.realtime" in message and "affinity: EINVAL" in message
    # The memory lock and SCHED_FIFO had been applied: both are undone.
    assert (fake.policy, fake.priority, fake.locked_flags) == (os.SCHED_OTHER, 0, 0)
    assert fake.calls[-2:] == ["sched 0 0", "munlockall"]


def test_enforce_refuses_an_unlocked_memory_before_touching_the_thread() -> None:
    """The memory lock comes first (``lock_memory``, before the watchdog starts); refused under
    "enforce", nothing else is tried."""
    fake = FakeOs(refuse_mlock=True)
    with pytest.raises(RealtimeNotPermittedError, match="mlockall: ENOMEM"):
        realtime.lock_memory("enforce", fake.os_calls())
    assert fake.calls == ["mlockall 1"]


def test_the_memory_locked_ahead_is_reported_and_not_locked_twice() -> None:
    fake = FakeOs()
    ahead = realtime.lock_memory("try", fake.os_calls())
    assert ahead is not None and ahead.applied and fake.calls == ["mlockall 1"]
    report = apply_realtime("try", fake.os_calls())
    assert report.memory is ahead
    assert [c for c in fake.calls if c.startswith("mlockall")] == ["mlockall 1"]
    assert report.refused == () and fake.policy == os.SCHED_FIFO


def test_enforce_passes_when_everything_is_permitted() -> None:
    fake = FakeOs()
    assert apply_realtime("enforce", fake.os_calls()).refused == ()


def test_a_refused_memory_lock_is_reported_with_how_to_permit_it() -> None:
    fake = FakeOs(refuse_mlock=True)
    report = apply_realtime("try", fake.os_calls())
    assert report.memory is not None and report.memory.refused
    assert "ENOMEM" in report.memory.detail and "ulimit -l unlimited" in report.memory.detail
    assert fake.locked_flags == 0 and fake.policy == os.SCHED_FIFO


def test_a_refused_affinity_is_reported_and_the_cpu_set_kept() -> None:
    fake = FakeOs(refuse_affinity=True)
    report = apply_realtime("try", fake.os_calls())
    assert report.affinity is not None and report.affinity.refused
    assert fake.affinity == {0, 1, 2, 3}


def test_one_usable_cpu_skips_the_affinity_without_a_refusal() -> None:
    fake = FakeOs(affinity={2})
    report = apply_realtime("enforce", fake.os_calls())
    assert report.affinity is not None and report.affinity.skipped and not report.affinity.refused
    assert not any(c.startswith("affinity") for c in fake.calls)


@pytest.mark.parametrize(
    ("allowed", "isolated", "cpu"),
    [
        ({0, 1}, set(), 1),  # the last of the usable CPUs
        ({0, 1, 2, 3}, {2}, 2),  # an isolated one first
        ({0, 1, 2, 3}, {2, 3, 6}, 3),  # the last isolated one the process may use
        ({0, 1}, {5}, 1),  # isolated CPUs outside the set do not count
        ({3}, set(), None),  # nothing to choose
    ],
)
def test_choose_cpu(allowed: set[int], isolated: set[int], cpu: int | None) -> None:
    assert choose_cpu(allowed, isolated) == cpu


@pytest.mark.parametrize(
    ("allowed", "isolated", "taken", "cpu"),
    [
        ({0, 1}, set(), {1}, 0),  # the second loop of a 2-CPU machine: the other CPU, not a shared one
        ({0, 1, 2, 3}, {2, 3}, {3}, 2),  # the next isolated CPU
        ({0, 1, 2, 3}, {3}, {3}, 2),  # every isolated one taken: the highest of the others
        ({0, 1}, set(), {0, 1}, 1),  # all taken: shared, the first choice
    ],
)
def test_choose_cpu_skips_the_cpus_other_loops_hold(
    allowed: set[int], isolated: set[int], taken: set[int], cpu: int
) -> None:
    assert choose_cpu(allowed, isolated, frozenset(taken)) == cpu


def test_cpu_preference_is_isolated_first_then_the_rest_highest_first() -> None:
    assert cpu_preference({0, 1, 2, 3, 4}, {1, 3, 7}) == [3, 1, 4, 2, 0]


def test_a_second_loop_takes_another_cpu_and_the_first_cpu_is_free_again_after_restore() -> None:
    fake = FakeOs(cpus={0, 1}, affinity={0, 1}, claimed={1})  # another loop runs on CPU 1
    report = apply_realtime("try", fake.os_calls())
    assert fake.affinity == {0}
    assert report.affinity is not None and report.affinity.detail == "CPU 0 of [0, 1]"
    realtime.restore()
    assert fake.claimed == {1}
    assert fake.calls.index("release 0") > fake.calls.index("affinity [0, 1]")  # back on both, then freed


def test_when_every_cpu_is_claimed_the_loop_shares_the_first_and_says_so() -> None:
    fake = FakeOs(cpus={0, 1}, affinity={0, 1}, claimed={0, 1})
    report = apply_realtime("try", fake.os_calls())
    assert fake.affinity == {1}
    assert report.affinity is not None and report.affinity.applied
    assert "another cranifsm loop's: shared" in report.affinity.detail


def test_an_affinity_the_caller_set_is_honoured() -> None:
    fake = FakeOs(affinity={0, 2})  # taskset -c 0,2
    apply_realtime("try", fake.os_calls())
    assert fake.affinity == {2}


def test_the_cpu_claim_file_is_exclusive_and_the_kernel_drops_it_with_its_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    release = claim_cpu_file(7)
    assert release is not None
    assert claim_cpu_file(7) is None  # held (flock is per open file, so even by this process)
    assert claim_cpu_file(6) is not None
    release()
    again = claim_cpu_file(7)
    assert again is not None
    again()
    # Another process holds it until it dies, by kill -9 too.
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, tempfile; tempfile.tempdir = sys.argv[1]\n"
            "from cranifsm.loop.realtime import claim_cpu_file\n"
            "assert claim_cpu_file(7) is not None; print('held', flush=True); sys.stdin.read()",
            str(tmp_path),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        assert claim_cpu_file(7) is None
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    after = claim_cpu_file(7)
    assert after is not None
    after()


def test_parse_cpu_list() -> None:
    assert parse_cpu_list("0-2,5\n") == {0, 1, 2, 5}
    assert parse_cpu_list("\n") == set()


def test_unknown_policy_is_rejected() -> None:
    with pytest.raises(ValueError, match="enforce, try, off"):
        apply_realtime("sometimes", FakeOs().os_calls())


def test_the_hardware_profile_key_defaults_to_try_and_takes_only_the_three() -> None:
    assert Loop().realtime == "try"
    assert Loop(realtime="enforce").realtime == "enforce"
    with pytest.raises(ValueError):
        Loop(realtime="always")  # type: ignore[arg-type]


def test_the_wall_clock_locks_memory_when_built_and_applies_the_rest_at_start(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import cranifsm.loop.clock as clock_module

    calls: list[str] = []
    monkeypatch.setattr(clock_module, "lock_memory", lambda policy: calls.append(f"lock {policy}"))
    monkeypatch.setattr(
        clock_module,
        "apply_realtime",
        lambda policy: calls.append(f"apply {policy}") or realtime.RealtimeReport(policy),
    )
    clock = WallClock(0.005, realtime="try")
    assert calls == ["lock try"]  # before the loop starts (and its watchdog)
    clock.start()
    assert calls == ["lock try", "apply try"]
    assert clock.realtime_report is not None and clock.realtime_report.policy == "try"


def test_a_wall_clock_without_a_policy_does_nothing() -> None:
    fake = FakeOs()
    original = realtime.system_calls
    realtime.system_calls = fake.os_calls  # type: ignore[assignment]
    try:
        clock = WallClock(0.005)
        clock.start()
    finally:
        realtime.system_calls = original  # type: ignore[assignment]
    assert fake.calls == [] and clock.realtime_report == realtime.RealtimeReport("off")


# ----------------------------------------------------------------------------- this machine, for real
def test_one_real_call_of_each_reports_what_the_os_did() -> None:
    """On a thread of its own (scheduling and CPU set are per thread): what the report says was applied
    is what the OS now shows, what it says was refused is unchanged; ``restore`` puts it all back."""
    seen: dict[str, object] = {}

    def body() -> None:
        before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
        report = apply_realtime("try")
        seen["report"] = report
        seen["during"] = (
            os.sched_getscheduler(0),
            os.sched_getparam(0).sched_priority,
            os.sched_getaffinity(0),
        )
        realtime.restore()
        seen["before"], seen["after"] = before, (os.sched_getscheduler(0), os.sched_getaffinity(0))

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    report = seen["report"]
    assert isinstance(report, realtime.RealtimeReport)
    policy, priority, cpus = seen["during"]  # type: ignore[misc]
    before_policy, before_cpus = seen["before"]  # type: ignore[misc]
    assert report.scheduling is not None and report.affinity is not None and report.memory is not None
    if report.scheduling.applied:
        assert (policy, priority) == (os.SCHED_FIFO, LOOP_PRIORITY)
    else:
        assert policy == before_policy
    if report.affinity.applied:
        assert len(cpus) == 1 and cpus <= before_cpus
    else:
        assert cpus == before_cpus
    assert seen["after"] == seen["before"]
    print("this machine:", report.as_dict())


# ----------------------------------------------------------------------------- through the command line
def test_enforce_refused_ends_a_realtime_run_with_exit_2_before_the_first_tick(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (REPO_ROOT / "profiles" / "hardware" / "sim.toml").read_text()
    hardware = tmp_path / "enforce.toml"
    hardware.write_text(text.replace("rate_hz = 200.0", 'rate_hz = 200.0\nrealtime = "enforce"'))
    fake = FakeOs(refuse_fifo=True)
    monkeypatch.setattr(realtime, "system_calls", fake.os_calls)
    args = ["--quiet", "simulate", "--profile", str(REPO_ROOT / "profiles" / "dog.toml"), "--vref", "0.1"]
    status = main([*args, "--hardware", str(hardware), "--realtime"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == EXIT_BAD_INPUT
    assert len(err) == 1 and "loop.realtime" in err[0] and "sched_fifo: EPERM" in err[0]
    assert (fake.policy, fake.affinity, fake.locked_flags) == (os.SCHED_OTHER, {0, 1, 2, 3}, 0)
