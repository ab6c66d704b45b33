"""Real-time scheduling for the control loop's thread, where the OS permits it (as libfranka and
ros2_control do): SCHED_FIFO, locked memory, one CPU. The garbage collector is frozen by the loop itself
(``cranifsm.loop.ControlLoop.run``).

``apply_realtime(policy)`` is called on the loop's thread at the loop's start (``WallClock.start``, so
only ``--realtime`` runs, and after the watchdog's thread has started: a thread inherits its creator's
scheduling and CPU set, and a watchdog pinned to the loop's CPU under the loop's SCHED_FIFO could not
run while a hung loop spins). The memory lock, process-wide and slow, is taken earlier by
``lock_memory(policy)`` (``WallClock``'s constructor, before the watchdog starts; see there). Three
measures, each independent; ``apply_realtime`` returns a :class:`RealtimeReport` of what was applied
and why not:

* **SCHED_FIFO at** ``LOOP_PRIORITY`` for the calling thread (``os.sched_setscheduler``). Needs root or
  CAP_SYS_NICE, or an ``rtprio`` limit (``ulimit -r``) of at least the priority.
* **Locked memory**, ``mlockall(MCL_CURRENT)`` through libc: every page the process has at the loop's
  start (interpreter, modules, profiles, drivers, the frozen heap) is resident and stays so. Not
  MCL_FUTURE: it makes every later mapping fault in whole at once on the thread that maps it (a
  thread's 8 MB stack, Python's arenas, numpy buffers, the recorder's chunks), and here it made the
  first ticks 13–16 ms long, a ``loop_overrun`` at 200 Hz in 6 of 6 runs (MCL_CURRENT alone: none);
  it would also make an allocation past a finite RLIMIT_MEMLOCK fail mid-run. Needs CAP_IPC_LOCK or
  a memlock limit above the process's size (``ulimit -l unlimited``).
* **CPU affinity** to one CPU (``os.sched_setaffinity``), chosen among the CPUs the thread may use
  (so an affinity the caller set, ``taskset`` or a service's ``CPUAffinity``, is honoured: the loop
  takes one CPU of it). The order of preference (:func:`cpu_preference`): the CPUs isolated from the
  scheduler (``isolcpus``), highest-numbered first, then the others, highest-numbered first (CPU 0
  takes most of the kernel's housekeeping interrupts, and isolated CPUs are by convention the last).
  A loop takes the first CPU of that order that no other cranifsm loop holds: it *claims* it for its
  run with an exclusive ``flock`` on ``cranifsm-realtime-cpu<N>.lock`` in the temporary directory
  (released by ``restore``, and by the kernel when the process dies, ``kill -9`` included). So two
  real-time runs at once (``pytest -n 2`` over the HIL tests) run on two CPUs instead of two
  SCHED_FIFO loops sharing one; only when every CPU of the order is claimed does it share the first
  one, and its report says so. The claim coordinates cranifsm loops only; another program's real-time
  thread is not seen. With a single usable CPU there is nothing to choose: the measure is skipped,
  which is not a refusal.

Policies (hardware profile ``[loop] realtime``): ``"off"`` does nothing; ``"try"`` (the default)
applies what is permitted and logs one structlog warning naming what was refused and how to permit it;
``"enforce"`` undoes what it applied and raises :class:`RealtimeNotPermittedError` when any measure
was refused: an ``InputError`` (exit status 2) because it is a setting the operator can fix (run with
the privileges, or choose ``"try"``), raised before the first tick, with the devices still at rest.

:func:`restore` undoes the last ``apply_realtime`` (scheduling and CPU set of that thread back to what
they were, memory unlocked); ``cranifsm.runtime.execute`` calls it when the run ends, so a process that
runs more (the benchmark, tests) does not keep a real-time main thread.

The OS calls are injected (:class:`OsCalls`), so the policy logic is tested without privileges.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

from cranifsm.errors import InputError
from cranifsm.logs import logger
from cranifsm.loop.rt_throttle import rt_throttle

RealtimePolicy = Literal["enforce", "try", "off"]
POLICIES: tuple[str, ...] = get_args(RealtimePolicy)
DEFAULT_POLICY: RealtimePolicy = "try"

LOOP_PRIORITY = 49
"""SCHED_FIFO priority of the loop's thread: just below PREEMPT_RT's threaded interrupt handlers (50 by
default), so the network, CAN and USB interrupts that carry the loop's own sensor samples and arm
commands are never starved by the loop (it spins at most the last 0.1 ms before each deadline), and above
every ordinary (SCHED_OTHER) process. ros2_control's controller manager uses 50 on the same reasoning."""

