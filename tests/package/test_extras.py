"""A feature whose extra is not installed says so in one line, names the extra, and starts nothing:
``--plot`` without matplotlib, and a driver family whose packages are missing."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from pkgrig import REPO

from cranifsm.cli import main
from cranifsm.errors import InputError
from cranifsm.extras import PLOTS, MissingExtraError, installed, require
from cranifsm.runtime.request import RunRequest, prepare
from drivers.errors import DriverUnavailableError
from drivers.registry import check_installed, load_family

pytestmark = pytest.mark.timeout(120)
PLOTS_LINE = "--plot: matplotlib: not installed; install the extra: pip install 'cranifsm[plots]'"


@pytest.fixture
def no_matplotlib(monkeypatch: pytest.MonkeyPatch) -> None:
    """matplotlib as if not installed: ``import matplotlib`` raises, as it does without [plots]."""
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    out, err = capsys.readouterr()
    assert out == ""
    assert len(err.strip().splitlines()) == 1, err
    return err.strip()


def test_installed_sees_what_import_sees(no_matplotlib: None) -> None:
    assert not installed("matplotlib")
    assert installed("numpy")
    assert not installed("no_such_module_anywhere")
    with pytest.raises(MissingExtraError) as caught:
        require(PLOTS, "--plot")
    assert isinstance(caught.value, InputError)
    assert str(caught.value) == PLOTS_LINE


def test_simulate_plot_without_the_extra_starts_nothing(
    no_matplotlib: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record, plot = tmp_path / "run.mcap", tmp_path / "run.png"
    status = main(
        [
            "--quiet",
            "simulate",
            "--profile",
            "dog",
            "--vref",
            "0.1",
            "--record",
            str(record),
            "--plot",
            str(plot),
        ]
    )
    assert status == 2
    assert _one_line(capsys) == f"cranifsm: error: {PLOTS_LINE}"
    assert not record.exists() and not plot.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["report", "nothing.mcap", "--plot", "plots"],
        ["campaign", "--procedures", "1", "--plot", "plots"],
    ],
)
def test_report_and_campaign_plots_without_the_extra(
    argv: list[str], no_matplotlib: None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--quiet", *argv]) == 2
    assert _one_line(capsys) == f"cranifsm: error: {PLOTS_LINE}"


# ---------------------------------------------------------------------------- driver families' extras
def _fake_distribution(site: Path, family: str, requirement: str, module: str) -> None:
    """An installed distribution ``fakevendor`` that registers ``family`` with an extra of that name."""
    info = site / "fakevendor-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: fakevendor\nVersion: 1.0\n"
        f'Provides-Extra: {family}\nRequires-Dist: {requirement}; extra == "{family}"\n'
    )
    (info / "entry_points.txt").write_text(f"[cranifsm.drivers]\n{family} = {module}:Family\n")
    (site / f"{module}.py").write_text("import no_such_vendor_package_xyz\n")


@pytest.fixture
def fake_site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    site = tmp_path / "site"
    _fake_distribution(site, "fakeft", "no-such-vendor-package-xyz>=1", "fake_ft_family")
    monkeypatch.syspath_prepend(str(site))
    return site


def test_a_family_with_its_extra_missing_names_the_extra(fake_site: Path) -> None:
    with pytest.raises(DriverUnavailableError) as caught:
        check_installed("fakeft")
    assert str(caught.value) == (
        "driver family 'fakeft' needs no-such-vendor-package-xyz, which is not installed; "
        "install the extra: pip install 'fakevendor[fakeft]'"
    )
    assert "fake_ft_family" not in sys.modules, "the check imported the family"


def test_a_family_whose_import_fails_on_a_missing_module_names_the_extra(fake_site: Path) -> None:
    with pytest.raises(
        DriverUnavailableError,
        match=r"needs the module 'no_such_vendor_package_xyz'.*"
        r"pip install 'fakevendor\[fakeft\]'$",
    ):
        load_family("fakeft")


def test_a_family_whose_extra_is_installed_passes_the_check(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    site = tmp_path / "site"
    _fake_distribution(site, "fakeok", "numpy>=1", "fake_ok_family")
    monkeypatch.syspath_prepend(str(site))
    check_installed("fakeok")  # numpy is installed: no error
    check_installed("sim")  # the simulator's distribution declares no extra "sim": nothing to check


def test_a_hardware_profile_naming_a_family_without_its_extra_is_refused_before_anything_opens(
    fake_site: Path, tmp_path: Path
) -> None:
    hardware = tmp_path / "ft.toml"
    hardware.write_text(
        (REPO / "profiles" / "hardware" / "sim.toml")
        .read_text()
        .replace('force_sensor = "sim"', 'force_sensor = "fakeft"')
    )
    with pytest.raises(InputError) as caught:
        prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.1, hardware_path=hardware))
    assert str(caught.value) == (
        f"{hardware}: drivers.force_sensor: driver family 'fakeft' needs no-such-vendor-package-xyz, "
        "which is not installed; install the extra: pip install 'fakevendor[fakeft]'"
    )


def test_an_unknown_family_is_refused_before_anything_opens(tmp_path: Path) -> None:
    hardware = tmp_path / "odd.toml"
    hardware.write_text(
        (REPO / "profiles" / "hardware" / "sim.toml")
        .read_text()
        .replace('cutter = "sim"', 'cutter = "nobody"')
    )
    with pytest.raises(InputError, match=r"drivers.cutter: no driver family 'nobody' \(registered: .*sim"):
        prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.1, hardware_path=hardware))
