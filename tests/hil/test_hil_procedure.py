"""Hardware in the loop, end to end: ``cranifsm emulate`` serves the HIL profile's devices from one
simulated world in its own process, and ``cranifsm simulate --realtime`` runs the whole procedure
through the real drivers (RDT over UDP, CANopen through python-can-remote, sim_net over TCP) to
``done``, with the force RMSE within 0.5 percentage points of the in-process run of the same seed.

A run on a host that cannot keep the wall clock (the whole machine stalls: every link falls silent at
once, the loop is late) ends in a timing fault without any injected fault; such an attempt says
nothing about the drivers and is repeated, up to ``ATTEMPTS``; the test is skipped, naming the faults,
when every attempt stalled (``hilrig.TIMING_CODES``). Any other ending fails it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hilrig import TIMING_CODES, emulate, hil_profile, in_process, simulate

ATTEMPTS = 3
RMSE_TOLERANCE_PP = 0.5
"""The issue's bound: HIL and in-process force RMSE within 0.5 percentage points."""


def _run_until_done(hardware: Path, animal: str, vref: float, seed: int) -> dict[str, Any]:
    stalls = []
    for _ in range(ATTEMPTS):
        with emulate(hardware, animal, seed) as emulator:
            status, summary, stderr = simulate(hardware, animal, vref, seed)
        assert summary is not None, f"exit {status}: {stderr}"
        if summary["final_state"] == "done":
            assert status == 0
            assert emulator.stopped is not None and emulator.stopped["steps"] > 0
            return summary
        codes = [f["code"] for f in summary["faults"]]
        assert codes and codes[0] in TIMING_CODES, f"{summary['faults']}\n{stderr}"
        stalls.append(summary["faults"][0])
    pytest.skip(f"the host did not keep the wall clock in {ATTEMPTS} attempts: {stalls}")


@pytest.mark.timeout(1800)
def test_a_dog_procedure_reaches_done_through_the_real_drivers(tmp_path: Path) -> None:
    hardware = hil_profile(tmp_path)
    hil = _run_until_done(hardware, "dog", 0.1, seed=0)
    assert hil["states_visited"][-1] == "done"
    assert hil["milled_mm"] is not None and hil["milled_mm"] > 0.0
    assert not hil["dura_breach"] and not hil["feed_breach"]
    reference = in_process(hardware, "dog", 0.1, seed=0)
    assert reference["final_state"] == "done"
    for axis in ("vertical", "feed"):
        assert abs(hil[axis]["rmse_pct"] - reference[axis]["rmse_pct"]) <= RMSE_TOLERANCE_PP, (
            axis,
            hil[axis],
            reference[axis],
        )


@pytest.mark.timeout(1800)
def test_a_ur_procedure_reaches_done_through_ur_rtde(tmp_path: Path) -> None:
    """hil-ur at its shipped 200 Hz with the rig's shared-host device-link timeouts: the UR arm
    through ur-rtde (its control interface in the driver's control process), the ATI sensor and the
    CiA 402 cutter box, against the in-process run of the same arm and set-up on the simulated
    drivers."""
    pytest.importorskip("rtde_control", reason="ur-rtde is not installed (extra [ur])")
    hardware = hil_profile(tmp_path, "ur")  # 200 Hz, the shared host's link timeouts
    hil = _run_until_done(hardware, "dog", 0.1, seed=0)
    assert not hil["dura_breach"] and not hil["feed_breach"]
    reference = in_process(hardware, "dog", 0.1, seed=0)
    assert reference["final_state"] == "done"
    for axis in ("vertical", "feed"):
        assert abs(hil[axis]["rmse_pct"] - reference[axis]["rmse_pct"]) <= RMSE_TOLERANCE_PP, (
            axis,
            hil[axis],
            reference[axis],
        )