MCL_CURRENT = 1
"""mlockall(2) flag (Linux): lock what is mapped now (MCL_FUTURE, 2, is not used: module docstring)."""

ISOLATED_CPUS_PATH = Path("/sys/devices/system/cpu/isolated")
"""The kernel's list of CPUs isolated from the scheduler (``isolcpus=``), e.g. ``2-3``; empty if none."""

CPU_CLAIM_FILE = "cranifsm-realtime-cpu{cpu}.lock"
"""The file a loop holds an exclusive ``flock`` on while it runs on CPU ``cpu`` (in ``tempfile``'s
temporary directory: ``TMPDIR``, else ``/tmp``)."""

PERMIT_SCHED_FIFO = "run as root, or grant CAP_SYS_NICE, or an rtprio limit >= 49 (limits.conf)"
PERMIT_MLOCK = "run as root, or grant CAP_IPC_LOCK, or an unlimited memlock limit (ulimit -l unlimited)"


class RealtimeNotPermittedError(InputError):
    """``realtime = "enforce"`` and the OS refused a measure: one line naming the key, what was refused
    and how to permit it."""

    def __init__(self, report: RealtimeReport) -> None:
        self.report = report
        refused = "; ".join(f"{m.name}: {m.detail}" for m in report.refused)
        super().__init__("hardware profile", "loop.realtime", f'"enforce" but not permitted: {refused}')


@dataclass(frozen=True, slots=True)
class Measure:
    """One measure's outcome: ``applied``, or ``skipped`` (nothing to do), or refused (neither)."""

    name: str
    applied: bool
    detail: str
    skipped: bool = False

    @property
    def refused(self) -> bool:
        return not (self.applied or self.skipped)


@dataclass(frozen=True, slots=True)
class RealtimeReport:
    """What ``apply_realtime`` did: the policy and the three measures (``None`` each under "off")."""

    policy: str
    scheduling: Measure | None = None
    memory: Measure | None = None
    affinity: Measure | None = None

    @property
    def measures(self) -> tuple[Measure, ...]:
        return tuple(m for m in (self.scheduling, self.memory, self.affinity) if m is not None)

    @property
    def refused(self) -> tuple[Measure, ...]:
        return tuple(m for m in self.measures if m.refused)

    def as_dict(self) -> dict[str, object]:
        """For logs and JSON: each measure's name → ``"applied: …"``, ``"skipped: …"`` or ``"refused: …"``."""
        out: dict[str, object] = {"policy": self.policy}
        for m in self.measures:
            state = "applied" if m.applied else "skipped" if m.skipped else "refused"
            out[m.name] = f"{state}: {m.detail}"
        return out


@dataclass
class OsCalls:
    """The operating-system calls ``apply_realtime`` makes; tests replace them. Each raises ``OSError``
    on refusal, as ``os`` does."""

    get_scheduler: Callable[[int], int]
    get_param: Callable[[int], int]
    set_scheduler: Callable[[int, int, int], None]
    get_affinity: Callable[[int], set[int]]
    set_affinity: Callable[[int, set[int]], None]
    mlockall: Callable[[int], None]
    munlockall: Callable[[], None]
    isolated_cpus: Callable[[], set[int]]
    thread_id: Callable[[], int] = threading.get_native_id
    claim_cpu: Callable[[int], Callable[[], None] | None] = lambda cpu: _nothing_to_release
    """Claim a CPU for this loop: a function that releases the claim, or None when another loop holds
    it. The real one locks a file (:func:`claim_cpu_file`); the default claims every CPU at once."""


def _nothing_to_release() -> None:
    pass


@dataclass
class _Saved:
    """What was applied, so that ``restore`` can undo it: the memory lock (process-wide) and the
    thread's scheduling and CPU set (``tid``, set once the thread's measures are applied)."""

    os_calls: OsCalls
    tid: int | None = None
    scheduler: tuple[int, int] | None = None
    affinity: set[int] | None = None
    locked: bool = False
    memory: Measure | None = None
    release_cpu: Callable[[], None] | None = None


_saved: _Saved | None = None


def cpu_preference(allowed: set[int], isolated: set[int]) -> list[int]:
    """The CPUs of ``allowed`` in the loop's order of preference (module docstring): the isolated
    ones, highest first, then the others, highest first."""
    chosen = allowed & isolated
    return sorted(chosen, reverse=True) + sorted(allowed - chosen, reverse=True)


