"""``cranifsm.bench.host``: the host's own stalls, and the kernel's real-time throttle read as one line."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from cranifsm.bench import host
from cranifsm.loop.rt_throttle import rt_throttle


def _files(tmp_path: Path, runtime: str, period: str = "1000000") -> tuple[Path, Path]:
    (tmp_path / "runtime").write_text(runtime + "\n")
    (tmp_path / "period").write_text(period + "\n")
    return tmp_path / "runtime", tmp_path / "period"


def test_the_throttle_is_read_as_a_share_off_or_unknown(tmp_path: Path) -> None:
    assert rt_throttle(*_files(tmp_path, "950000")) == "950000 of 1000000 us"
    assert rt_throttle(*_files(tmp_path, "-1")) == "off"
    assert rt_throttle(tmp_path / "absent", tmp_path / "absent") == "unknown"
    assert rt_throttle(*_files(tmp_path, "many")) == "unknown"


def test_a_probe_on_a_quiet_clock_counts_its_time_and_leaves_the_caller_as_it_was() -> None:
    scheduler, affinity = os.sched_getscheduler(0), os.sched_getaffinity(0)
    stalls = host.probe_stalls(0.2)
    assert os.sched_getscheduler(0) == scheduler and os.sched_getaffinity(0) == affinity
    assert 0.2 <= stalls.probe_s < 0.5
    assert stalls.scheduling  # what the probe's thread got, said either way
    figures = stalls.as_dict()
    assert figures["stalls_over_1ms"] == stalls.stalls >= 0
    assert figures["max_stall_ms"] >= 0.0 and figures["stalled_ms"] >= figures["max_stall_ms"]


def test_a_lost_stretch_of_time_is_counted_as_a_stall(monkeypatch: pytest.MonkeyPatch) -> None:
    """The probe's clock jumps by 7 ms once, as it does when the host takes the CPU away: one stall of
    at least 7 ms is counted, whatever else the real host does meanwhile."""
    real = time.perf_counter
    calls = {"n": 0}
    jump_s = 0.007

    def clock() -> float:
        calls["n"] += 1
        return real() + (jump_s if calls["n"] > 2000 else 0.0)

    monkeypatch.setattr(host.time, "perf_counter", clock)
    stalls = host.probe_stalls(0.3)
    assert stalls.stalls >= 1
    assert stalls.max_stall_ms >= jump_s * 1000.0


def test_a_probe_needs_a_positive_time() -> None:
    with pytest.raises(ValueError, match="probe_s"):
        host.probe_stalls(0.0)


def test_the_text_line_names_the_figures_with_units() -> None:
    stalls = host.HostStalls(10.0, "SCHED_FIFO priority 49 on CPU 1", "off", 3, 12.5, 20.0)
    line = host.format_host("before", stalls)
    assert "3 stalls > 1 ms in 10.0 s (18.0/min), longest 12.5 ms" in line
    assert "real-time throttle off" in line
