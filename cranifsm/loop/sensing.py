"""Stage 1 of the tick, read: every driver once, the arm's kinematics evaluated once, the sensor's
sample turned into the path frame with its tool's weight removed (``cranifsm.motion.sensor_frame``), and
tared.

A driver that raises is not fatal here: its error goes into ``TickInputs.read_errors`` and the safety
monitor decides (a lost arm link is a fault, and so on). The forces handed on are tared, weight-
compensated path-frame values, NaN while there is no valid sample or before the first joint state (the
sensor's orientation comes from the arm's kinematics; a tick whose arm read fails uses the last one).
"""

from __future__ import annotations

import math

from cranifsm.control.drift import DriftObserver
from cranifsm.motion.frame import MM_PER_M, PathFrame
from cranifsm.motion.kinematics import jacobian_and_pose
from cranifsm.motion.sensor_frame import SensorFrame
from cranifsm.procedure.io import TickInputs
from drivers.dh import ArmModel
from drivers.errors import DriverError
from drivers.mount import SensorMount, Vector
from drivers.registry import Hardware
from drivers.types import ConsoleState, CutterStatus, FloatArray, JointState, WrenchSample

TARE_SPREAD_LIMIT_N = 0.5
"""A tare is refused when, on either force axis, its samples span more than this (max − min, N). At rest
the simulated sensor's 40 samples span ~0.2 N (0.02 N noise and the 1/16 N resolution); a spike, a
knock or a sensor that is not at rest spans far more, and its mean would offset every later force."""


def _sample_std(total: float, total_sq: float, count: int) -> float:
    """The sample standard deviation from a sum and a sum of squares (0 for fewer than 2 values)."""
    if count < 2:
        return 0.0
    mean = total / count
    return math.sqrt(max(0.0, (total_sq - count * mean * mean) / (count - 1)))


SETTLE_TIME_CONSTANTS = 3.0
"""A low-pass has taken up 95 % of a step after this many time constants."""


class ForceTare:
    """Software tare: the mean of ``n`` new samples taken at rest, subtracted from every later sample.

    Done in the core rather than by the sensor's own bias command so that every sensor is tared the
    same way and the recording holds both raw and tared values. What is averaged is the sample in the
    sensor's own axes with the tool's weight at the current orientation already removed
    (``SensorFrame.weight_in_sensor_n``): ``offset_n`` is then the sensor's own zero offset, a constant of
    its frame, so a later change of orientation brings back neither the weight nor the offset.

    A tare whose samples span more than ``TARE_SPREAD_LIMIT_N`` on the path's feed or vertical axis is
    refused: ``rejected`` holds why, and ``done`` stays False.

    ``noise_fz_n``: the sample standard deviation of the vertical force over the tare (N; 0 before a
    tare holds): the sensor's own noise at rest, quantisation included, as measured on this sensor in
    this run rather than as stated (engagement's settle band is judged against it).
    """

    def __init__(self) -> None:
        self.offset_n: Vector = (0.0, 0.0, 0.0)
        """The sensor's zero offset in its own axes (N), weight removed; subtracted from every sample."""
        self.tares = 0
        """How many tares have held: it changes exactly when ``offset_n`` does (a number, not the
        offset tuple's identity, which compiled code does not keep)."""
        self.done = False
        self.active = False
        self.rejected: str | None = None
        self._needed = 0
        self._sums = [0.0, 0.0, 0.0]
        self._sum_fz = 0.0
        self._sum_sq_fz = 0.0
        self._count = 0
        self.noise_fz_n = 0.0
        self._range_fx = (math.inf, -math.inf)
        self._range_fz = (math.inf, -math.inf)

    def begin(self, samples: int) -> None:
        self.active, self.done, self.rejected = True, False, None
        self._needed, self._count, self._sums, self._sum_fz = samples, 0, [0.0, 0.0, 0.0], 0.0
        self._sum_sq_fz = 0.0
        self._range_fx = self._range_fz = (math.inf, -math.inf)

    def add(self, sensor_force_n: Vector, feed_n: float, vertical_n: float) -> None:
        """Use one new sample while a tare is under way: ``sensor_force_n`` in the sensor's axes with the
        tool's weight removed, ``feed_n``/``vertical_n`` the same sample in the path frame (untared);
        non-finite samples are skipped."""
        fx, fy, fz = sensor_force_n
        if not all(math.isfinite(v) for v in (fx, fy, fz, feed_n, vertical_n)):
            return
        sums = self._sums
        sums[0] += fx
        sums[1] += fy
        sums[2] += fz
        self._sum_fz += vertical_n
        self._sum_sq_fz += vertical_n * vertical_n
        self._range_fx = (min(self._range_fx[0], feed_n), max(self._range_fx[1], feed_n))
        self._range_fz = (min(self._range_fz[0], vertical_n), max(self._range_fz[1], vertical_n))
        self._count += 1
        if self._count >= self._needed:
            self.active = False
            spread_fx = self._range_fx[1] - self._range_fx[0]
            spread_fz = self._range_fz[1] - self._range_fz[0]
            if max(spread_fx, spread_fz) > TARE_SPREAD_LIMIT_N:
                self.rejected = (
                    f"tare samples span {spread_fx:.3f} N (feed) and {spread_fz:.3f} N (vertical); "
                    f"more than {TARE_SPREAD_LIMIT_N} N means the sensor was not at rest or is faulty"
                )
                return
            n = self._count
            self.offset_n = (sums[0] / n, sums[1] / n, sums[2] / n)
            self.tares += 1
            self.noise_fz_n = _sample_std(self._sum_fz, self._sum_sq_fz, n)
            self.done = True


