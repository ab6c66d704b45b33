"""The force/torque sensor's mount on the arm's flange and the tool it carries (the hardware profile's
``[mount]``), as the core's sensor frame and the simulated sensor both need it.

Frames. The *flange frame* F is the arm's last DH frame (the one ``ArmModel.tool_offset_m`` is given
in; z along the tool). The *sensor frame* S is the one the sensor reports in (its datasheet's axes and
origin). The mount gives S in F: ``rotation`` is the matrix R_FS whose columns are the sensor's axes in
the flange frame (a vector v_S in S is R_FS · v_S in F), ``offset_m`` the sensor's origin in F. The
rotation is given as roll, pitch, yaw (degrees) about the flange's fixed x, y, z axes, applied in that
order: R_FS = Rz(yaw) · Ry(pitch) · Rx(roll) (scipy's ``Rotation.from_euler("xyz", ...)``).

The tool below the sensor (craniotome, holder, adapter plate) has mass ``tool_mass_kg`` and its centre
of mass at ``tool_centre_of_mass_m`` in the *sensor* frame. Its weight is a force the sensor measures
whatever touches the tool: m·g straight down, whose components in the sensor's axes turn with the arm.

Sign convention: the wrench the environment exerts on the tool (as ``drivers.types.WrenchSample``), so
gravity reads as (0, 0, −m·g) in a frame whose z is up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vector = tuple[float, float, float]
Matrix = tuple[Vector, Vector, Vector]
"""Rows of a 3×3 matrix."""

STANDARD_GRAVITY_M_S2 = 9.80665
IDENTITY: Matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

DEFAULT_TOOL_MASS_KG = 0.5
"""A craniotome with its holder below the sensor (what the simulated world carried before mounts)."""
DEFAULT_TOOL_CENTRE_OF_MASS_M: Vector = (0.004, -0.003, 0.060)
"""Off the sensor's axis by a few mm (its weight then shows as small torques), 60 mm down the tool."""


def rotation_from_rpy_deg(roll_deg: float, pitch_deg: float, yaw_deg: float) -> Matrix:
    """Rz(yaw) · Ry(pitch) · Rx(roll) as rows: roll, pitch and yaw about the fixed x, y and z axes."""
    cr, sr = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    cp, sp = math.cos(math.radians(pitch_deg)), math.sin(math.radians(pitch_deg))
    cy, sy = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def matmul(a: Matrix, b: Matrix) -> Matrix:
    """a · b on Python floats (for 3×3 several times cheaper than numpy)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return (
        (
            a00 * b00 + a01 * b10 + a02 * b20,
            a00 * b01 + a01 * b11 + a02 * b21,
            a00 * b02 + a01 * b12 + a02 * b22,
        ),
        (
            a10 * b00 + a11 * b10 + a12 * b20,
            a10 * b01 + a11 * b11 + a12 * b21,
            a10 * b02 + a11 * b12 + a12 * b22,
        ),
        (
            a20 * b00 + a21 * b10 + a22 * b20,
            a20 * b01 + a21 * b11 + a22 * b21,
            a20 * b02 + a21 * b12 + a22 * b22,
        ),
    )


def transpose(a: Matrix) -> Matrix:
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    return ((a00, a10, a20), (a01, a11, a21), (a02, a12, a22))


def apply(a: Matrix, v: Vector) -> Vector:
    """a · v."""
    x, y, z = v
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    return (a00 * x + a01 * y + a02 * z, a10 * x + a11 * y + a12 * z, a20 * x + a21 * y + a22 * z)


def cross(a: Vector, b: Vector) -> Vector:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True, slots=True)
class SensorMount:
    """The sensor's pose on the flange and the tool's mass properties (see the module)."""

    rotation: Matrix = IDENTITY
    """R_FS: the sensor's axes (columns) in the flange frame."""
    offset_m: Vector = (0.0, 0.0, 0.0)
    """The sensor's origin in the flange frame (m)."""
    tool_mass_kg: float = DEFAULT_TOOL_MASS_KG
    tool_centre_of_mass_m: Vector = DEFAULT_TOOL_CENTRE_OF_MASS_M
    """In the sensor frame (m)."""

    @property
    def tool_weight_n(self) -> float:
        return self.tool_mass_kg * STANDARD_GRAVITY_M_S2

    @classmethod
    def from_rpy_deg(
        cls,
        rpy_deg: Vector,
        offset_mm: Vector = (0.0, 0.0, 0.0),
        tool_mass_kg: float = DEFAULT_TOOL_MASS_KG,
        tool_centre_of_mass_mm: Vector = (
            DEFAULT_TOOL_CENTRE_OF_MASS_M[0] * 1000.0,
            DEFAULT_TOOL_CENTRE_OF_MASS_M[1] * 1000.0,
            DEFAULT_TOOL_CENTRE_OF_MASS_M[2] * 1000.0,
        ),
    ) -> SensorMount:
        """The mount as the hardware profile states it (degrees, mm, kg)."""
        return cls(
            rotation_from_rpy_deg(*rpy_deg),
            (offset_mm[0] / 1000.0, offset_mm[1] / 1000.0, offset_mm[2] / 1000.0),
            tool_mass_kg,
            (
                tool_centre_of_mass_mm[0] / 1000.0,
                tool_centre_of_mass_mm[1] / 1000.0,
                tool_centre_of_mass_mm[2] / 1000.0,
            ),
        )
