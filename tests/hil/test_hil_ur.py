"""``cranifsm emulate`` serves hil-ur.toml: the world's arm behind the UR controller emulator's fixed
ports (dashboard, script, RTDE) at the profile's arm host, which the ur_rtde driver's pre-flight check
reaches like a real controller's."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hilrig import REPO, emulate, free_port, free_ur_host

from drivers.ur.probe import probe


def _free_loopback_host() -> str:
    """A 127.x.y.z address whose three UR ports are free (ur-rtde cannot use other ports)."""
    host = free_ur_host()
    if host is None:
        pytest.skip("no loopback address with the UR ports 29999, 30003 and 30004 free")
    return host


def test_emulate_serves_the_ur_profile_to_the_drivers_preflight(tmp_path: Path) -> None:
    host = _free_loopback_host()
    text = (REPO / "profiles" / "hardware" / "hil-ur.toml").read_text()
    text = re.sub(r"^port = \d+", lambda _m: f"port = {free_port()}", text, flags=re.MULTILINE)
    text = re.sub(r"ws://127\.0\.0\.1:\d+/", lambda _m: f"ws://127.0.0.1:{free_port()}/", text)
    text = text.replace('[arm.options]\nhost = "127.0.0.1"', f'[arm.options]\nhost = "{host}"')
    hardware = tmp_path / "hil-ur.toml"
    hardware.write_text(text)
    with emulate(hardware, "dog", seed=0) as emulator:
        arm = next(e for e in emulator.ready["endpoints"] if e["role"] == "arm")
        assert arm["address"].startswith(host) and "rtde 30004" in arm["address"]
        result = probe(host, timeout_s=5.0)
        assert result.polyscope_version
