"""A hardware profile whose real sensor cannot be reached ends the command line in one line on stderr,
naming the device and what went wrong, with no traceback and nothing started."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "profiles" / "hardware" / "examples"


def _free_udp_port() -> int:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port: int = probe.getsockname()[1]
    probe.close()
    return port


def _simulate(hardware: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cranifsm", "simulate", "--profile", "profiles/dog.toml", "--vref", "0.1",
         "--hardware", str(hardware)],
        cwd=REPO, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip


def _variant(tmp_path: Path, example: str, replacements: dict[str, str]) -> Path:
    text = (EXAMPLES / example).read_text()
    for old, new in replacements.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / example
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("example", "replacements", "expected"),
    [
        (
            "ati-netft.toml",
            {
                'host = "192.168.1.1"': 'host = "127.0.0.1"',
                "port = 49152": "port = PORT",
                "start_timeout_ms = 1000.0": "start_timeout_ms = 200.0",
            },
            "cranifsm: error: SensorNoAnswerError: ATI Net F/T at 127.0.0.1:PORT: no RDT record within 0.2 s "
            "of the start request",
        ),
        (
            "bota-serial.toml",
            {'port = "/dev/ttyUSB0"': 'port = "/dev/no-such-bota-tty"'},
            "cranifsm: error: SensorOpenError: Bota sensor on /dev/no-such-bota-tty: cannot open the port",
        ),
    ],
    ids=["ati_nothing_listening", "bota_no_such_port"],
)
def test_an_unreachable_sensor_is_one_line(
    tmp_path: Path, example: str, replacements: dict[str, str], expected: str
) -> None:
    port = str(_free_udp_port())
    path = _variant(tmp_path, example, {k: v.replace("PORT", port) for k, v in replacements.items()})
    done = _simulate(path)
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(expected.replace("PORT", port))
    assert "Traceback" not in done.stderr
