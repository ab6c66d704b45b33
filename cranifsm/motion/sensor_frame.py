"""The force/torque sensor's readings in the path frame, with the tool's weight removed.

A sensor reports in its own frame S at its mount (``drivers.mount``). With R_PB the path frame's axes in
the base frame (``PathFrame``: rows x, y, z), R_BF the flange's rotation in the base frame from the
arm's forward kinematics at the measured joints, and R_FS the mount's rotation, a force f_S in the
sensor's axes is, in the path frame,

    f_P = R_PS · f_S − W_P,    R_PS = R_PB · R_BF · R_FS,    W_P = (0, 0, −m·g)

W_P is the tool's weight, which the sensor measures along with every contact force; in the path frame
(z up, the base frame's z) it is the same at every orientation, so removing it costs one addition. In the
sensor's own axes it turns with the arm: W_S = R_PSᵀ · W_P = −m·g · (R_PS's third row), which is what a
tare at rest must remove before averaging (``cranifsm.loop.sensing.ForceTare``), so that the tare keeps
only the sensor's own zero offset, a constant of the sensor frame, and a later change of orientation
brings back neither the weight nor that offset.

Torques (``wrench_to_path``): the weight's torque about the sensor's origin is c_S × W_S (c_S the tool's
centre of mass); the torque of the remaining wrench is carried to the tool tip with the lever arm from the
tip to the sensor's origin (the mount's offset minus the tool offset, in the flange frame):

    τ_tip = R_PS · (τ_S − c_S × W_S) + R_PF · (o_F − t_F) × f_P

A point contact at the tip then shows no torque. The loop needs only the forces (``force_to_path``).

Cost: R_FS and R_PB are constants; per tick ``orient`` only keeps R_BF and ``force_to_path`` turns the
one vector three times (27 multiplications on Python floats: cheaper than forming R_PS, two 3×3
products, and for 3-vectors several times cheaper than numpy). R_PS itself is formed only when asked for
(``to_path``, ``weight_in_sensor_n``: during a tare, and for torques).
"""

from __future__ import annotations

from cranifsm.motion.frame import PathFrame
from drivers.mount import Matrix, SensorMount, Vector, apply, cross, matmul


class NotOrientedError(RuntimeError):
    """A sensor reading was asked for before any flange rotation was known (no joint state yet)."""


class SensorFrame:
    """The mount's constants and the newest flange rotation (``orient``); see the module."""

    __slots__ = ("_com_m", "_flange", "_lever_m", "_mount", "_path", "_to_path", "_weight_n")

    def __init__(self, mount: SensorMount, frame: PathFrame, tool_offset_m: Vector) -> None:
        """``tool_offset_m``: the tool tip in the flange frame (``ArmModel.tool_offset_m``)."""
        self._mount = mount.rotation
        self._path: Matrix = (
            (float(frame.x[0]), float(frame.x[1]), float(frame.x[2])),
            (float(frame.y[0]), float(frame.y[1]), float(frame.y[2])),
            (float(frame.z[0]), float(frame.z[1]), float(frame.z[2])),
        )
        self._weight_n = mount.tool_weight_n
        self._com_m = mount.tool_centre_of_mass_m
        o, t = mount.offset_m, tool_offset_m
        self._lever_m: Vector = (o[0] - t[0], o[1] - t[1], o[2] - t[2])
        self._flange: Matrix | None = None
        self._to_path: Matrix | None = None

    @property
    def oriented(self) -> bool:
        """True once a flange rotation is known."""
        return self._flange is not None

    def _flange_rotation(self) -> Matrix:
        if self._flange is None:
            raise NotOrientedError("the sensor frame has no flange rotation yet")
        return self._flange

    @property
    def to_path(self) -> Matrix:
        """R_PS: the sensor's axes (columns) in the path frame. Raises ``NotOrientedError``."""
        if self._to_path is None:
            self._to_path = matmul(matmul(self._path, self._flange_rotation()), self._mount)
        return self._to_path

    def orient(self, flange_rotation: Matrix) -> None:
        """The flange's rotation R_BF in the base frame (rows), from the forward kinematics now."""
        self._flange = flange_rotation
        self._to_path = None

    def weight_in_sensor_n(self) -> Vector:
        """The tool's weight in the sensor's axes at the current orientation (N)."""
        row = self.to_path[2]
        w = -self._weight_n
        return (w * row[0], w * row[1], w * row[2])

    def force_to_path(self, force_n: Vector) -> Vector:
        """A sensor-frame force (N) as path-frame (feed, lateral, vertical), the tool's weight removed.
        Raises ``NotOrientedError`` before the first ``orient``."""
        fx, fy, fz = apply(self._path, apply(self._flange_rotation(), apply(self._mount, force_n)))
        return (fx, fy, fz + self._weight_n)

    def wrench_to_path(self, force_n: Vector, torque_nm: Vector) -> tuple[Vector, Vector]:
        """A sensor-frame wrench as the path-frame force (N) and its torque about the tool tip (N·m),
        the tool's weight and its torque removed."""
        weight = self.weight_in_sensor_n()
        to_path = self.to_path
        force = apply(to_path, (force_n[0] - weight[0], force_n[1] - weight[1], force_n[2] - weight[2]))
        tw = cross(self._com_m, weight)
        torque = apply(to_path, (torque_nm[0] - tw[0], torque_nm[1] - tw[1], torque_nm[2] - tw[2]))
        lever = apply(self._path, apply(self._flange_rotation(), self._lever_m))
        moment = cross(lever, force)
        return force, (torque[0] + moment[0], torque[1] + moment[1], torque[2] + moment[2])
