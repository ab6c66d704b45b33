"""``URFamily``: Universal Robots arms through ur-rtde (family ``ur_rtde``, role ``arm``; extra ``[ur]``).

Options (the hardware profile's ``[arm.options]`` table; ``[arm]`` itself holds the kinematics):

- ``host`` (required): the controller's IP address. ur-rtde always uses the dashboard (29999), the
  script port (30003) and RTDE (30004) there; they cannot be changed.
- ``model``: ``"ur5e"`` (default) checks that the profile's DH table is the published UR5e's (within
  0.1 mm and 1e-6 rad: a wrong table would make the resolved-rate control move the tool wrongly);
  ``"custom"`` trusts the profile's table (another UR model).
- ``rtde_rate_hz``: the controller's RTDE rate (default 500, an e-Series; a CB3 serves 125).
- ``stale_timeout_ms``: the RTDE timestamp not advancing for this long is a lost link (default 25 RTDE
  periods, 50 ms at 500 Hz). Derivation: ur-rtde's getters keep the last values after a link loss, so
  the core would act on joints that no longer move in its view; at the procedure's fastest tool speed
  (positioning, 20 mm/s) 50 ms are 1 mm unseen (0.01 mm at a 0.2 mm/s milling feed); it is 25 missed
  packages, far beyond a healthy link's jitter (< 1 ms on a direct cable), and it equals the simulated
  arm's own command watchdog.
- ``deadman_ms``: a velocity not renewed for this long is replaced by a stop (default 50: 10 periods
  of the 200 Hz loop, the same bound).
- ``command_timeout_ms``: a speedJ or watchdog write still running after this long makes commands fail
  (default 50; a healthy speedJ returns in about 0.1 ms).
- ``speedj_acceleration_rad_s2``: speedJ's joint acceleration (default 10: the loop's speed changes of
  ~0.05 rad/s are reached within 5 ms, one period; UR allows up to 40).
- ``stop_deceleration_rad_s2``: speedStop's deceleration (default 10, ur-rtde's own default).
- ``watchdog_hz``: the controller's RTDE watchdog (default 10): the control script stops (and the arm
  with it) when this process has written no command for 1/10 s.
- ``connect_timeout_ms``: each step of the pre-flight check at open (default 2000).
- ``force_sign``: +1 (default) or −1, the sign that makes ``actual_TCP_force`` the force the
  environment exerts on the tool; check it at bring-up (README, "Universal Robots").
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any, ClassVar

from drivers.errors import DriverConfigError, DriverUnavailableError
from drivers.interfaces import Driver
from drivers.options import OPTIONS_SOURCE, check_keys, number, text
from drivers.registry import DriverFamily, Role
from drivers.ur.control_process import ControlProcess
from drivers.ur.driver import URArm, URArmSettings, loop_timing
from drivers.ur.errors import URSetupError
from drivers.ur.model import MODELS, mismatch
from drivers.ur.probe import probe
from drivers.world import SimulatedWorld

KNOWN_OPTIONS = frozenset(
    {
        "host",
        "model",
        "rtde_rate_hz",
        "stale_timeout_ms",
        "deadman_ms",
        "command_timeout_ms",
        "speedj_acceleration_rad_s2",
        "stop_deceleration_rad_s2",
        "watchdog_hz",
        "connect_timeout_ms",
        "force_sign",
    }
)
OPTIONS_TABLE = "arm.options"
"""Where a hardware profile keeps this family's options (the key paths of its errors)."""
CUSTOM_MODEL = "custom"
DEFAULT_RTDE_RATE_HZ = 500.0
STALE_RTDE_PERIODS = 25.0
DEFAULT_DEADMAN_MS = 50.0
DEFAULT_COMMAND_TIMEOUT_MS = 50.0
DEFAULT_SPEEDJ_ACCELERATION = 10.0
DEFAULT_STOP_DECELERATION = 10.0
MAX_ACCELERATION = 40.0
"""ur-rtde's (and the controller's) joint acceleration limit, rad/s²."""
DEFAULT_WATCHDOG_HZ = 10.0
DEFAULT_CONNECT_TIMEOUT_MS = 2000.0
MAX_TIMEOUT_MS = 10_000.0
RECEIVE_VARIABLES = ["timestamp", "actual_q", "actual_qd", "actual_TCP_force", "safety_mode", "runtime_state"]
"""The outputs the receive interface asks for: only what a read uses (a smaller package per cycle)."""