def choose_cpu(allowed: set[int], isolated: set[int], taken: frozenset[int] = frozenset()) -> int | None:
    """The CPU for the loop: the first of :func:`cpu_preference` not in ``taken`` (the CPUs other loops
    hold), the first of all when every one is taken; None when ``allowed`` has fewer than two."""
    if len(allowed) < 2:
        return None
    order = cpu_preference(allowed, isolated)
    return next((cpu for cpu in order if cpu not in taken), order[0])


def _check_policy(policy: str) -> None:
    if policy not in POLICIES:
        raise ValueError(f"realtime policy must be one of {', '.join(POLICIES)}, got {policy!r}")


def lock_memory(policy: str, os_calls: OsCalls | None = None) -> Measure | None:
    """The process-wide measure alone, ahead of the loop's start: ``mlockall`` faults in every page of
    the process, which took 0.77–0.95 s here (164 MB resident, a 2-vCPU VM at load 24; the thread's
    measures took 1–1.4 ms), far longer than the real-time watchdog's 100 ms, so it must come before
    the watchdog starts (as the loop's garbage collection does); the
    thread's measures must come after. ``WallClock`` calls this on construction; a later
    ``apply_realtime`` reports it and does not lock again. None under "off". Raises as
    ``apply_realtime`` does (under "enforce", the refusal)."""
    _check_policy(policy)
    if policy == "off":
        return None
    global _saved
    restore()
    saved = _Saved(os_calls or system_calls())
    _saved = saved
    saved.memory = _lock_memory(saved)
    if saved.memory.refused and policy == "enforce":
        restore()
        raise RealtimeNotPermittedError(RealtimeReport(policy, memory=saved.memory))
    return saved.memory


def apply_realtime(policy: str, os_calls: OsCalls | None = None) -> RealtimeReport:
    """Apply ``policy`` ("enforce", "try" or "off") to the calling thread; see the module docstring.
    The memory lock is the one ``lock_memory`` applied before, if it was called (with the same
    policy), else it is applied here. Raises ``RealtimeNotPermittedError`` under "enforce" when a
    measure was refused (having undone the others), ``ValueError`` for an unknown policy."""
    _check_policy(policy)
    if policy == "off":
        return RealtimeReport(policy)
    if _saved is None or _saved.memory is None or _saved.tid is not None:
        lock_memory(policy, os_calls)
    saved = _saved
    assert saved is not None  # set by lock_memory
    if os_calls is not None:
        saved.os_calls = os_calls
    saved.tid = saved.os_calls.thread_id()
    report = RealtimeReport(
        policy,
        scheduling=_fifo(saved),
        memory=saved.memory,
        affinity=_pin(saved),
    )
    log = logger("cranifsm.loop.realtime")
    if report.refused:
        if policy == "enforce":
            restore()
            raise RealtimeNotPermittedError(report)
        log.warning("realtime_not_permitted", **report.as_dict(), rt_throttle=rt_throttle())
    else:
        log.info("realtime_applied", **report.as_dict(), rt_throttle=rt_throttle())
    return report


def restore() -> None:
    """Undo the last ``apply_realtime``: the thread's scheduling and CPU set as they were, memory
    unlocked. Safe to call when nothing was applied; never raises (an undo the OS refuses is logged)."""
    global _saved
    saved, _saved = _saved, None
    if saved is None:
        return
    calls = saved.os_calls
    problems = []
    if saved.scheduler is not None and saved.tid is not None:
        policy, priority = saved.scheduler
        try:
            calls.set_scheduler(saved.tid, policy, priority)
        except OSError as exc:
            problems.append(f"scheduling: {exc.strerror or exc}")
    if saved.affinity is not None and saved.tid is not None:
        try:
            calls.set_affinity(saved.tid, saved.affinity)
        except OSError as exc:
            problems.append(f"affinity: {exc.strerror or exc}")
    if saved.release_cpu is not None:
        saved.release_cpu()
    if saved.locked:
        try:
            calls.munlockall()
        except OSError as exc:
            problems.append(f"munlockall: {exc.strerror or exc}")
    if problems:
        logger("cranifsm.loop.realtime").warning("realtime_restore_failed", problems="; ".join(problems))


def _refusal(exc: OSError, permit: str) -> str:
    name = errno.errorcode.get(exc.errno or 0, "error")
    return f"{name} ({exc.strerror or exc}); {permit}"


