"""The optional interface of simulated hardware, and the scenario-file contract (DESIGN.md section 4).

Only simulated hardware implements ``SimulatedWorld``. The core uses it to step the world at the loop
rate, to tell it which procedure phase has begun (injected faults count from a phase's entry), to learn
which software faults to inject, and to read the ground truth that the summary and recording report.
The controllers never see ground truth.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator, model_validator

from drivers import scenario_ranges as ranges
from drivers.bounds import Range
from drivers.errors import DriverConfigError
from drivers.mount import SensorMount

# --------------------------------------------------------------------------------------------------
# Runtime interface


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """What really happens in the simulated world at ``t_s`` (never shown to the controllers).

    Forces use the sensor's path-frame signs: ``feed_force_n`` negative while the bone resists the feed,
    ``vertical_force_n`` is the sheath's contact force: positive while the sheath presses up on the
    lower surface and negative while it presses on the dura (without the cutting force's vertical
    component, which the sensor reads on top of it).
    ``deformation_mm`` = cutter height − lower-surface height at the cutter.
    """

    t_s: float
    feed_force_n: float
    vertical_force_n: float
    path_position_mm: float
    lateral_offset_mm: float
    deformation_mm: float
    feed_velocity_mm_s: float
    milled_mm: float
    spindle_speed_rpm: float
    sheath_engaged: bool
    dura_contact: bool
    dura_force_n: float = 0.0
    """The sheath's force on the dura alone (≤ 0; 0 without contact): what damages the dura. While the
    sheath is on the dura the vertical force above equals it."""


@dataclass(frozen=True, slots=True)
class SoftwareFaults:
    """Faults the world injects into the controller host rather than into a device: extra compute time
    in this tick (``loop_overrun``) and a controller that raises (``controller_error``)."""

    extra_compute_s: float = 0.0
    controller_raises: bool = False


NO_SOFTWARE_FAULTS = SoftwareFaults()


class SimulatedWorld(ABC):
    """Ground truth and time stepping of simulated hardware."""

    @property
    @abstractmethod
    def t_s(self) -> float:
        """The world's time."""

    @abstractmethod
    def step(self, dt_s: float) -> None:
        """Advance the world by ``dt_s`` using the newest commands the drivers received."""

    @abstractmethod
    def enter_phase(self, phase: str, t_s: float) -> None:
        """The procedure entered ``phase`` at ``t_s``; faults with that phase are timed from here, and the
        simulated supervisor acts on it (holds the pedal from engagement on, lets go after milling)."""

    @abstractmethod
    def software_faults(self) -> SoftwareFaults:
        """Software faults active at the world's current time."""

    @abstractmethod
    def truth(self) -> GroundTruth:
        """Ground truth at the world's current time."""


# --------------------------------------------------------------------------------------------------
# Scenario contract

PHASES = ("idle", "positioning", "insertion", "engagement", "milling", "retraction")

FaultKind = Literal[
    "sensor_dropout",
    "sensor_freeze",
    "sensor_nan",
    "sensor_spike",
    "sensor_drift",
    "sensor_overrange",
    "sensor_bias",
    "arm_comm_loss",
    "arm_fault",
    "arm_tracking",
    "spindle_stall",
    "spindle_no_start",
    "spindle_fault",
    "cutter_comm_loss",
    "pedal_release",
    "estop",
    "loop_overrun",
    "controller_error",
    "hard_bone",
    "surface_step",
]
FAULT_KINDS: tuple[str, ...] = FaultKind.__args__  # type: ignore[attr-defined]

# Default magnitudes where the scenario leaves them out (unit depends on the kind).
DEFAULT_FAULT_MAGNITUDE = {
    "sensor_spike": -40.0,  # N on the feed axis
    "sensor_drift": 2.0,  # N/s on the feed and vertical axes
    "sensor_bias": 10.0,  # N on the feed and vertical axes
    "loop_overrun": 50.0,  # ms of extra compute in one tick
    "hard_bone": 3.0,  # cutting-force factor
    "surface_step": -0.5,  # mm (negative: the lower surface steps down onto the sheath, compressing it)
}