class URFamily(DriverFamily):
    """The arm role over ur-rtde."""

    roles: ClassVar[frozenset[str]] = frozenset({"arm"})

    def open(self, role: Role, options: Mapping[str, Any]) -> Driver | SimulatedWorld:
        if role != "arm":
            raise DriverConfigError(OPTIONS_SOURCE, role, "the ur_rtde family provides arm only")
        settings, host, connect_timeout_s = ur_settings(options, OPTIONS_TABLE)
        model_name = str(options.get("model", "ur5e"))
        if model_name != CUSTOM_MODEL:
            why = mismatch(self.session.arm_model, model_name)
            if why is not None:
                raise DriverConfigError(
                    OPTIONS_SOURCE, "arm.dh", f"is not the published {model_name} kinematics: the table {why}"
                )
        return open_ur(host, self.session.arm_model, settings, connect_timeout_s)


def ur_settings(options: Mapping[str, Any], role: str = OPTIONS_TABLE) -> tuple[URArmSettings, str, float]:
    """The checked options: settings, host, connect timeout (s). Raises ``DriverConfigError``."""
    check_keys(role, options, KNOWN_OPTIONS)
    host = text(role, options, "host")
    model_name = text(role, options, "model", "ur5e")
    if model_name not in (*MODELS, CUSTOM_MODEL):
        raise DriverConfigError(
            OPTIONS_SOURCE,
            f"{role}.model",
            f"must be one of {', '.join((*MODELS, CUSTOM_MODEL))} (got {model_name!r})",
        )
    rate_hz = number(role, options, "rtde_rate_hz", DEFAULT_RTDE_RATE_HZ, 1.0, 500.0)
    stale_ms = number(
        role, options, "stale_timeout_ms", STALE_RTDE_PERIODS * 1000.0 / rate_hz, 1.0, MAX_TIMEOUT_MS
    )
    if stale_ms * rate_hz / 1000.0 < 2.0:
        raise DriverConfigError(
            OPTIONS_SOURCE,
            f"{role}.stale_timeout_ms",
            f"must be at least two RTDE periods ({2000.0 / rate_hz:g} ms)",
        )
    sign = number(role, options, "force_sign", 1.0, -1.0, 1.0)
    if sign not in (-1.0, 1.0):
        raise DriverConfigError(OPTIONS_SOURCE, f"{role}.force_sign", f"must be 1 or -1 (got {sign:g})")
    settings = URArmSettings(
        rtde_rate_hz=rate_hz,
        stale_timeout_s=stale_ms / 1000.0,
        deadman_s=number(role, options, "deadman_ms", DEFAULT_DEADMAN_MS, 1.0, MAX_TIMEOUT_MS) / 1000.0,
        command_timeout_s=number(
            role, options, "command_timeout_ms", DEFAULT_COMMAND_TIMEOUT_MS, 1.0, MAX_TIMEOUT_MS
        )
        / 1000.0,
        speedj_acceleration_rad_s2=number(
            role, options, "speedj_acceleration_rad_s2", DEFAULT_SPEEDJ_ACCELERATION, 0.01, MAX_ACCELERATION
        ),
        stop_deceleration_rad_s2=number(
            role, options, "stop_deceleration_rad_s2", DEFAULT_STOP_DECELERATION, 0.01, MAX_ACCELERATION
        ),
        watchdog_hz=number(role, options, "watchdog_hz", DEFAULT_WATCHDOG_HZ, 1.0, 250.0),
        force_sign=sign,
    )
    connect_s = (
        number(role, options, "connect_timeout_ms", DEFAULT_CONNECT_TIMEOUT_MS, 1.0, MAX_TIMEOUT_MS) / 1000.0
    )
    return settings, host, connect_s


def open_ur(host: str, model: Any, settings: URArmSettings, connect_timeout_s: float) -> URArm:
    """Check the controller (``probe``), then open ur-rtde's receive interface here and its control
    interface in the control process (``drivers.ur.control_process``: ur-rtde's abort after a lost link
    ends that process only), which sets the controller's RTDE watchdog. Raises ``URNoAnswerError``,
    ``URSetupError`` and, without ur-rtde, ``DriverUnavailableError`` (one line each). ur-rtde is
    imported here, not with the module, so that the emulator (``drivers.ur.emulator``) works without it."""
    try:
        rtde_receive = importlib.import_module("rtde_receive")
        importlib.import_module("rtde_control")  # imported again by the control process
    except ModuleNotFoundError as exc:
        raise DriverUnavailableError(
            f"driver family 'ur_rtde' needs the module {exc.name!r} (package ur-rtde), which is not "
            "installed; install the extra: pip install 'cranifsm[ur]'"
        ) from None
    probe(host, connect_timeout_s)
    where = f"UR at {host}"
    try:
        receive = rtde_receive.RTDEReceiveInterface(host, settings.rtde_rate_hz, RECEIVE_VARIABLES)
    except RuntimeError as exc:
        raise URSetupError(f"{where}: ur-rtde's receive interface: {_one_line(exc)}") from None
    try:
        control = ControlProcess(host, settings.rtde_rate_hz, loop_timing(model, settings), model.dof, where)
    except URSetupError:
        receive.disconnect()
        raise
    return URArm(model, receive, control, settings, where=where)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
