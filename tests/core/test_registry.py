"""The driver registry: families by entry-point name, imported only when a profile names them."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from drivers.errors import DriverNotFoundError
from drivers.registry import available_families, load_family

REPO = Path(__file__).resolve().parents[2]


def test_sim_family_is_registered() -> None:
    assert "sim" in available_families()
    family = load_family("sim")
    assert {"world", "arm", "force_sensor", "cutter", "console"} <= family.roles


def test_unknown_family_names_the_registered_ones() -> None:
    with pytest.raises(DriverNotFoundError, match=r"no driver family 'ati_netft_udp' .*registered: .*sim"):
        load_family("ati_netft_udp")


def test_driver_module_is_imported_only_when_a_profile_names_it() -> None:
    script = textwrap.dedent(
        """
        import sys
        from pathlib import Path
        from cranifsm.runtime.request import RunRequest, prepare
        from cranifsm.runtime.execute import execute
        prepared = prepare(RunRequest(Path("profiles/dog.toml"), 0.1))
        assert "drivers.sim" not in sys.modules, "validation alone imported the simulator"
        print("before-open", "drivers.sim" in sys.modules)
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "before-open False" in done.stdout
