"""``SimWorld``: the simulated world's state and its time step (DESIGN.md section 4).

Per control tick the loop reads every device (the state at world time t), computes, writes the arm
and cutter commands, and calls ``step(dt)``, which moves the world to t + dt:

1. the injected faults active at t set up the step (skull changes, stops, pedal, spindle conditions);
2. the spindle ramps and the arm's joints follow their commands (both as of t);
3. the tool tip's new position gives the path-frame coordinates, the feed velocity and the contact
   with the skull, from which the feed and vertical forces follow (``drivers.sim.physics``);
4. the sensor takes the samples due by t + dt.

Path frame: origin ``entry_point_m`` (the lower surface at the burr hole's edge) moved by the scenario's
``[registration] entry_offset_mm`` (the real burr hole is not where the plan puts it), x the feed
direction, z world up, y = z × x. The tip at p (m) is at path position s = 1000·(p − o)·x mm, lateral offset
1000·(p − o)·y mm and height 1000·(p − o)·z mm; its deformation is z = height − surface(s).

Cutting. While the sheath is engaged over bone (0 ≤ s ≤ path_mm) the cutting force follows
F* = −k·h(s)·hard(s)·(max(v, 0)/1 mm/s)^a through a first-order lag, with band-limited noise on top.
It cuts only while the spindle is at cutting speed; the cut front is the furthest position milled at
speed, and a cutter pushed beyond it meets the stall spring. Off the bone (not engaged, or outside the
path) there is no feed force at all: the lagged force and its noise drop to 0 at once.

The less kind world. The cutting force (lagged, with its noise) also pushes on the cutter's axis and
sideways: ``vertical_fraction`` and ``lateral_fraction`` of its magnitude, added to the vertical force
and carried as the lateral one. The engaged sheath drags on what it presses (bone, or the dura):
``friction`` times its contact force, against the feed (``physics.sheath_drag_n``). The arm's tool is
where the world's own, miscalibrated kinematics put it (``drivers.sim.calibration``), and the sensor
reports in its own axes: those of the setup's mount on the world's own flange, tilted with the tool
(``drivers.sim.sensor_pose``; without a mount, the path frame's turned by the tilt), its tool's weight
included. ``GroundTruth.vertical_force_n`` is the sheath's contact force alone (on the lower surface, or
on the dura: then equal to ``dura_force_n``), the quantity the controllers hold at the set-point and the
dura limit protects; the sensor reads it plus the cut's vertical component, so that component never
hides the dura's load from ``dura_breach``.
"""

from __future__ import annotations

import math

import numpy as np

from drivers.dh import ArmModel
from drivers.errors import DriverConfigError
from drivers.scenario_ranges import MAX_LATENCY_TICKS
from drivers.sim.arm import ArmDynamics, ToolKinematics
from drivers.sim.calibration import calibrate
from drivers.sim.faults import FaultSchedule
from drivers.sim.noise import NormalStream, OrnsteinUhlenbeck
from drivers.sim.physics import (
    BURR_HOLE_EDGE_TOLERANCE_MM,
    contact_forces_n,
    cutting_force_target_n,
    cutting_noise_std_n,
    lag_fraction,
    next_engagement,
    sheath_drag_n,
    stall_force_n,
)
from drivers.sim.records import make_ground_truth
from drivers.sim.sensor import SensorModel
from drivers.sim.sensor_pose import SensorPose
from drivers.sim.skull import Skull
from drivers.sim.spindle import SpindleDrive
from drivers.sim.supervisor import Supervisor
from drivers.sim.tables import PiecewiseLinear
from drivers.sim.wrench_estimate import WrenchEstimate
from drivers.world import (
    NO_SOFTWARE_FAULTS,
    GroundTruth,
    SensorParams,
    SimulatedWorld,
    SoftwareFaults,
    WorldSetup,
)

MM_PER_M = 1000.0
MS_PER_S = 1000.0
FEED_DIRECTION_VERTICAL_TOLERANCE = 1e-6
"""The feed direction must be horizontal: its unit vector's vertical component at most this."""

SETUP_SOURCE = "simulated world"
"""``DriverConfigError.source`` for errors in the world setup (it does not come from one file)."""