class Sensing:
    def __init__(
        self,
        hardware: Hardware,
        model: ArmModel,
        frame: PathFrame,
        tare: ForceTare,
        mount: SensorMount | None = None,
        drift: DriftObserver | None = None,
    ) -> None:
        """``mount``: the sensor's mount and tool (the hardware profile's ``[mount]``; None: the
        defaults, ``SensorMount()``). ``drift``: the F/T drift observer (``cranifsm.control.drift``;
        None: one with the default settings), fed each new sample with the arm's estimate."""
        self._hw = hardware
        self._model = model
        if frame.z.tolist() != [0.0, 0.0, 1.0]:
            raise ValueError("the path frame's z must be the base frame's (vertical_row_mm_per_rad)")
        self._frame = frame
        self.sensor_frame = SensorFrame(mount or SensorMount(), frame, model.tool_offset_m)
        self.tare = tare
        self._last_sequence = -1
        # The last sample's path-frame forces and the tare offset they were computed with: a sample read
        # again (no new one this tick) keeps the forces it had, turned with the orientation at its arrival.
        self._last_forces: tuple[int, int, float, float] | None = None
        self.drift = drift or DriftObserver()
        self._drift_settle_s = SETTLE_TIME_CONSTANTS * self.drift.settings.time_constant_s
        """3τ of the observer, a constant of the run (handed on in every tick's inputs)."""
        self._drift_tare = 0
        self.free_air = False
        """Whether the sensor touches nothing now (the loop sets it from ``Procedure.in_free_air`` after
        each step, for the next tick's sample): its new samples then also go to the drift observer as
        readings of the drift itself."""
        self._z_row_m: list[float] = []
        self._z_row_of: FloatArray | None = None
        """The Jacobian of the last read and its third row as floats (``vertical_row_mm_per_rad``)."""
        """The tare offset the drift observer was referenced at (a new tare restarts it)."""

    @property
    def frame(self) -> PathFrame:
        return self._frame

    def vertical_row_mm_per_rad(self, inputs: TickInputs) -> list[float] | None:
        """The path-frame z row of the Jacobian at the measured joints: the tool tip's speed along the
        cutter's axis (mm/s, up positive) per rad/s of each joint; None without a joint state. The
        path frame's z is the base frame's by construction (``PathFrame``: z up), so the row is the
        Jacobian's third, taken as Python floats (cheaper here than a numpy product)."""
        jacobian = inputs.jacobian
        if jacobian is None:
            return None
        # This tick's row as the floats the Jacobian was built from (``read``), else read back out.
        z_row = self._z_row_m if jacobian is self._z_row_of else jacobian[2].tolist()
        return [MM_PER_M * x for x in z_row]

    def read(self, t_s: float) -> TickInputs:
        errors: dict[str, str] = {}
        wrench: WrenchSample | None = None
        joints: JointState | None = None
        cutter: CutterStatus | None = None
        console: ConsoleState | None = None
        try:
            wrench = self._hw.force_sensor.read()
        except DriverError as exc:
            errors["force_sensor"] = str(exc)
        try:
            joints = self._hw.arm.read_state()
        except DriverError as exc:
            errors["arm"] = str(exc)
        try:
            cutter = self._hw.cutter.read_status()
        except DriverError as exc:
            errors["cutter"] = str(exc)
        try:
            console = self._hw.console.read()
        except DriverError as exc:
            errors["console"] = str(exc)

        tool = jacobian = tip_m = None
        sensor_frame = self.sensor_frame
        if joints is not None:
            # The pose's rotation and tip also as the floats it was built from: no array read back.
            jacobian, tool, rotation, tip_m, self._z_row_m = jacobian_and_pose(
                self._model, joints.positions_rad
            )
            self._z_row_of = jacobian
            sensor_frame.orient(rotation)

        new_sample = wrench is not None and wrench.sequence != self._last_sequence
        feed_n = vertical_n = math.nan
        if wrench is not None:
            if new_sample:
                self._last_sequence = wrench.sequence
            tare = self.tare
            last = self._last_forces
            repeated = not new_sample and last is not None and last[0] == wrench.sequence
            if repeated and last is not None and last[1] == tare.tares:
                feed_n, vertical_n = last[2], last[3]
            elif sensor_frame.oriented:
                raw = (wrench.fx_n, wrench.fy_n, wrench.fz_n)
                if new_sample and tare.active:
                    wx, wy, wz = sensor_frame.weight_in_sensor_n()
                    untared_feed, _, untared_vertical = sensor_frame.force_to_path(raw)
                    tare.add((raw[0] - wx, raw[1] - wy, raw[2] - wz), untared_feed, untared_vertical)
                offset = tare.offset_n
                ox, oy, oz = offset
                feed_n, _, vertical_n = sensor_frame.force_to_path((raw[0] - ox, raw[1] - oy, raw[2] - oz))
                self._last_forces = (wrench.sequence, tare.tares, feed_n, vertical_n)

        path = self._frame.point_to_path(tip_m) if tip_m is not None else None
        # Positional, in the fields' order: cheaper than keywords in every tick.
        inputs = TickInputs(
            t_s, wrench, new_sample, feed_n, vertical_n, joints, cutter, console, tool, jacobian, path, errors
        )
        if joints is not None and tool is not None and joints.external_force_n is not None:
            # The arm reports in its base frame: rotate it like the tool's position (no tare: the
            # arm's estimate is of the external force alone, its payload already compensated).
            feed, _, vertical = self._frame.force_to_path(joints.external_force_n)
            inputs.arm_feed_force_n, inputs.arm_vertical_force_n = feed, vertical
        self._observe_drift(inputs)
        return inputs

    def _observe_drift(self, inputs: TickInputs) -> None:
        """Feed the drift observer this tick's new sample and the arm's estimate, and hand on its
        correction (``TickInputs.drift_feed_n``/``drift_vertical_n``); the reading itself is kept."""
        drift, tare = self.drift, self.tare
        t_s = inputs.t_s
        if not tare.done:
            return
        if self._drift_tare != tare.tares:
            self._drift_tare = tare.tares
            drift.tared(t_s)
        if inputs.new_sample and self.sensor_frame.oriented:
            drift.update(
                t_s,
                inputs.feed_force_n,
                inputs.vertical_force_n,
                inputs.arm_feed_force_n,
                inputs.arm_vertical_force_n,
            )
            if self.free_air:
                drift.free_air(t_s, inputs.feed_force_n, inputs.vertical_force_n)
        inputs.drift_feed_n, inputs.drift_vertical_n = drift.correction(t_s)
        inputs.drift_clamp_n = drift.clamp_n(t_s)
        inputs.drift_settle_s = self._drift_settle_s
