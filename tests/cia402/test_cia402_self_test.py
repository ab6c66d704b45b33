"""What the README says to run first, ``scripts/self_test.py``, with the cutter on the cia402 driver
against the emulator (pedal held) and the rest simulated, on the wall clock as at the bench."""

from __future__ import annotations

import importlib.util
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from cia402rig import RATE_HZ, virtual_bus, virtual_channel

import drivers.registry
from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.family import CiA402Family

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(120)


@pytest.fixture
def channel(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    original = drivers.registry.load_family
    monkeypatch.setattr(
        drivers.registry, "load_family", lambda name: CiA402Family if name == "cia402" else original(name)
    )
    channel = virtual_channel()
    emulator = CutterDriveEmulator(virtual_bus(channel), 1)
    emulator.set_pedal(True)
    emulator.start(RATE_HZ)
    yield channel
    emulator.close()


def test_self_test_passes_the_cutter_checks_through_the_driver(
    channel: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (REPO / "profiles" / "hardware" / "examples" / "cia402-cutter.toml").read_text()
    text = text.replace('interface = "socketcan"', 'interface = "virtual"').replace(
        'channel = "can0"', f'channel = "{channel}"'
    )
    # relaxed supervision: the emulator shares this process, and a loaded machine must not trip it
    text = text.replace("heartbeat_timeout_ms = 100.0", "heartbeat_timeout_ms = 500.0")
    text = text.replace("pdo_timeout_ms = 50.0", "pdo_timeout_ms = 300.0")
    text = text.replace("rpdo_deadline_ms = 100", "rpdo_deadline_ms = 500")
    profile = tmp_path / "cia402-virtual.toml"
    profile.write_text(text)
    spec = importlib.util.spec_from_file_location("self_test_script", REPO / "scripts" / "self_test.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    script.main(["--hardware", str(profile)])
    out = capsys.readouterr().out
    # Only the cutter's checks are this family's: the simulated sensor and the watchdog checks run on
    # the wall clock too and fail on a machine too loaded to tick every 5 ms, which says nothing here.
    assert "PASS  cutter.status     spindle 0 rpm, drive disabled, pedal held, no fault" in out, out
    assert re.search(r"PASS  cutter\.spindle    5000 rpm reached in \d+\.\d+ s, below 100 rpm", out), out
