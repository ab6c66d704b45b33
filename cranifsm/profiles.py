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

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from cranifsm import profile_ranges as ranges
from cranifsm.errors import InputError
from drivers import scenario_ranges as world_ranges
from drivers.dh import ArmModel, DHJoint
from drivers.errors import DriverConfigError
from drivers.mount import DEFAULT_TOOL_CENTRE_OF_MASS_M, DEFAULT_TOOL_MASS_KG, SensorMount
from drivers.world import SkullSpec, first_error, read_toml
from safety import limits
from safety.overrun import GapLimitError, gap_limit_s, unsafe_gap_s

# Every number's range, unit and reason: cranifsm.profile_ranges (the README's "Input ranges").

MAX_VERTICAL_DESIRED_N = ranges.VERTICAL_DESIRED_N.high
"""A vertical set-point above this would press the sheath far harder than clinical practice (2 N)."""

MM_PER_M = 1000.0
MAX_INSERTION_BELOW_SURFACE_MM = 1.0
"""Insertion may end at most this far below the lower surface (on the dura): deeper risks the dura."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Thickness = Annotated[float, world_ranges.THICKNESS_MM]
SurfaceHeight = Annotated[float, world_ranges.SURFACE_HEIGHT_MM]


class ProfileSkull(SkullSpec):
    """The species' default skull plus the ranges a campaign draws random skulls from."""

    thickness_range_mm: tuple[Thickness, Thickness]
    surface_range_mm: tuple[SurfaceHeight, SurfaceHeight] = (-0.5, 0.5)

    def world_skull(self) -> SkullSpec:
        """The skull alone, as the simulated world takes it."""
        return SkullSpec(
            path_mm=self.path_mm,
            thickness_mm=self.thickness_mm,
            surface_mm=self.surface_mm,
            hard_spots=self.hard_spots,
        )


