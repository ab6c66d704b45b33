"""Animal profiles and hardware profiles: TOML files validated by pydantic.

Unknown keys are rejected, values are range-checked, and a profile may tighten the safety layer's hard
limits but never loosen them. Every validation failure is an ``InputError`` whose text is one line:
``FILE: KEY: REASON``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from cranifsm.errors import InputError
from drivers.dh import ArmModel, DHJoint
from drivers.errors import DriverConfigError
from drivers.world import SkullSpec, first_error, read_toml
from safety import limits

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]

MAX_VERTICAL_DESIRED_N = 5.0
"""A vertical set-point above this would press the sheath far harder than clinical practice (2 N)."""

MAX_INSERTION_BELOW_SURFACE_MM = 1.0
"""Insertion may end at most this far below the lower surface (on the dura): deeper risks the dura."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ProfileSkull(SkullSpec):
    """The species' default skull plus the ranges a campaign draws random skulls from."""

    thickness_range_mm: tuple[Positive, Positive]
    surface_range_mm: tuple[float, float] = (-0.5, 0.5)

    def world_skull(self) -> SkullSpec:
        """The skull alone, as the simulated world takes it."""
        return SkullSpec(
            path_mm=self.path_mm,
            thickness_mm=self.thickness_mm,
            surface_mm=self.surface_mm,
            hard_spots=self.hard_spots,
        )


