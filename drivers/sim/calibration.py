"""The world's arm is not the hardware profile's: seeded calibration errors (DESIGN.md section 4).

A real arm's kinematics differ from its nominal DH table: its links are a fraction of a millimetre
longer or shorter, its joint encoders' zeros are off by hundredths of a degree, and a craniotome
mounted on its flange sits a little off and a little tilted from the drawing. The world's arm is the
profile's DH with Gaussian errors drawn from the run's seed:

- std ``calibration_error_mm`` on every joint's a and d and on each coordinate of the tool offset;
- std ``calibration_error_deg`` on every joint's zero offset (θ) and on the tool's tilt about the
  flange's x and y axes.

The same number of normals is drawn whatever the two stds, so a world with larger errors is the same
world scaled, and errors of 0 give the profile's kinematics exactly.

Registered at home. Uncalibrated, those errors put the tool 1-2 mm from where the profile says (the
order of a real arm's absolute accuracy), which no real set-up lives with: the plan is registered
against the arm itself (the paper adjusts the cutter in the burr hole by hand). The world's tool
position is therefore shifted so that it agrees with the profile's at the home pose, and the errors show
in every motion from there (about 0.1-0.2 mm at the burr hole, 0.1 m from home, for the default errors,
and a slightly tilted, slightly curved path). What is left of the registration itself is the scenario's
``[registration] entry_offset_mm``.

The force sensor is on the tool, so it is tilted with it (``tool_tilt``). With the hardware profile's
mount the world turns every force into the sensor's true axes at the arm's joints
(``drivers.sim.sensor_pose``) and the core turns them back with the profile's kinematics, so the error
shows where it belongs. Without a mount (the world's own unit tests) the sensor's axes are the path
frame's turned by ``sensor_rotation``: the rotation between the frame the profile predicts for the
sensor and the frame it really has, taken at home (over the few centimetres of a procedure it changes by
less than a thousandth of a degree), so a little of the feed force reads as vertical force and the
other way round.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from drivers.dh import ArmModel, tool_pose

M_PER_MM = 1e-3
TOOL_TILT_AXES = 2
"""The tool's tilt about the flange's x and y axes (a tilt about its own axis moves no point on it)."""

Vector = tuple[float, float, float]
Matrix = tuple[Vector, Vector, Vector]


@dataclass(frozen=True, slots=True)
class Calibration:
    """The world's arm: ``model`` its true kinematics, ``tip_offset_m`` what is added to that model's tool
    position (base frame) so that it agrees with the profile's at home, and ``sensor_rotation`` the
    path-frame matrix E with reported force = E · true force (None: the identity), ``tool_tilt`` the
    tool's (and the sensor's) rotation on the flange, rows."""

    model: ArmModel
    tip_offset_m: Vector
    sensor_rotation: Matrix | None
    tool_tilt: Matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    @property
    def exact(self) -> bool:
        """True if the world's arm is the profile's (no calibration error)."""
        return self.sensor_rotation is None and self.tip_offset_m == (0.0, 0.0, 0.0)


def _rotation_x(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c)))


def _rotation_y(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array(((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c)))


def calibrate(
    model: ArmModel,
    error_mm: float,
    error_deg: float,
    rng: np.random.Generator,
    x_axis: Vector,
    y_axis: Vector,
) -> Calibration:
    """The world's arm for the profile's ``model``, with errors of std ``error_mm`` and ``error_deg``
    drawn from ``rng``. ``x_axis``/``y_axis``: the path frame's feed and lateral unit vectors in the base
    frame (its z is the base frame's), for the sensor's rotation in that frame."""
    dof = model.dof
    length_normals = rng.standard_normal((dof, 2))
    angle_normals = rng.standard_normal(dof)
    tool_normals = rng.standard_normal(3)
    tilt_normals = rng.standard_normal(TOOL_TILT_AXES)
    if error_mm == 0.0 and error_deg == 0.0:
        return Calibration(model, (0.0, 0.0, 0.0), None)
    sigma_m = error_mm * M_PER_MM
    sigma_rad = math.radians(error_deg)
    joints = tuple(
        dataclasses.replace(
            j,
            a_m=j.a_m + sigma_m * float(length_normals[i, 0]),
            d_m=j.d_m + sigma_m * float(length_normals[i, 1]),
            theta_offset_rad=j.theta_offset_rad + sigma_rad * float(angle_normals[i]),
        )
        for i, j in enumerate(model.joints)
    )
    tilt = _rotation_x(sigma_rad * float(tilt_normals[0])) @ _rotation_y(sigma_rad * float(tilt_normals[1]))
    tool = tilt @ np.asarray(model.tool_offset_m, dtype=float) + sigma_m * tool_normals
    world = ArmModel(joints, (float(tool[0]), float(tool[1]), float(tool[2])), model.home_rad)

    home = np.asarray(model.home_rad, dtype=float)
    nominal, actual = tool_pose(model, home), tool_pose(world, home)
    offset = nominal[:3, 3] - actual[:3, 3]
    # The sensor's frame: the flange's turned by the tilt. Reported (as the core reads it, through the
    # profile's frame) = R_nominal · R_actualᵀ · true, in the base frame; then in the path frame.
    to_base = nominal[:3, :3] @ (actual[:3, :3] @ tilt).T
    axes = np.array((x_axis, y_axis, (0.0, 0.0, 1.0)))  # rows: the path frame's axes in the base frame
    rotation = axes @ to_base @ axes.T
    return Calibration(
        world,
        _vector(offset),
        (_vector(rotation[0]), _vector(rotation[1]), _vector(rotation[2])),
        (_vector(tilt[0]), _vector(tilt[1]), _vector(tilt[2])),
    )


def _vector(v: np.ndarray) -> Vector:
    return float(v[0]), float(v[1]), float(v[2])
