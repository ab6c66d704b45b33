"""Faults over the wire: a scenario's fault given to ``cranifsm emulate`` becomes a fault of the
device's protocol (``drivers/*/serve.py``, ``drivers/cia402/hil.py`` document the mapping), and the
whole procedure, through the real drivers in another process, ends in ``fault`` with the right code
and no breach.

Each fault is injected ``AT_S`` into ``positioning`` (entered at the run's first tick, so at loop time
``AT_S``: the world link brings the phase to the world within a few of its 5 ms steps). A host stall
before it (every link silent, the loop late: a timing fault before the injection) says nothing about
the wire fault: that attempt is repeated, up to ``ATTEMPTS``, and the case skipped if every attempt
stalled first.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hilrig import TIMING_CODES, emulate, hil_profile, simulate

AT_S = 0.3
ATTEMPTS = 3
PHASE_LINK_S = 0.02
"""The world enters the phase when the world link's line arrives, within a few of its 5 ms steps of the
loop's tick: a trip this close before ``AT_S`` may be the fault's."""

CASES = [
    # (sensor family, fault kind, the wire fault it becomes, expected code)
    ("netft", "sensor_dropout", "RDT datagrams dropped", "sensor_stale"),
    ("netft", "sensor_freeze", "RDT ft_sequence frozen", "sensor_stale"),
    ("netft", "sensor_overrange", "RDT status word's saturation bit", "sensor_invalid"),
    ("netft", "arm_comm_loss", "sim_net arm connection killed", "arm_comm_lost"),
    ("netft", "spindle_fault", "CiA 402 drive fault 0x2310 + EMCY", "spindle_fault"),
    ("netft", "cutter_comm_loss", "CiA 402 heartbeat stopped, PDOs go on", "spindle_fault"),
    ("netft", "estop", "console e-stop level", "estop"),
    ("bota", "sensor_dropout", "a burst of Bota CRC errors", "sensor_stale"),
    ("bota", "sensor_freeze", "Bota frame repeated, same timestamp", "sensor_stale"),
]


@pytest.mark.timeout(900)
@pytest.mark.parametrize(("sensor", "kind", "wire", "code"), CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_a_wire_fault_ends_the_procedure_in_fault_with_its_code(
    tmp_path: Path, sensor: str, kind: str, wire: str, code: str
) -> None:
    hardware = hil_profile(tmp_path, sensor)
    scenario = tmp_path / f"{kind}.toml"
    scenario.write_text(f'[[faults]]\nkind = "{kind}"\nphase = "positioning"\nat_s = {AT_S}\n')
    stalls = []
    for _ in range(ATTEMPTS):
        with emulate(hardware, "dog", 0, scenario):
            status, summary, stderr = simulate(hardware, "dog", 0.1, 0, scenario)
        assert summary is not None, f"exit {status}: {stderr}"
        assert summary["final_state"] == "fault", summary
        assert status == 3
        first = summary["faults"][0]
        if first["t_s"] < AT_S - PHASE_LINK_S:
            assert first["code"] in TIMING_CODES, first  # before the injection: only a host stall
            stalls.append(first)
            continue
        assert first["code"] == code, (wire, summary["faults"])
        assert not summary["dura_breach"] and not summary["feed_breach"]
        print(f"{kind} ({wire}) -> {code} at {first['t_s']:.3f} s (injected at {AT_S} s): {first['detail']}")
        return
    pytest.skip(f"the host stalled before the injection in {ATTEMPTS} attempts: {stalls}")