class Forces(Strict):
    vertical_desired_n: Annotated[float, ranges.VERTICAL_DESIRED_N]
    feed_desired_n: list[tuple[Annotated[float, ranges.VREF_MM_S], Annotated[float, ranges.FEED_DESIRED_N]]]
    """Desired feed-force magnitude per reference feed velocity: (V_ref mm/s, |F_feed,d| N)."""

    @field_validator("feed_desired_n")
    @classmethod
    def _table(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if not v:
            raise ValueError("needs at least one (V_ref mm/s, force N) row")
        speeds = [row[0] for row in v]
        if any(b <= a for a, b in itertools.pairwise(speeds)):
            raise ValueError(f"reference velocities must be strictly increasing, got {speeds}")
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
    """Optional tightening of the hard limits in ``safety.limits``; a looser value is rejected (each
    range ends at its hard limit)."""

    feed_force_limit_n: Annotated[float, ranges.FEED_FORCE_LIMIT_N] = limits.FEED_FORCE_LIMIT_N
    vertical_force_limit_n: Annotated[float, ranges.VERTICAL_FORCE_LIMIT_N] = limits.VERTICAL_FORCE_LIMIT_N
    feed_velocity_limit_mm_s: Annotated[float, ranges.FEED_VELOCITY_LIMIT_MM_S] = (
        limits.FEED_VELOCITY_LIMIT_MM_S
    )
    vertical_velocity_limit_mm_s: Annotated[float, ranges.VERTICAL_VELOCITY_LIMIT_MM_S] = (
        limits.VERTICAL_VELOCITY_LIMIT_MM_S
    )
    vertical_travel_limit_mm: Annotated[float, ranges.VERTICAL_TRAVEL_LIMIT_MM] = (
        limits.VERTICAL_TRAVEL_LIMIT_MM
    )
    vertical_descent_limit_mm: Annotated[float, ranges.VERTICAL_DESCENT_LIMIT_MM] = (
        limits.VERTICAL_DESCENT_LIMIT_MM
    )
    joint_velocity_limit_rad_s: Annotated[float, ranges.JOINT_VELOCITY_LIMIT_RAD_S] = (
        limits.JOINT_VELOCITY_LIMIT_RAD_S
    )
    loop_gap_limit_ms: Annotated[float, ranges.LOOP_GAP_LIMIT_MS] | None = None
    """Tightens the overrun policy's gap limit (``AnimalProfile.loop_gap_limit_s``); never loosens it."""


class Positioning(Strict):
    approach_height_mm: Annotated[float, ranges.APPROACH_HEIGHT_MM]
    """Height of the cutter tip above the entry point (the lower surface at the burr hole) at the
    approach pose; must clear the skull's top."""
    speed_mm_s: Annotated[float, ranges.POSITIONING_SPEED_MM_S] = 20.0
    acceleration_mm_s2: Annotated[float, ranges.POSITIONING_ACCELERATION_MM_S2] = 50.0
    settle_s: Annotated[float, ranges.SETTLE_S] = 0.3
    tare_samples: Annotated[int, ranges.TARE_SAMPLES] = 40
    arrival_tolerance_mm: Annotated[float, ranges.ARRIVAL_TOLERANCE_MM] = 0.2


class Insertion(Strict):
    depth_mm: Annotated[float, ranges.INSERTION_DEPTH_MM]
    """Descent along the cutter's axis from the approach pose; ends below the lower surface."""
    speed_mm_s: Annotated[float, ranges.AXIAL_SPEED_MM_S] = 1.0
    slowdown_s: Annotated[float, ranges.SLOWDOWN_S] = 0.25
    """Near a target height the speed is the remaining distance over this (an exponential approach)."""
    contact_limit_n: Annotated[float, ranges.CONTACT_LIMIT_N] = 1.5
    """Any tared force component beyond this while descending is unexpected contact."""


class Engagement(Strict):
    spindle_speed_rpm: Annotated[float, ranges.SPINDLE_SPEED_RPM] = 80_000.0
    at_speed_fraction: Annotated[float, ranges.AT_SPEED_FRACTION] = 0.95
    spindle_timeout_s: Annotated[float, ranges.SPINDLE_TIMEOUT_S] = 5.0
    pedal_timeout_s: Annotated[float, ranges.PEDAL_TIMEOUT_S] = 15.0
    """Shorter than ``timeout_s`` so that a pedal never pressed ends as ``pedal_released``."""
    raise_speed_mm_s: Annotated[float, ranges.RAISE_SPEED_MM_S] = 0.5
    contact_fraction: Annotated[float, ranges.CONTACT_FRACTION] = 0.5
    """Rising stops and force control takes over once the vertical force reaches this share of its
    set-point."""
    max_raise_mm: Annotated[float, ranges.MAX_RAISE_MM] = 2.0
    settle_band_pct: Annotated[float, ranges.SETTLE_BAND_PCT] = 5.0
    settle_s: Annotated[float, ranges.SETTLE_S] = 0.5
    timeout_s: Annotated[float, ranges.ENGAGEMENT_TIMEOUT_S] = 20.0


class Retraction(Strict):
    speed_mm_s: Annotated[float, ranges.AXIAL_SPEED_MM_S] = 2.0
    unload_force_n: Annotated[float, ranges.UNLOAD_FORCE_N] = 0.2
    max_unload_mm: Annotated[float, ranges.MAX_UNLOAD_MM] = 1.0
    backtrack_to_mm: Annotated[float, ranges.BACKTRACK_TO_MM] = -1.0
    """After a fault mid-path the cutter goes back along the milled kerf to this path position (in the
    burr hole, behind the path's start) before it lifts out."""
    exit_beyond_path_mm: Annotated[float, ranges.EXIT_BEYOND_PATH_MM] = 1.0
    """After a completed path the cutter moves on this far into the hole the path ends in, then lifts."""
    arrival_tolerance_mm: Annotated[float, ranges.ARRIVAL_TOLERANCE_MM] = 0.1


class ResolvedRate(Strict):
    position_gain_per_s: Annotated[float, ranges.RESOLVED_RATE_GAIN_PER_S] = 20.0
    orientation_gain_per_s: Annotated[float, ranges.RESOLVED_RATE_GAIN_PER_S] = 20.0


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

    def loop_gap_limit_s(self) -> float:
        """The overrun policy's gap limit (s, ``safety.overrun``): derived from the highest feed
        set-point, the feed-force limit and the feed-velocity limit, or ``limits.loop_gap_limit_ms``
        when that is tighter (``GapLimitError`` when it is looser)."""
        highest_n = max(abs(force) for _, force in self.forces.feed_desired_n)
        derived_s = unsafe_gap_s(
            highest_n, self.limits.feed_force_limit_n, self.limits.feed_velocity_limit_mm_s
        )
        ms = self.limits.loop_gap_limit_ms
        return gap_limit_s(derived_s, None if ms is None else ms / 1000.0)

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
        try:
            self.loop_gap_limit_s()
        except GapLimitError as exc:
            return ("limits.loop_gap_limit_ms", str(exc))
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


EntryCoordinate = Annotated[float, ranges.ENTRY_POINT_M]
DirectionComponent = Annotated[float, ranges.FEED_DIRECTION]


class Setup(Strict):
    entry_point_m: tuple[EntryCoordinate, EntryCoordinate, EntryCoordinate]
    feed_direction: tuple[DirectionComponent, DirectionComponent, DirectionComponent]

    @field_validator("feed_direction")
    @classmethod
    def _unit_horizontal(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(c * c for c in v))
        if norm < 1e-9 or abs(v[2]) > 1e-6 * norm:
            raise ValueError("must be a non-zero horizontal vector (z = 0)")
        return (v[0] / norm, v[1] / norm, 0.0)


Link = Annotated[float, ranges.LINK_M]
Angle = Annotated[float, ranges.ANGLE_DEG]
DHRow = tuple[Link, Angle, Link, Angle, Angle, Angle, Annotated[float, ranges.JOINT_MAX_VELOCITY_DEG_S]]


ToolOffset = Annotated[float, ranges.TOOL_OFFSET_M]


class ArmSection(Strict):
    dh: list[DHRow]
    """Rows: [a_m, alpha_deg, d_m, theta_offset_deg, lower_deg, upper_deg, max_velocity_deg_s]."""
    tool_offset_m: tuple[ToolOffset, ToolOffset, ToolOffset]
    home_deg: list[Angle]
    time_constant_s: Annotated[float, ranges.ARM_TIME_CONSTANT_S] = 0.02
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
    rate_hz: Annotated[float, ranges.LOOP_RATE_HZ] = 200.0
    realtime: Literal["enforce", "try", "off"] = "try"
    """Real-time scheduling of the loop's thread under ``--realtime`` (``cranifsm.loop.realtime``)."""


class Channels(Strict):
    """The force channels' stated accuracy (datasheet values): the F/T sensor's and the arm's own force
    estimate's. The safety layer's cross-check tolerance (``safety.plausibility``) and its stopping
    margins (``safety.margins``: the sensor's latency) are derived from them. The defaults are the
    simulated world's."""

    ft_noise_n: Annotated[float, ranges.FT_NOISE_N] = 0.02
    ft_resolution_n: Annotated[float, ranges.FT_RESOLUTION_N] = 0.0625
    ft_drift_n_per_min: Annotated[float, ranges.FT_DRIFT_N_PER_MIN] = 0.03
    ft_latency_s: Annotated[float, ranges.FT_LATENCY_S] = 0.005
    arm_noise_n: Annotated[float, ranges.ARM_NOISE_N] = 0.5
    arm_bias_n: Annotated[float, ranges.ARM_BIAS_N] = 1.0
    arm_latency_s: Annotated[float, ranges.ARM_LATENCY_S] = 0.0


MountAngle = Annotated[float, ranges.MOUNT_ANGLE_DEG]
MountOffset = Annotated[float, ranges.MOUNT_OFFSET_MM]
CentreOfMass = Annotated[float, ranges.TOOL_CENTRE_OF_MASS_MM]


class Mount(Strict):
    """The F/T sensor's mount on the arm's flange and the tool below it (``drivers.mount``): the core
    turns every sample from the sensor's axes into the path frame with the arm's kinematics and removes
    the tool's weight at the current orientation (``cranifsm.motion.sensor_frame``); the simulated sensor
    reports in these axes. The defaults: a sensor whose axes are the flange's, at the flange, carrying
    the simulated world's 0.5 kg craniotome."""

    sensor_rpy_deg: tuple[MountAngle, MountAngle, MountAngle] = (0.0, 0.0, 0.0)
    """Roll, pitch, yaw (°) of the sensor's axes about the flange's fixed x, y, z axes, in that order."""
    sensor_offset_mm: tuple[MountOffset, MountOffset, MountOffset] = (0.0, 0.0, 0.0)
    """The sensor's origin in the flange frame (mm)."""
    tool_mass_kg: Annotated[float, ranges.TOOL_MASS_KG] = DEFAULT_TOOL_MASS_KG
    tool_centre_of_mass_mm: tuple[CentreOfMass, CentreOfMass, CentreOfMass] = (
        MM_PER_M * DEFAULT_TOOL_CENTRE_OF_MASS_M[0],
        MM_PER_M * DEFAULT_TOOL_CENTRE_OF_MASS_M[1],
        MM_PER_M * DEFAULT_TOOL_CENTRE_OF_MASS_M[2],
    )
    """The tool's centre of mass in the sensor frame (mm)."""

    def sensor_mount(self) -> SensorMount:
        return SensorMount.from_rpy_deg(
            self.sensor_rpy_deg, self.sensor_offset_mm, self.tool_mass_kg, self.tool_centre_of_mass_mm
        )


RoleName = Literal["world", "arm", "force_sensor", "cutter", "console"]


class HardwareProfile(Strict):
    name: str = ""
    loop: Loop = Loop()
    drivers: dict[RoleName, str]
    arm: ArmSection
    setup: Setup
    force_sensor: dict[str, Any] = {}
    channels: Channels = Channels()
    mount: Mount = Mount()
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