def _path_axes(
    feed_direction: tuple[float, float, float],
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Unit x (the feed direction) and y = z × x of the path frame. Raises ``DriverConfigError`` if the
    feed direction is zero, not finite or not horizontal."""
    fx, fy, fz = (float(c) for c in feed_direction)
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if not (math.isfinite(norm) and norm > 0.0):
        raise DriverConfigError(
            SETUP_SOURCE, "feed_direction", f"must be a non-zero vector (got {feed_direction})"
        )
    x = (fx / norm, fy / norm, fz / norm)
    if abs(x[2]) > FEED_DIRECTION_VERTICAL_TOLERANCE:
        raise DriverConfigError(SETUP_SOURCE, "feed_direction", f"must be horizontal (got {feed_direction})")
    # y = z × x with z = (0, 0, 1).
    y = (-x[1], x[0], 0.0)
    return x, y


SURFACE_STEP_BEHIND_MM = 0.5
"""An injected surface step starts this far behind the cutter (half a burr's width): the cutter is on it."""


class SimWorld(SimulatedWorld):
    """The simulated world: skull, arm, spindle, sensor, supervisor and the injected faults.

    The device drivers in ``drivers.sim.devices`` read from and write to it; ``step`` is only called by
    the loop's thread. Ground truth (``truth()``) is never shown to the controllers.
    """

    def __init__(self, setup: WorldSetup, arm_model: ArmModel) -> None:
        scenario = setup.scenario
        self.setup = setup
        self.arm_model = arm_model
        self.skull = Skull(setup.skull)
        self.faults = FaultSchedule(scenario.faults)
        self.supervisor = Supervisor()

        cutting = scenario.cutting
        self._k_n_per_mm = cutting.k_n_per_mm
        self._velocity_exponent = cutting.velocity_exponent
        self._cut_time_constant_s = cutting.time_constant_s
        self._noise_fraction = cutting.noise_fraction
        self._stall_stiffness_n_per_mm = cutting.stall_stiffness_n_per_mm
        self._vertical_fraction = cutting.vertical_fraction
        self._lateral_fraction = cutting.lateral_fraction
        self._sheath_stiffness = PiecewiseLinear(scenario.sheath.stiffness_n_per_mm)
        self._dura_stiffness_n_per_mm = scenario.sheath.dura_stiffness_n_per_mm
        self._friction = scenario.sheath.friction

        # One seed; independent child streams so that, say, a different loop rate (more cutting-noise
        # draws) leaves the sensor's noise and bias unchanged.
        # The arm's wrench estimate is the fourth child and its calibration the fifth: spawning them
        # leaves the first ones unchanged.
        sensor_setup_rng, sensor_noise_rng, cutting_rng, wrench_rng, calibration_rng = np.random.default_rng(
            setup.seed
        ).spawn(5)
        self._x_axis, self._y_axis = _path_axes(setup.feed_direction)
        arm_params = scenario.arm
        self.calibration = calibrate(
            arm_model,
            arm_params.calibration_error_mm,
            arm_params.calibration_error_deg,
            calibration_rng,
            self._x_axis,
            self._y_axis,
            registered_at_m=setup.entry_point_m,
        )
        self._tip_offset_m = self.calibration.tip_offset_m
        self.arm = ArmDynamics(arm_model, arm_params.time_constant_s)
        self.kinematics = ToolKinematics(self.calibration.model)
        self.spindle = SpindleDrive(scenario.spindle.spin_up_s, scenario.spindle.spin_down_s)
        # The sensor's true axes: the mount's on the world's own flange at the arm's joints (every
        # step), or without a mount the path frame's turned by the tool's tilt (fixed).
        self._sensor_pose = (
            None
            if setup.mount is None
            else SensorPose(
                self.calibration.model, self.calibration.tool_tilt, setup.mount, self._x_axis, self._y_axis
            )
        )
        self.sensor = self._new_sensor(scenario.sensor, sensor_setup_rng, sensor_noise_rng)
        self._cutting_noise = OrnsteinUhlenbeck(cutting.noise_correlation_s, NormalStream(cutting_rng))

        ox_mm, oy_mm, oz_mm = scenario.registration.entry_offset_mm
        x, y = self._x_axis, self._y_axis
        self._origin_m = tuple(
            float(c) + (ox_mm * x[i] + oy_mm * y[i] + (oz_mm if i == 2 else 0.0)) / MM_PER_M
            for i, c in enumerate(setup.entry_point_m)
        )
        self.wrench_estimate = (
            WrenchEstimate(scenario.arm, wrench_rng, self._x_axis, self._y_axis)
            if scenario.arm.wrench_estimate
            else None
        )

        self._t_s = 0.0
        self._step_index = 0
        self._cut_dt_s = -1.0
        self._cut_alpha = 0.0
        # Contact state (mm, mm/s, N).
        self._s_mm = 0.0
        self._lateral_mm = 0.0
        self._height_mm = 0.0
        self._deformation_mm = 0.0
        self._feed_velocity_mm_s = 0.0
        self._engaged = False
        self._cut_front_mm = 0.0
        self._cutting_force_n = 0.0
        self._feed_force_n = 0.0
        self._vertical_force_n = 0.0
        self._lateral_force_n = 0.0
        self._dura_force_n = 0.0
        self._sensed_vertical_n = 0.0
        """The whole vertical force on the cutter, as a perfect sensor reads it: the sheath's contact (the
        truth's vertical force) plus the cut's vertical component."""
        # Fault bookkeeping: step index at which each loop_overrun fired, s at each surface step's onset.
        self._overrun_fired_at: dict[int, int] = {}
        self._surface_step_from_mm: dict[int, float] = {}
        self._truth: GroundTruth | None = None

        self._tool_m = self._tool_position()
        self._s_mm = self._locate()[0]  # so the first step's feed velocity starts from rest
        self._update_contact(dt_s=0.0)
        self._sense(0.0)

    def configure_sensor(self, rate_hz: float | None, latency_s: float | None) -> None:
        """The hardware profile's sensor: its sample rate (Hz) and latency (s, rounded to whole sample
        periods). A scenario's ``[sensor] rate_hz`` / ``latency_ticks``, when it sets them, win (a
        scenario is a test condition on top of the hardware). Before the first step only: the sensor is
        rebuilt from the same seeded streams, so a configuration that changes nothing changes no sample.
        Raises ``ValueError`` after the first step or for a latency beyond ``MAX_LATENCY_TICKS``."""
        if self._step_index:
            raise ValueError("the sensor can be configured only before the world's first step")
        params = self.setup.scenario.sensor
        explicit = params.model_fields_set
        update: dict[str, float | int] = {}
        if rate_hz is not None and "rate_hz" not in explicit:
            update["rate_hz"] = float(rate_hz)
        if latency_s is not None and "latency_ticks" not in explicit:
            ticks = latency_s * float(update.get("rate_hz", params.rate_hz))
            if not ticks <= MAX_LATENCY_TICKS:  # before round(): an absurd latency overflows it
                raise ValueError(f"latency_s: {latency_s} s is more than {MAX_LATENCY_TICKS} sample periods")
            update["latency_ticks"] = round(ticks)
        if not update:
            return
        new = SensorParams.model_validate({**params.model_dump(), **update})
        setup_rng, noise_rng, _ = np.random.default_rng(self.setup.seed).spawn(3)
        self.sensor = self._new_sensor(new, setup_rng, noise_rng)
        self._sense(0.0, arm_estimate=False)

    def _new_sensor(
        self, params: SensorParams, setup_rng: np.random.Generator, noise_rng: np.random.Generator
    ) -> SensorModel:
        pose, mount = self._sensor_pose, self.setup.mount
        if pose is None or mount is None:
            sensor = SensorModel(params, setup_rng, noise_rng)
            if self.calibration.sensor_rotation is not None:
                sensor.orient(self.calibration.sensor_rotation)
            return sensor
        return SensorModel(params, setup_rng, noise_rng, mount, pose.tip_m)

    # ----------------------------------------------------------------------------------------------
    # SimulatedWorld

    @property
    def t_s(self) -> float:
        return self._t_s

    def step(self, dt_s: float) -> None:
        """Advance the world by ``dt_s`` (> 0) with the newest commands. Raises ``ValueError`` otherwise."""
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"a world step must be positive and finite, got {dt_s!r}")
        t0 = self._t_s
        faults = self.faults
        if faults.armed:
            self._apply_skull_faults(t0)
            estop = faults.is_active("estop", t0)
            self.spindle.step(
                dt_s,
                pedal_held=self.pedal_held(t0),
                drive_fault=faults.is_active("spindle_fault", t0),
                estop=estop,
                no_start=faults.is_active("spindle_no_start", t0),
                stalled=faults.is_active("spindle_stall", t0),
            )
            follow = not (estop or faults.is_active("arm_fault", t0) or faults.is_active("arm_tracking", t0))
        else:
            self.spindle.step(
                dt_s,
                pedal_held=self.supervisor.pedal_held(t0),
                drive_fault=False,
                estop=False,
                no_start=False,
                stalled=False,
            )
            follow = True
        if self.arm.step(dt_s, t0, follow=follow):
            self._tool_m = self._tool_position()
        self._t_s = t0 + dt_s
        self._step_index += 1
        self._update_contact(dt_s)
        self._sense(self._t_s)
        self._truth = None

    def enter_phase(self, phase: str, t_s: float) -> None:
        self.faults.enter_phase(phase, t_s)
        self.supervisor.on_phase(phase, t_s)

    def software_faults(self) -> SoftwareFaults:
        """``loop_overrun`` adds its magnitude (ms) of compute to the one tick at its onset (the first
        tick whose time reaches it); ``controller_error`` makes the controller raise while active."""
        faults = self.faults
        if not faults.armed:
            return NO_SOFTWARE_FAULTS
        t_s = self._t_s
        extra_s = 0.0
        for w in faults.windows("loop_overrun"):
            if w.started(t_s):
                fired_at = self._overrun_fired_at.setdefault(w.index, self._step_index)
                if fired_at == self._step_index:
                    extra_s += max(0.0, w.magnitude) / MS_PER_S
        raises = faults.is_active("controller_error", t_s)
        if extra_s == 0.0 and not raises:
            return NO_SOFTWARE_FAULTS
        return SoftwareFaults(extra_compute_s=extra_s, controller_raises=raises)

    def truth(self) -> GroundTruth:
        """The ground truth now, built at the first call after a step and kept until the next step
        (the loop reads it once a tick). Built positionally, in ``GroundTruth``'s field order (keywords
        cost a third of the build), the milled length clamped by comparisons (``min``/``max``'s values)."""
        truth = self._truth
        if truth is None:
            # min(max(front, 0.0), path) as comparisons: max keeps its first argument unless the
            # second is greater, min unless the second is smaller (-0.0 and NaN kept as they were).
            milled_mm = self._cut_front_mm
            if milled_mm < 0.0:
                milled_mm = 0.0
            path_mm = self.skull.path_mm
            if path_mm < milled_mm:
                milled_mm = path_mm
            deformation_mm = self._deformation_mm
            truth = self._truth = make_ground_truth(
                self._t_s,
                self._feed_force_n,
                self._vertical_force_n,
                self._s_mm,
                self._lateral_mm,
                deformation_mm,
                self._feed_velocity_mm_s,
                milled_mm,
                self.spindle.speed_rpm,
                self._engaged,
                deformation_mm < 0.0,
                self._dura_force_n,
            )
        return truth

    # ----------------------------------------------------------------------------------------------
    # What the device drivers ask

    def fault_active(self, kind: str) -> bool:
        """Whether an injected fault of ``kind`` acts now."""
        return self.faults.is_active(kind, self._t_s)

    def pedal_held(self, t_s: float | None = None) -> bool:
        """Whether the pedal is down at ``t_s`` (default now): the supervisor holds it and no
        ``pedal_release`` is active."""
        t = self._t_s if t_s is None else t_s
        return self.supervisor.pedal_held(t) and not self.faults.is_active("pedal_release", t)

    # ----------------------------------------------------------------------------------------------
    # The step's parts

    def _tool_position(self) -> tuple[float, float, float]:
        """The tool tip (m, base frame) where the world's own kinematics put it, registered at the burr
        hole (``drivers.sim.calibration``)."""
        x, y, z = self.kinematics.position_m(self.arm.positions_rad)
        dx, dy, dz = self._tip_offset_m
        return x + dx, y + dy, z + dz

    def _sense(self, t_s: float, *, arm_estimate: bool = True) -> None:
        """The sensor (in its own axes at the arm's true orientation) and the arm's estimate take the
        forces at ``t_s``."""
        feed_n, lateral_n, vertical_n = self._feed_force_n, self._lateral_force_n, self._sensed_vertical_n
        pose = self._sensor_pose
        if pose is not None:
            self.sensor.orient(pose.sensor_from_path(self.arm.positions_rad))
        self.sensor.advance(t_s, feed_n, vertical_n, self.faults, lateral_n)
        if arm_estimate and self.wrench_estimate is not None:
            self.wrench_estimate.update(feed_n, vertical_n, lateral_n)

    def _locate(self) -> tuple[float, float, float]:
        """The tip's (s, lateral, height) in mm in the path frame."""
        px, py, pz = self._tool_m
        ox, oy, oz = self._origin_m
        dx, dy, dz = px - ox, py - oy, pz - oz
        x, y = self._x_axis, self._y_axis
        return (
            MM_PER_M * (dx * x[0] + dy * x[1] + dz * x[2]),
            MM_PER_M * (dx * y[0] + dy * y[1]),
            MM_PER_M * dz,
        )

    def _apply_skull_faults(self, t_s: float) -> None:
        steps: list[tuple[float, float]] = []
        for w in self.faults.windows("surface_step"):
            if w.active(t_s):
                # The step begins just behind where the cutter is at the fault's onset, so that a cutter
                # standing still (nanometres of jitter) stays on the stepped side.
                from_mm = self._surface_step_from_mm.setdefault(w.index, self._s_mm - SURFACE_STEP_BEHIND_MM)
                steps.append((from_mm, w.magnitude))
        factor = 1.0
        for w in self.faults.active("hard_bone", t_s):
            factor *= w.magnitude
        self.skull.set_injections(steps, factor)

    def _update_contact(self, dt_s: float) -> None:
        """Contact and forces at the tip's new position, ``dt_s`` after the previous one (0: at rest)."""
        s_mm, self._lateral_mm, height_mm = self._locate()
        velocity_mm_s = (s_mm - self._s_mm) / dt_s if dt_s > 0.0 else 0.0
        skull = self.skull
        path_mm = skull.path_mm
        surface_mm, thickness_mm, hardness = skull.at(s_mm)
        deformation_mm = height_mm - surface_mm
        engaged = next_engagement(self._engaged, s_mm, deformation_mm, path_mm)
        noise = self._cutting_noise.step(dt_s) if dt_s > 0.0 else self._cutting_noise.value

        at_speed = self.spindle.at_cutting_speed()
        if at_speed and self._engaged and s_mm > self._cut_front_mm:
            # Milled up to here: a cutter at speed that was in the bone at the step's start cut its way
            # (through the path's end too, so a finished path counts as milled in full).
            self._cut_front_mm = s_mm
        if engaged and 0.0 <= s_mm <= path_mm:
            if at_speed:
                target_n = cutting_force_target_n(
                    self._k_n_per_mm,
                    thickness_mm,
                    hardness,
                    velocity_mm_s,
                    self._velocity_exponent,
                )
            else:
                target_n = 0.0
            if dt_s != self._cut_dt_s:
                self._cut_dt_s = dt_s
                self._cut_alpha = lag_fraction(dt_s, self._cut_time_constant_s)
            cutting_n = self._cutting_force_n + (target_n - self._cutting_force_n) * self._cut_alpha
            sigma_n = cutting_noise_std_n(self._noise_fraction, cutting_n, velocity_mm_s)
            # The burr hole's edge zone counts as open: nothing there to stall against.
            front_mm = max(self._cut_front_mm, BURR_HOLE_EDGE_TOLERANCE_MM)
            stall_n = stall_force_n(s_mm, front_mm, self._stall_stiffness_n_per_mm)
            cut_n = cutting_n + sigma_n * noise
            feed_n = cut_n + stall_n
        else:
            cutting_n = 0.0
            cut_n = 0.0
            feed_n = 0.0

        contact_n, wall_n = contact_forces_n(
            engaged=engaged,
            s_mm=s_mm,
            height_mm=height_mm,
            surface_mm=surface_mm,
            top_mm=surface_mm + thickness_mm,
            cut_front_mm=self._cut_front_mm,
            path_mm=path_mm,
            stiffness_n_per_mm=self._sheath_stiffness,
            dura_stiffness_n_per_mm=self._dura_stiffness_n_per_mm,
            stall_stiffness_n_per_mm=self._stall_stiffness_n_per_mm,
        )
        if engaged:
            # Engaged, the contact is the sheath's (on the bone, or on the dura): it drags as it slides.
            feed_n += sheath_drag_n(self._friction, contact_n, velocity_mm_s)
        else:
            # Not engaged: a cutter that moved sideways into the uncut bone meets its wall along the feed.
            feed_n += wall_n
        cut_magnitude_n = abs(cut_n)
        self._lateral_force_n = self._lateral_fraction * cut_magnitude_n
        # The sensor reads the whole vertical force on the cutter, the cut's component included; the
        # truth is the sheath's contact alone (on the bone, or on the dura): the controlled quantity.
        self._sensed_vertical_n = contact_n + self._vertical_fraction * cut_magnitude_n
        self._dura_force_n = contact_n if deformation_mm < 0.0 else 0.0
        self._vertical_force_n = contact_n
        self._s_mm = s_mm
        self._height_mm = height_mm
        self._deformation_mm = deformation_mm
        self._feed_velocity_mm_s = velocity_mm_s
        self._engaged = engaged
        self._cutting_force_n = cutting_n
        self._feed_force_n = feed_n
