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

Registered at the burr hole. Uncalibrated, those errors put the tool 1-2 mm from where the profile
says (the order of a real arm's absolute accuracy), which no real set-up lives with: the plan is
registered against the arm itself, at the burr hole (the paper's operator adjusts the cutter by hand
into the hole; a navigated set-up touches the hole with the tool), so the arm's own error at that point
is in the registration and cancels. The world's tool position is therefore shifted so that it agrees
with the profile's at the *registration pose*: the joints that put the profile's tool at the setup's
entry point with the home pose's orientation, reached from home along a straight line
(``registration_pose``, as the core's positioning moves). What is left of the errors is their change
between that pose and the working one: a path tilted and curved by hundredths of a millimetre (at most
0.005 mm at the insertion point 0.4 mm inside the hole and 0.075 mm at the end of a 6 mm path over the
envelope's seeds 1000-1249; the tool's tilt adds 0.14 mm at a 12 mm approach height on seed 1183),
against up to 1.06 mm along the feed at the burr hole when the world was registered at home, 0.1 m
away (seed 1183, whose first two joints' zeros are off by 0.82° and 0.68°, 4.1 and 3.4 σ). What is left
of the registration itself is the scenario's ``[registration] entry_offset_mm``.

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

from drivers.dh import ArmModel, forward_kinematics, tool_pose

M_PER_MM = 1e-3
REGISTRATION_STEPS = 25
"""``registration_pose`` follows the straight line from home to the entry point in this many steps (about
4 mm each over the 0.1 m of the default set-up: the resolved rate's linearisation error per step is
micrometres, and two Newton corrections per step remove it)."""
REGISTRATION_CORRECTIONS = 2
TOOL_TILT_AXES = 2
"""The tool's tilt about the flange's x and y axes (a tilt about its own axis moves no point on it)."""

Vector = tuple[float, float, float]
Matrix = tuple[Vector, Vector, Vector]


@dataclass(frozen=True, slots=True)
class Calibration:
    """The world's arm: ``model`` its true kinematics, ``tip_offset_m`` what is added to that model's tool
    position (base frame) so that it agrees with the profile's at the registration pose (the burr hole;
    home for a world registered there), ``sensor_rotation`` the path-frame matrix E with reported force
    = E · true force (None: the identity), ``tool_tilt`` the tool's (and the sensor's) rotation on the
    flange, rows."""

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


def _jacobian(model: ArmModel, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tool tip's geometric Jacobian (6, dof) and pose (4, 4) for ``model`` at ``q_rad``."""
    chain = forward_kinematics(model, q_rad)
    tip = chain.tool_pose[:3, 3]
    axes, origins = np.asarray(chain.axes), np.asarray(chain.origins_m)
    return np.vstack((np.cross(axes, tip - origins).T, axes.T)), chain.tool_pose


def registration_pose(model: ArmModel, point_m: Vector) -> np.ndarray:
    """The joints (rad) that put ``model``'s tool tip at ``point_m`` (base frame) with the home pose's
    orientation: a straight line from home in ``REGISTRATION_STEPS`` resolved-rate steps (the
    pseudo-inverse's least-norm motion, as the core's positioning), each corrected by Newton steps. An
    unreachable point ends where the arm comes nearest."""
    q = np.asarray(model.home_rad, dtype=float).copy()
    start = tool_pose(model, q)
    orientation, origin = start[:3, :3], start[:3, 3]
    target = np.asarray(point_m, dtype=float)
    error = np.zeros(6)
    for k in range(1, REGISTRATION_STEPS + 1):
        goal = origin + (target - origin) * (k / REGISTRATION_STEPS)
        for _ in range(REGISTRATION_CORRECTIONS):
            jacobian, pose = _jacobian(model, q)
            turn = orientation @ pose[:3, :3].T  # the rotation still to go, as a rotation vector
            error[:3] = goal - pose[:3, 3]
            error[3:] = 0.5 * np.array(
                (turn[2, 1] - turn[1, 2], turn[0, 2] - turn[2, 0], turn[1, 0] - turn[0, 1])
            )
            q = q + np.linalg.pinv(jacobian) @ error
    return q


def calibrate(
    model: ArmModel,
    error_mm: float,
    error_deg: float,
    rng: np.random.Generator,
    x_axis: Vector,
    y_axis: Vector,
    registered_at_m: Vector | None = None,
) -> Calibration:
    """The world's arm for the profile's ``model``, with errors of std ``error_mm`` and ``error_deg``
    drawn from ``rng``. ``x_axis``/``y_axis``: the path frame's feed and lateral unit vectors in the base
    frame (its z is the base frame's), for the sensor's rotation in that frame. ``registered_at_m``: the
    point (base frame, the setup's entry point) where the world's tool agrees with the profile's
    (``registration_pose``); None: at home."""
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
    registered = home if registered_at_m is None else registration_pose(model, registered_at_m)
    offset = tool_pose(model, registered)[:3, 3] - tool_pose(world, registered)[:3, 3]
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