SENSOR_AXES = ("feed", "vertical", "both")
"""``axis`` of ``sensor_drift`` and ``sensor_bias``: the F/T force axis the fault acts on."""
AXIS_KINDS = ("sensor_drift", "sensor_bias")
"""The fault kinds that take ``axis`` (default "both": what ``sensor_drift`` always did)."""

# Every number's range, unit and reason: drivers.scenario_ranges (the README's "Input ranges").
MAX_THICKNESS_MM = ranges.MAX_THICKNESS_MM
MAX_PATH_MM = ranges.MAX_PATH_MM
MAX_SURFACE_OFFSET_MM = ranges.MAX_SURFACE_OFFSET_MM
MAX_LATENCY_TICKS = ranges.MAX_LATENCY_TICKS

Position = Annotated[float, ranges.PATH_POSITION_MM]
Point = tuple[Position, Annotated[float, ranges.THICKNESS_MM]]
"""(path position mm, thickness mm)."""
SurfacePoint = tuple[Position, Annotated[float, ranges.SURFACE_HEIGHT_MM]]
HardSpot = tuple[Position, Position, Annotated[float, ranges.HARD_FACTOR]]
"""(from mm, to mm, cutting-force factor)."""


class StrictModel(BaseModel):
    """Unknown keys are errors, values are finite, and models are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _check_table(points: list[tuple[float, float]], what: str) -> list[tuple[float, float]]:
    if not points:
        raise ValueError(f"{what} needs at least one (position, value) point")
    positions = [p[0] for p in points]
    if any(b <= a for a, b in itertools.pairwise(positions)):
        raise ValueError(f"{what} positions must be strictly increasing, got {positions}")
    return points


def _check_thickness(points: list[Point]) -> list[Point]:
    return _check_table(points, "thickness_mm")


def _check_surface(points: list[SurfacePoint]) -> list[SurfacePoint]:
    return _check_table(points, "surface_mm")


def _check_hard_spots(spots: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    for start, end, _factor in spots:
        if not end > start:
            raise ValueError(f"hard spot [{start}, {end}] mm must end after it starts")
    return spots


class SkullSpec(StrictModel):
    """A complete skull: path length and the piecewise-linear tables along it (positions in mm)."""

    path_mm: Annotated[float, ranges.PATH_MM]
    thickness_mm: list[Point]
    surface_mm: list[SurfacePoint]
    hard_spots: list[HardSpot] = []

    _thickness = field_validator("thickness_mm")(_check_thickness)
    _surface = field_validator("surface_mm")(_check_surface)
    _hard = field_validator("hard_spots")(_check_hard_spots)

    def merged(self, override: SkullOverride) -> SkullSpec:
        """This skull with every key the override sets replaced."""
        return self.model_copy(update=override.model_dump(exclude_none=True))


class SkullOverride(StrictModel):
    """The scenario's ``[skull]``: every key optional, each replaces the profile's default."""

    path_mm: Annotated[float, ranges.PATH_MM] | None = None
    thickness_mm: list[Point] | None = None
    surface_mm: list[SurfacePoint] | None = None
    hard_spots: list[HardSpot] | None = None

    @field_validator("thickness_mm")
    @classmethod
    def _thickness(cls, v: list[Point] | None) -> list[Point] | None:
        return None if v is None else _check_thickness(v)

    @field_validator("surface_mm")
    @classmethod
    def _surface(cls, v: list[SurfacePoint] | None) -> list[SurfacePoint] | None:
        return None if v is None else _check_surface(v)

    @field_validator("hard_spots")
    @classmethod
    def _hard(cls, v: list[tuple[float, float, float]] | None) -> list[tuple[float, float, float]] | None:
        return None if v is None else _check_hard_spots(v)


class CuttingParams(StrictModel):
    """F_feed = -k · h(s) · hard(s) · (v_feed / 1 mm/s)^a through a first-order lag, plus noise.

    The cutting force also has a vertical and a lateral component, ``vertical_fraction`` and
    ``lateral_fraction`` of |F_cut| (signed; a positive vertical component adds to the vertical force in
    the sheath's sense, as a spiral burr's pull toward its tip does). Defaults: the README's simulated
    world."""

    k_n_per_mm: Annotated[float, ranges.K_N_PER_MM] = 5.75
    velocity_exponent: Annotated[float, ranges.VELOCITY_EXPONENT] = 0.8
    time_constant_s: Annotated[float, ranges.CUT_TIME_CONSTANT_S] = 0.15
    noise_fraction: Annotated[float, ranges.NOISE_FRACTION] = 0.01
    noise_correlation_s: Annotated[float, ranges.NOISE_CORRELATION_S] = 0.3
    stall_stiffness_n_per_mm: Annotated[float, ranges.STALL_STIFFNESS_N_PER_MM] = 200.0
    vertical_fraction: Annotated[float, ranges.CUTTING_VERTICAL_FRACTION] = 0.1
    lateral_fraction: Annotated[float, ranges.CUTTING_LATERAL_FRACTION] = 0.05


class SheathParams(StrictModel):
    """k_c(z) as a piecewise-linear table over the deformation z (mm), the dura's stiffness, and the
    sheath's Coulomb ``friction`` on what it presses (a drag against the feed of friction · |contact
    force| while the engaged sheath slides)."""

    stiffness_n_per_mm: list[
        tuple[Annotated[float, ranges.DEFORMATION_MM], Annotated[float, ranges.SHEATH_STIFFNESS_N_PER_MM]]
    ] = [(0.0, 2.0), (1.5, 5.0)]
    dura_stiffness_n_per_mm: Annotated[float, ranges.DURA_STIFFNESS_N_PER_MM] = 2.0
    friction: Annotated[float, ranges.SHEATH_FRICTION] = 0.2

    @field_validator("stiffness_n_per_mm")
    @classmethod
    def _stiffness(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        return _check_table(v, "stiffness_n_per_mm")


class SensorParams(StrictModel):
    noise_n: Annotated[float, ranges.SENSOR_NOISE_N] = 0.02
    resolution_n: Annotated[float, ranges.SENSOR_RESOLUTION_N] = 0.0625
    drift_n_per_min: Annotated[float, ranges.SENSOR_DRIFT_N_PER_MIN] = 0.03
    latency_ticks: Annotated[int, ranges.LATENCY_TICKS] = 1
    rate_hz: Annotated[float, ranges.SENSOR_RATE_HZ] = 200.0


class ArmParams(StrictModel):
    """The arm's joint lag, its calibration errors, and its own external-wrench estimate (DESIGN.md
    section 4): per-axis Gaussian noise ``wrench_noise_n`` and a seeded per-axis bias of std
    ``wrench_bias_n``.

    Calibration: the world's arm is the hardware profile's DH with seeded Gaussian errors, std
    ``calibration_error_mm`` on every link's a and d and on the tool offset, std
    ``calibration_error_deg`` on every joint's zero offset and on the tool's tilt (``drivers.sim.
    calibration``)."""

    time_constant_s: Annotated[float, ranges.ARM_TIME_CONSTANT_S] = 0.02
    calibration_error_mm: Annotated[float, ranges.CALIBRATION_ERROR_MM] = 0.3
    calibration_error_deg: Annotated[float, ranges.CALIBRATION_ERROR_DEG] = 0.1
    wrench_noise_n: Annotated[float, ranges.WRENCH_NOISE_N] = 0.5
    wrench_bias_n: Annotated[float, ranges.WRENCH_BIAS_N] = 1.0
    wrench_estimate: bool = True
    """False: the arm has no external-wrench estimate (``JointState.external_force_n`` None)."""


EntryOffset = Annotated[float, ranges.ENTRY_OFFSET_MM]


class RegistrationParams(StrictModel):
    """Where the real burr hole is against the plan: ``entry_offset_mm`` (x feed, y, z up, path frame)
    moves the whole skull (the burr hole's edge, the lower surface, the dura) by that much."""

    entry_offset_mm: tuple[EntryOffset, EntryOffset, EntryOffset] = (0.1, 0.1, 0.1)


class SpindleParams(StrictModel):
    spin_up_s: Annotated[float, ranges.SPIN_S] = 1.0
    spin_down_s: Annotated[float, ranges.SPIN_S] = 1.0


class FaultSpec(StrictModel):
    """One injected fault; ``at_s`` counts from the entry into ``phase``. ``duration_s`` None means until
    the end of the run; ``magnitude`` None takes the kind's default (``DEFAULT_FAULT_MAGNITUDE``)."""

    kind: FaultKind
    phase: Literal["idle", "positioning", "insertion", "engagement", "milling", "retraction"] = "milling"
    at_s: Annotated[float, ranges.FAULT_AT_S] = 0.0
    duration_s: Annotated[float, ranges.FAULT_DURATION_S] | None = None
    magnitude: float | None = None
    """Its range depends on the kind (``scenario_ranges.FAULT_MAGNITUDE``)."""
    axis: Literal["feed", "vertical", "both"] | None = None
    """``sensor_drift`` and ``sensor_bias`` only: the force axis it acts on (default "both")."""

    @field_validator("magnitude", mode="plain")
    @classmethod
    def _magnitude(cls, v: object, info: ValidationInfo) -> float | None:
        if v is None:
            return None
        kind = info.data.get("kind")  # absent when the kind itself was refused
        rng: Range = ranges.fault_magnitude_range(kind) if isinstance(kind, str) else ranges.UNUSED_MAGNITUDE
        result: float = rng.validate(v)
        return result

    @model_validator(mode="after")
    def _axis_applies(self) -> FaultSpec:
        if self.axis is not None and self.kind not in AXIS_KINDS:
            raise ValueError(f"axis applies to {' and '.join(AXIS_KINDS)} only, not {self.kind}")
        return self

    @property
    def effective_axis(self) -> str:
        return "both" if self.axis is None else self.axis

    @property
    def effective_magnitude(self) -> float:
        if self.magnitude is not None:
            return self.magnitude
        return DEFAULT_FAULT_MAGNITUDE.get(self.kind, 0.0)

    @property
    def end_s(self) -> float:
        return math.inf if self.duration_s is None else self.at_s + self.duration_s


class Scenario(StrictModel):
    """A scenario file: overrides of the world and injected faults. Every key is optional."""

    skull: SkullOverride = SkullOverride()
    cutting: CuttingParams = CuttingParams()
    sheath: SheathParams = SheathParams()
    sensor: SensorParams = SensorParams()
    arm: ArmParams = ArmParams()
    registration: RegistrationParams = RegistrationParams()
    spindle: SpindleParams = SpindleParams()
    faults: list[FaultSpec] = []


def first_error(error: ValidationError) -> tuple[str, str]:
    """The first pydantic error as (dotted key, reason), worded for an operator."""
    err = error.errors()[0]
    key = ".".join(str(part) for part in err["loc"]) or "(top level)"
    if err["type"] == "extra_forbidden":
        return key, "unknown key"
    if err["type"] == "missing":
        return key, "required key is missing"
    reason = err["msg"].removeprefix("Value error, ")
    if isinstance(err.get("input"), str | int | float | bool):
        reason = f"{reason} (got {err['input']!r})"
    return key, reason


def read_toml(path: Path) -> dict[str, object]:
    """Parse a TOML file; errors become ``DriverConfigError`` naming the file."""
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise DriverConfigError(str(path), "(file)", "no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise DriverConfigError(str(path), "(syntax)", f"not valid TOML: {exc}") from None


def load_scenario(path: Path) -> Scenario:
    """Read and validate a scenario file. Raises ``DriverConfigError`` (one line: file, key, reason)."""
    data = read_toml(path)
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        key, reason = first_error(exc)
        raise DriverConfigError(str(path), key, reason) from None


@dataclass(frozen=True)
class WorldSetup:
    """Everything simulated hardware needs to build its world for one run.

    ``entry_point_m`` is the skull's lower surface at the start of the path (the burr hole's edge) in
    the arm's base frame; ``feed_direction`` the unit vector of the straight milling path (horizontal).
    ``mount``: the force sensor's mount and tool (the hardware profile's ``[mount]``): the simulated
    sensor reports in that frame; None: in the path frame (the world's own unit tests).
    """

    skull: SkullSpec
    scenario: Scenario
    entry_point_m: tuple[float, float, float]
    feed_direction: tuple[float, float, float]
    seed: int
    loop_rate_hz: float
    mount: SensorMount | None = None