class Forces(Strict):
    vertical_desired_n: Annotated[float, Field(gt=0.0, le=MAX_VERTICAL_DESIRED_N)]
    feed_desired_n: list[tuple[Positive, Positive]]
    """Desired feed-force magnitude per reference feed velocity: (V_ref mm/s, |F_feed,d| N)."""

    @field_validator("feed_desired_n")
    @classmethod
    def _table(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if not v:
            raise ValueError("needs at least one (V_ref mm/s, force N) row")
        speeds = [row[0] for row in v]
        if any(b <= a for a, b in itertools.pairwise(speeds)):
            raise ValueError(f"reference velocities must be strictly increasing, got {speeds}")
        for vref, force in v:
            if vref > limits.FEED_VELOCITY_LIMIT_MM_S:
                raise ValueError(
                    f"V_ref {vref} mm/s exceeds the feed-velocity limit "
                    f"{limits.FEED_VELOCITY_LIMIT_MM_S} mm/s"
                )
            if force >= limits.FEED_FORCE_LIMIT_N:
                raise ValueError(
                    f"desired feed force {force} N is not below the {limits.FEED_FORCE_LIMIT_N} N limit"
                )
        return v

    def feed_desired_for(self, vref_mm_s: float) -> float:
        """Desired feed-force magnitude (N) at ``vref_mm_s``, linear between rows; outside the table's
        velocities it raises ValueError (the profile says nothing about them)."""
        rows = self.feed_desired_n
        low, high = rows[0][0], rows[-1][0]
        if not low - 1e-9 <= vref_mm_s <= high + 1e-9:
            raise ValueError(
                f"{vref_mm_s} mm/s is outside the profile's reference velocities {low}–{high} mm/s"
            )
        for (v0, f0), (v1, f1) in itertools.pairwise(rows):
            if v0 <= vref_mm_s <= v1:
                return f0 + (f1 - f0) * (vref_mm_s - v0) / (v1 - v0)
        return rows[0][1] if vref_mm_s <= low + 1e-9 else rows[-1][1]


class Limits(Strict):
    """Optional tightening of the hard limits in ``safety.limits``; a looser value is rejected."""

    feed_force_limit_n: Positive = limits.FEED_FORCE_LIMIT_N
    vertical_force_limit_n: Annotated[float, Field(lt=0.0, allow_inf_nan=False)] = (
        limits.VERTICAL_FORCE_LIMIT_N
    )
    feed_velocity_limit_mm_s: Positive = limits.FEED_VELOCITY_LIMIT_MM_S
    vertical_velocity_limit_mm_s: Positive = limits.VERTICAL_VELOCITY_LIMIT_MM_S
    vertical_travel_limit_mm: Positive = limits.VERTICAL_TRAVEL_LIMIT_MM
    vertical_descent_limit_mm: Positive = limits.VERTICAL_DESCENT_LIMIT_MM
    joint_velocity_limit_rad_s: Positive = limits.JOINT_VELOCITY_LIMIT_RAD_S

    @field_validator("feed_force_limit_n")
    @classmethod
    def _feed(cls, v: float) -> float:
        return _not_looser(v, limits.FEED_FORCE_LIMIT_N, "N", upper=True)

    @field_validator("vertical_force_limit_n")
    @classmethod
    def _vertical(cls, v: float) -> float:
        return _not_looser(v, limits.VERTICAL_FORCE_LIMIT_N, "N", upper=False)

    @field_validator("feed_velocity_limit_mm_s")
    @classmethod
    def _feed_v(cls, v: float) -> float:
        return _not_looser(v, limits.FEED_VELOCITY_LIMIT_MM_S, "mm/s", upper=True)

    @field_validator("vertical_velocity_limit_mm_s")
    @classmethod
    def _vert_v(cls, v: float) -> float:
        return _not_looser(v, limits.VERTICAL_VELOCITY_LIMIT_MM_S, "mm/s", upper=True)

    @field_validator("vertical_travel_limit_mm")
    @classmethod
    def _travel(cls, v: float) -> float:
        return _not_looser(v, limits.VERTICAL_TRAVEL_LIMIT_MM, "mm", upper=True)

    @field_validator("vertical_descent_limit_mm")
    @classmethod
    def _descent(cls, v: float) -> float:
        return _not_looser(v, limits.VERTICAL_DESCENT_LIMIT_MM, "mm", upper=True)

    @field_validator("joint_velocity_limit_rad_s")
    @classmethod
    def _joint(cls, v: float) -> float:
        return _not_looser(v, limits.JOINT_VELOCITY_LIMIT_RAD_S, "rad/s", upper=True)


def _not_looser(value: float, hard: float, unit: str, *, upper: bool) -> float:
    """``upper``: the limit is a maximum (a larger value loosens it); else a minimum (negative forces)."""
    looser = value > hard if upper else value < hard
    if looser:
        raise ValueError(
            f"{value} {unit} loosens the safety layer's hard limit of {hard} {unit}; "
            "profiles may only tighten"
        )
    return value


class Positioning(Strict):
    approach_height_mm: Annotated[float, Field(gt=0.0, le=100.0)]
    """Height of the cutter tip above the entry point (the lower surface at the burr hole) at the
    approach pose; must clear the skull's top."""
    speed_mm_s: Annotated[float, Field(gt=0.0, le=100.0)] = 20.0
    acceleration_mm_s2: Annotated[float, Field(gt=0.0, le=500.0)] = 50.0
    settle_s: Annotated[float, Field(ge=0.0, le=10.0)] = 0.3
    tare_samples: Annotated[int, Field(ge=1, le=2000)] = 40
    arrival_tolerance_mm: Annotated[float, Field(gt=0.0, le=5.0)] = 0.2


class Insertion(Strict):
    depth_mm: Positive
    """Descent along the cutter's axis from the approach pose; ends below the lower surface."""
    speed_mm_s: Annotated[float, Field(gt=0.0, le=limits.VERTICAL_VELOCITY_LIMIT_MM_S)] = 1.0
    slowdown_s: Annotated[float, Field(gt=0.0, le=5.0)] = 0.25
    """Near a target height the speed is the remaining distance over this (an exponential approach)."""
    contact_limit_n: Annotated[float, Field(gt=0.0, le=10.0)] = 1.5
    """Any tared force component beyond this while descending is unexpected contact."""


class Engagement(Strict):
    spindle_speed_rpm: Annotated[float, Field(gt=0.0, le=100_000.0)] = 80_000.0
    at_speed_fraction: Annotated[float, Field(gt=0.5, le=1.0)] = 0.95
    spindle_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    pedal_timeout_s: Annotated[float, Field(gt=0.0, le=600.0)] = 15.0
    """Shorter than ``timeout_s`` so that a pedal never pressed ends as ``pedal_released``."""
    raise_speed_mm_s: Annotated[float, Field(gt=0.0, le=limits.VERTICAL_VELOCITY_LIMIT_MM_S)] = 0.5
    contact_fraction: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.5
    """Rising stops and force control takes over once the vertical force reaches this share of its
    set-point."""
    max_raise_mm: Annotated[float, Field(gt=0.0, le=5.0)] = 2.0
    settle_band_pct: Annotated[float, Field(gt=0.0, le=50.0)] = 5.0
    settle_s: Annotated[float, Field(ge=0.0, le=10.0)] = 0.5
    timeout_s: Annotated[float, Field(gt=0.0, le=120.0)] = 20.0


class Retraction(Strict):
    speed_mm_s: Annotated[float, Field(gt=0.0, le=limits.VERTICAL_VELOCITY_LIMIT_MM_S)] = 2.0
    unload_force_n: Annotated[float, Field(ge=0.0, le=2.0)] = 0.2
    max_unload_mm: Annotated[float, Field(gt=0.0, le=2.0)] = 1.0
    backtrack_to_mm: Annotated[float, Field(le=0.0, ge=-5.0)] = -1.0
    """After a fault mid-path the cutter goes back along the milled kerf to this path position (in the
    burr hole, behind the path's start) before it lifts out."""
    exit_beyond_path_mm: Annotated[float, Field(ge=0.0, le=5.0)] = 1.0
    """After a completed path the cutter moves on this far into the hole the path ends in, then lifts."""
    arrival_tolerance_mm: Annotated[float, Field(gt=0.0, le=5.0)] = 0.1


class ResolvedRate(Strict):
    position_gain_per_s: Annotated[float, Field(gt=0.0, le=200.0)] = 20.0
    orientation_gain_per_s: Annotated[float, Field(gt=0.0, le=200.0)] = 20.0


class Controller(Strict):
    """``[controller]``: the resolved-rate gains, and one raw section per milling controller, which that
    controller validates itself (``cranifsm.control.registry``)."""

    resolved_rate: ResolvedRate = ResolvedRate()
    pid: dict[str, Any] = {}
    hybrid: dict[str, Any] = {}


class AnimalProfile(Strict):
    species: Literal["dog", "goat"] | str
    description: str = ""
    skull: ProfileSkull
    forces: Forces
    limits: Limits = Limits()
    positioning: Positioning
    insertion: Insertion
    engagement: Engagement = Engagement()
    retraction: Retraction = Retraction()
    controller: Controller = Controller()

    def consistency_problem(self) -> tuple[str, str] | None:
        """The first cross-section inconsistency as (dotted key, reason), or None."""
        low, high = self.skull.thickness_range_mm
        if not low < high:
            return (
                "skull.thickness_range_mm",
                f"{list(self.skull.thickness_range_mm)} must be (low, high) with low < high",
            )
        for s_mm, h in self.skull.thickness_mm:
            if not low <= h <= high:
                return (
                    "skull.thickness_mm",
                    f"default thickness {h} mm at {s_mm} mm is outside thickness_range_mm",
                )
        thickest = max(h for _, h in self.skull.thickness_mm)
        if self.positioning.approach_height_mm <= thickest:
            return (
                "positioning.approach_height_mm",
                f"{self.positioning.approach_height_mm} mm does not clear the default skull "
                f"({thickest} mm thick)",
            )
        below = self.insertion.depth_mm - self.positioning.approach_height_mm
        if not 0.0 < below <= MAX_INSERTION_BELOW_SURFACE_MM:
            return (
                "insertion.depth_mm",
                f"{self.insertion.depth_mm} mm ends {below:.2f} mm below the lower surface; it must end "
                f"(0, {MAX_INSERTION_BELOW_SURFACE_MM}] mm below it (approach height "
                f"{self.positioning.approach_height_mm} mm)",
            )
        for _, force in self.forces.feed_desired_n:
            if force >= self.limits.feed_force_limit_n:
                return (
                    "forces.feed_desired_n",
                    f"desired feed force {force} N is not below limits.feed_force_limit_n",
                )
        # The gate caps the cutter's speed along its axis in the bone at this limit: a phase speed
        # above it could never be reached (the phase would run slower than the profile says).
        vertical_limit = self.limits.vertical_velocity_limit_mm_s
        for key, speed in (
            ("insertion.speed_mm_s", self.insertion.speed_mm_s),
            ("engagement.raise_speed_mm_s", self.engagement.raise_speed_mm_s),
            ("retraction.speed_mm_s", self.retraction.speed_mm_s),
        ):
            if speed > vertical_limit:
                return (
                    key,
                    f"{speed} mm/s exceeds limits.vertical_velocity_limit_mm_s ({vertical_limit} mm/s)",
                )
        return None

    @property
    def insertion_below_surface_mm(self) -> float:
        return self.insertion.depth_mm - self.positioning.approach_height_mm


class Setup(Strict):
    entry_point_m: tuple[float, float, float]
    feed_direction: tuple[float, float, float]

    @field_validator("feed_direction")
    @classmethod
    def _unit_horizontal(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(c * c for c in v))
        if norm < 1e-9 or abs(v[2]) > 1e-6 * norm:
            raise ValueError("must be a non-zero horizontal vector (z = 0)")
        return (v[0] / norm, v[1] / norm, 0.0)


DHRow = tuple[float, float, float, float, float, float, Positive]


class ArmSection(Strict):
    dh: list[DHRow]
    """Rows: [a_m, alpha_deg, d_m, theta_offset_deg, lower_deg, upper_deg, max_velocity_deg_s]."""
    tool_offset_m: tuple[float, float, float]
    home_deg: list[float]
    time_constant_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.02
    """The arm's nominal joint-velocity lag (the safety layer's tracking supervision expects it)."""
    options: dict[str, Any] = {}

    @model_validator(mode="after")
    def _consistent(self) -> ArmSection:
        if len(self.dh) < 6:
            raise ValueError(f"dh has {len(self.dh)} joints; a 6-DOF tool pose needs at least 6")
        if len(self.home_deg) != len(self.dh):
            raise ValueError(f"home_deg has {len(self.home_deg)} values for {len(self.dh)} joints")
        for i, (row, home) in enumerate(zip(self.dh, self.home_deg, strict=True)):
            if not row[4] < row[5]:
                raise ValueError(f"joint {i + 1}: lower limit {row[4]}° is not below upper limit {row[5]}°")
            if not row[4] <= home <= row[5]:
                raise ValueError(f"joint {i + 1}: home {home}° is outside its limits")
        return self

    def model(self) -> ArmModel:
        joints = tuple(
            DHJoint(
                a_m=a,
                alpha_rad=math.radians(alpha),
                d_m=d,
                theta_offset_rad=math.radians(offset),
                lower_rad=math.radians(lower),
                upper_rad=math.radians(upper),
                max_velocity_rad_s=math.radians(vmax),
            )
            for a, alpha, d, offset, lower, upper, vmax in self.dh
        )
        return ArmModel(joints, self.tool_offset_m, tuple(math.radians(x) for x in self.home_deg))


class Loop(Strict):
    rate_hz: Annotated[float, Field(ge=50.0, le=1000.0)] = 200.0
    realtime: Literal["enforce", "try", "off"] = "try"
    """Real-time scheduling of the loop's thread under ``--realtime`` (``cranifsm.loop.realtime``)."""


RoleName = Literal["world", "arm", "force_sensor", "cutter", "console"]


class HardwareProfile(Strict):
    name: str = ""
    loop: Loop = Loop()
    drivers: dict[RoleName, str]
    arm: ArmSection
    setup: Setup
    force_sensor: dict[str, Any] = {}
    cutter: dict[str, Any] = {}
    console: dict[str, Any] = {}
    world: dict[str, Any] = {}

    @field_validator("drivers")
    @classmethod
    def _device_roles(cls, v: dict[str, str]) -> dict[str, str]:
        missing = [r for r in ("arm", "force_sensor", "cutter", "console") if r not in v]
        if missing:
            raise ValueError(f"names no driver for {', '.join(missing)}")
        return v

    def role_options(self, role: str) -> Mapping[str, Any]:
        section = getattr(self, role)
        return section.options if isinstance(section, ArmSection) else section

    @property
    def simulated(self) -> bool:
        return "world" in self.drivers


def _load(path: Path, model: type[Strict]) -> Any:
    try:
        data = read_toml(path)
    except DriverConfigError as exc:
        raise InputError(exc.source, exc.key, exc.reason) from None
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        key, reason = first_error(exc)
        raise InputError(str(path), key, reason) from None


def load_animal_profile(path: Path) -> AnimalProfile:
    """Read and validate an animal profile. Raises ``InputError``."""
    profile: AnimalProfile = _load(path, AnimalProfile)
    problem = profile.consistency_problem()
    if problem is not None:
        raise InputError(str(path), *problem)
    return profile


def load_hardware_profile(path: Path) -> HardwareProfile:
    """Read and validate a hardware profile. Raises ``InputError``."""
    profile: HardwareProfile = _load(path, HardwareProfile)
    return profile