def _fifo(saved: _Saved) -> Measure:
    calls, tid = saved.os_calls, saved.tid
    assert tid is not None
    name = "sched_fifo"
    try:
        previous = (calls.get_scheduler(tid), calls.get_param(tid))
        calls.set_scheduler(tid, os.SCHED_FIFO, LOOP_PRIORITY)
    except OSError as exc:
        return Measure(name, False, _refusal(exc, PERMIT_SCHED_FIFO))
    saved.scheduler = previous
    return Measure(name, True, f"priority {LOOP_PRIORITY}")


def _lock_memory(saved: _Saved) -> Measure:
    calls = saved.os_calls
    name = "mlockall"
    try:
        calls.mlockall(MCL_CURRENT)
    except OSError as exc:
        return Measure(name, False, _refusal(exc, PERMIT_MLOCK))
    saved.locked = True
    return Measure(name, True, "MCL_CURRENT")


def _pin(saved: _Saved) -> Measure:
    """Pin the thread to the first CPU of its order of preference that it can claim (module
    docstring)."""
    calls, tid = saved.os_calls, saved.tid
    assert tid is not None
    name = "affinity"
    try:
        allowed = set(calls.get_affinity(tid))
        if len(allowed) < 2:
            return Measure(
                name, False, f"one usable CPU ({sorted(allowed)}): nothing to pin to", skipped=True
            )
        order = cpu_preference(allowed, calls.isolated_cpus())
        release = None
        for cpu in order:
            release = calls.claim_cpu(cpu)
            if release is not None:
                break
        else:
            cpu = order[0]
        try:
            calls.set_affinity(tid, {cpu})
        except OSError:
            if release is not None:
                release()
            raise
    except OSError as exc:
        return Measure(name, False, _refusal(exc, "allow the process more than one CPU"))
    saved.affinity = allowed
    saved.release_cpu = release
    shared = "" if release is not None else "; every one is another cranifsm loop's: shared"
    return Measure(name, True, f"CPU {cpu} of {sorted(allowed)}{shared}")


# ------------------------------------------------------------------------------------------ the OS
def system_calls() -> OsCalls:
    """The real calls (Linux; elsewhere each refuses with ENOSYS)."""
    return OsCalls(
        get_scheduler=_os("sched_getscheduler"),
        get_param=lambda tid: _os("sched_getparam")(tid).sched_priority,
        set_scheduler=lambda tid, policy, priority: _os("sched_setscheduler")(
            tid, policy, os.sched_param(priority)
        ),
        get_affinity=_os("sched_getaffinity"),
        set_affinity=_os("sched_setaffinity"),
        mlockall=_libc_mlockall,
        munlockall=_libc_munlockall,
        isolated_cpus=_isolated_cpus,
        claim_cpu=claim_cpu_file,
    )


def claim_cpu_file(cpu: int) -> Callable[[], None] | None:
    """Claim ``cpu`` for this process's loop: an exclusive, non-blocking ``flock`` on its file
    (``CPU_CLAIM_FILE``). Returns the release (closing the file drops the lock), or None when another
    process holds it. A file that cannot be opened cannot coordinate: the CPU counts as free."""
    path = os.path.join(tempfile.gettempdir(), CPU_CLAIM_FILE.format(cpu=cpu))
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CREAT, 0o644)
    except OSError:
        return _nothing_to_release
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return lambda: os.close(fd)


def _os(name: str) -> Callable[..., Any]:
    function = getattr(os, name, None)
    if function is None:

        def unsupported(*_args: object) -> Any:
            raise OSError(errno.ENOSYS, f"os.{name} is not available on this system")

        return unsupported
    return function


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def _libc_mlockall(flags: int) -> None:
    try:
        libc = _libc()
        mlockall = libc.mlockall
    except (OSError, AttributeError):
        raise OSError(errno.ENOSYS, "mlockall is not available on this system") from None
    if mlockall(flags) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def _libc_munlockall() -> None:
    try:
        libc = _libc()
    except OSError:
        return
    if libc.munlockall() != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def _isolated_cpus() -> set[int]:
    try:
        return parse_cpu_list(ISOLATED_CPUS_PATH.read_text())
    except (OSError, ValueError):
        return set()


def parse_cpu_list(text: str) -> set[int]:
    """The kernel's CPU-list format, ``0-2,5`` → {0, 1, 2, 5}; empty text → the empty set."""
    cpus: set[int] = set()
    for part in text.strip().split(","):
        if not part:
            continue
        low, _, high = part.partition("-")
        cpus.update(range(int(low), int(high or low) + 1))
    return cpus
