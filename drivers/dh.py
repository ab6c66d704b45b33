"""Arm kinematic description (standard Denavit–Hartenberg) and forward kinematics.

Shared by the arm drivers (a simulated arm needs to know where its tool is, as a real arm controller
does) and the core's resolved-rate control. Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drivers.types import FloatArray


@dataclass(frozen=True, slots=True)
class DHJoint:
    """One revolute joint, standard DH: T = Rz(theta + theta_offset) · Tz(d) · Tx(a) · Rx(alpha)."""

    a_m: float
    alpha_rad: float
    d_m: float
    theta_offset_rad: float
    lower_rad: float
    upper_rad: float
    max_velocity_rad_s: float


@dataclass(frozen=True, slots=True)
class ArmModel:
    """A serial arm of revolute joints with a tool; ``tool_offset_m`` is the cutter's sheath tip in the
    flange frame, ``home_rad`` the configuration the arm starts in."""

    joints: tuple[DHJoint, ...]
    tool_offset_m: tuple[float, float, float]
    home_rad: tuple[float, ...]

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def lower_rad(self) -> FloatArray:
        return np.array([j.lower_rad for j in self.joints])

    @property
    def upper_rad(self) -> FloatArray:
        return np.array([j.upper_rad for j in self.joints])

    @property
    def max_velocity_rad_s(self) -> FloatArray:
        return np.array([j.max_velocity_rad_s for j in self.joints])


_Constants = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
_FloatLinks = tuple[tuple[tuple[float, float, float, float, float], ...], tuple[float, float, float]]
"""The same constants on Python floats: per joint (cos α, sin α, a, d, θ offset), and the tool offset."""
_CONSTANTS: dict[int, tuple[ArmModel, _Constants, _FloatLinks]] = {}
_CONSTANTS_MAX = 64


def _cached(model: ArmModel) -> tuple[ArmModel, _Constants, _FloatLinks]:
    """The model's constants, computed once per model.

    Cached by identity (hashing the frozen model would hash every joint on every call); the model is
    kept in the entry so that a reused id can never return another model's constants.
    """
    cached = _CONSTANTS.get(id(model))
    if cached is not None and cached[0] is model:
        return cached
    constants = _compute_constants(model)
    links = tuple(zip(*(c.tolist() for c in constants[:5]), strict=True))
    tx, ty, tz = constants[5].tolist()
    entry = (model, constants, (links, (tx, ty, tz)))
    if len(_CONSTANTS) >= _CONSTANTS_MAX:
        _CONSTANTS.clear()
    _CONSTANTS[id(model)] = entry
    return entry


def _link_constants(model: ArmModel) -> _Constants:
    """Per-joint constants of the DH table as arrays: cos α, sin α, a, d, θ offset, and the tool offset."""
    return _cached(model)[1]


def _compute_constants(model: ArmModel) -> _Constants:
    joints = model.joints
    alpha = np.array([j.alpha_rad for j in joints])
    return (
        np.cos(alpha),
        np.sin(alpha),
        np.array([j.a_m for j in joints]),
        np.array([j.d_m for j in joints]),
        np.array([j.theta_offset_rad for j in joints]),
        np.asarray(model.tool_offset_m, dtype=float),
    )


def joint_frames(model: ArmModel, q_rad: FloatArray) -> FloatArray:
    """Homogeneous transforms of every frame, shape (dof + 2, 4, 4): base, each link, then the tool tip.

    Frame i+1 is the frame after joint i; the last is the flange moved by ``tool_offset_m``. All link
    transforms are built at once (vectorised) and then chained, which is what makes this cheap enough
    to run twice per control tick (the world's truth and the controller's estimate).
    """
    cos_alpha, sin_alpha, a_m, d_m, offset_rad, tool_offset = _link_constants(model)
    n = model.dof
    theta = np.asarray(q_rad, dtype=float) + offset_rad
    ct, st = np.cos(theta), np.sin(theta)
    links = np.zeros((n, 4, 4))
    links[:, 0, 0] = ct
    links[:, 0, 1] = -st * cos_alpha
    links[:, 0, 2] = st * sin_alpha
    links[:, 0, 3] = a_m * ct
    links[:, 1, 0] = st
    links[:, 1, 1] = ct * cos_alpha
    links[:, 1, 2] = -ct * sin_alpha
    links[:, 1, 3] = a_m * st
    links[:, 2, 1] = sin_alpha
    links[:, 2, 2] = cos_alpha
    links[:, 2, 3] = d_m
    links[:, 3, 3] = 1.0
    frames = np.empty((n + 2, 4, 4))
    frames[0] = _IDENTITY
    for i in range(n):
        np.matmul(frames[i], links[i], out=frames[i + 1])
    frames[n + 1] = frames[n]
    frames[n + 1, :3, 3] += frames[n, :3, :3] @ tool_offset
    return frames


_IDENTITY = np.eye(4)


@dataclass(frozen=True, slots=True)
class Chain:
    """What the Jacobian needs from one forward-kinematics pass: the z axis and origin of the frame each
    joint turns in (one (x, y, z) tuple per joint, base frame; Python floats, since the Jacobian is
    assembled from them faster than numpy could) and the tool tip's pose (4, 4)."""

    axes: list[tuple[float, float, float]]
    origins_m: list[tuple[float, float, float]]
    tool_pose: FloatArray


Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
"""A 3×3 rotation as three row tuples of Python floats."""
JointFrame = tuple[float, float, float, float, float, float]
"""One joint's axis z_i and origin o_i in the base frame: (zx, zy, zz, ox, oy, oz)."""
FloatLinks = tuple[tuple[float, float, float, float, float], ...]
"""Per joint (cos α, sin α, a, d, θ offset) on Python floats."""
ROWS_IDENTITY: Rows = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def chain_links(
    links: FloatLinks, q_rad: Sequence[float], start: Rows = ROWS_IDENTITY
) -> tuple[list[JointFrame], Rows, tuple[float, float, float]]:
    """Chain the DH links at the joints ``q_rad`` on Python floats, the one place this is written.

    Returns each joint's axis and origin (the frame the joint turns in, before its own rotation), and the
    flange's rotation and position. ``start`` is a rotation applied on the base's side (start · R_BF; the
    positions are then in the rotated axes too). For a 7-joint arm plain floats are about three times
    faster than small-array numpy; ``joint_frames`` stays as the plain reference the tests check against.
    Every caller (the core's Jacobian, ``forward_kinematics``, the simulated sensor's true rotation)
    runs these same operations in this order, so they agree to the last bit.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = start
    px = py = pz = 0.0
    if len(q_rad) != len(links):
        raise ValueError(f"{len(q_rad)} joint positions for {len(links)} links")
    frames: list[JointFrame] = []
    append = frames.append
    cos, sin = math.cos, math.sin
    for (ca, sa, a, d, off), q in zip(links, q_rad):  # noqa: B905 (lengths checked above)
        append((r02, r12, r22, px, py, pz))
        theta = q + off
        ct = cos(theta)
        st = sin(theta)
        # Link rotation Rz(θ)·Rx(α), columns (ct, st, 0), (-st·ca, ct·ca, sa), (st·sa, -ct·sa, ca);
        # translation (a·ct, a·st, d). Written as single assignments (a row's old values kept in two
        # temporaries): the same operations in the same order as a tuple assignment, without building
        # and unpacking a 9-tuple per joint.
        b01 = -st * ca
        b11 = ct * ca
        b02 = st * sa
        b12 = -ct * sa
        lx = a * ct
        ly = a * st
        px = px + r00 * lx + r01 * ly + r02 * d
        py = py + r10 * lx + r11 * ly + r12 * d
        pz = pz + r20 * lx + r21 * ly + r22 * d
        n0 = r00 * ct + r01 * st
        n1 = r00 * b01 + r01 * b11 + r02 * sa
        r02 = r00 * b02 + r01 * b12 + r02 * ca
        r00, r01 = n0, n1
        n0 = r10 * ct + r11 * st
        n1 = r10 * b01 + r11 * b11 + r12 * sa
        r12 = r10 * b02 + r11 * b12 + r12 * ca
        r10, r11 = n0, n1
        n0 = r20 * ct + r21 * st
        n1 = r20 * b01 + r21 * b11 + r22 * sa
        r22 = r20 * b02 + r21 * b12 + r22 * ca
        r20, r21 = n0, n1
    return frames, ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (px, py, pz)


def forward_kinematics(model: ArmModel, q_rad: FloatArray) -> Chain:
    """The same transforms as :func:`joint_frames`, chained on Python floats (:func:`chain_links`)."""
    links, (tx, ty, tz) = _cached(model)[2]
    q_list = q_rad.tolist() if isinstance(q_rad, np.ndarray) else [float(q) for q in q_rad]
    frames, ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (px, py, pz) = chain_links(links, q_list)
    pose = np.array(
        (
            (r00, r01, r02, px + r00 * tx + r01 * ty + r02 * tz),
            (r10, r11, r12, py + r10 * tx + r11 * ty + r12 * tz),
            (r20, r21, r22, pz + r20 * tx + r21 * ty + r22 * tz),
            (0.0, 0.0, 0.0, 1.0),
        )
    )
    return Chain([f[:3] for f in frames], [f[3:] for f in frames], pose)


def tool_pose(model: ArmModel, q_rad: FloatArray) -> FloatArray:
    """The tool tip's homogeneous transform in the base frame, shape (4, 4)."""
    return forward_kinematics(model, q_rad).tool_pose
