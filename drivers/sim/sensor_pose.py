"""Where the simulated sensor's axes really point: the world's own (miscalibrated) flange rotation at the
arm's true joints, the tool's tilt on the flange, and the hardware profile's mount.

The simulated sensor reports in its own frame, as a real one does, so the world turns the path-frame
forces it computes into the sensor's axes with the *true* rotation

    R_SP = (R_PB · R_BF_true(q) · T · R_FS)ᵀ

(R_PB the path axes in the base frame, R_BF_true the world arm's flange rotation, T the tool's tilt on
the flange from ``drivers.sim.calibration``, R_FS the mount's rotation, ``drivers.mount``), while the
core turns them back with the profile's nominal kinematics: the difference is the calibration error a
real arm has (a few hundredths of a degree per joint).

Cost. The rotation is recomputed only when the joints have moved by more than ``REUSE_BELOW_RAD`` in all
(Σ|Δq|) since it was last computed; while milling at 0.1 mm/s that is about every fortieth step. The
rotation between R(q) and R(q') is at most Σ|q_i − q'_i| (each joint turns the flange by its own angle
change at most), and a force f turned by θ moves by at most θ·|f|: with the tool's weight (4.9 N) and
contact forces up to the feed-force limit (30 N) the reused rotation errs by at most 1e-4 × 35 N =
3.5 mN, an eighteenth of the simulated sensor's resolution (1/16 N) and a sixth of its noise (0.02 N).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import sub

from drivers.dh import ArmModel, chain_links
from drivers.mount import IDENTITY, Matrix, SensorMount, Vector, apply, matmul, transpose

REUSE_BELOW_RAD = 1e-4
"""Joint motion (Σ|Δq|, rad) below which the last rotation is reused (see the module for its error)."""


class FlangeRotation:
    """The flange's rotation in the base frame from the joint angles (standard DH through
    ``drivers.dh.chain_links``, the translation unused)."""

    __slots__ = ("_links",)

    def __init__(self, model: ArmModel) -> None:
        # Rotation only: a and d do not change it, so they are left at zero.
        self._links = tuple(
            (math.cos(j.alpha_rad), math.sin(j.alpha_rad), 0.0, 0.0, j.theta_offset_rad) for j in model.joints
        )

    def rows(self, q_rad: Sequence[float], before: Matrix = IDENTITY) -> Matrix:
        """``before`` · R_BF as rows (``before`` another rotation applied on the base's side)."""
        return chain_links(self._links, q_rad, before)[1]


class SensorPose:
    """The true sensor frame of the world's arm (see the module)."""

    __slots__ = ("_flange", "_last_q", "_mount", "_path", "_rotation", "tip_m")

    def __init__(
        self,
        model: ArmModel,
        tool_tilt: Matrix,
        mount: SensorMount,
        x_axis: Vector,
        y_axis: Vector,
    ) -> None:
        """``model``: the world's own arm (its tool offset the true one, tilt included); ``x_axis`` and
        ``y_axis``: the path frame's feed and lateral unit vectors in the base frame (z is the base's)."""
        self._flange = FlangeRotation(model)
        self._mount = matmul(tool_tilt, mount.rotation)
        self._path: Matrix = (x_axis, y_axis, (0.0, 0.0, 1.0))
        o, t = mount.offset_m, model.tool_offset_m
        # The tool tip from the sensor's origin, in the sensor's axes: contact forces at the tip show
        # as torques r × f about that origin.
        self.tip_m: Vector = apply(transpose(self._mount), (t[0] - o[0], t[1] - o[1], t[2] - o[2]))
        self._last_q: list[float] | None = None
        self._rotation: Matrix = IDENTITY

    def sensor_from_path(self, q_rad: Sequence[float]) -> Matrix:
        """R_SP at the joints ``q_rad``: a path-frame vector in the sensor's axes is R_SP · v (the last
        one while the joints moved by at most ``REUSE_BELOW_RAD`` since it was computed)."""
        last = self._last_q
        # Σ|Δq| added up joint by joint, in joint order (sum() of floats adds left to right); the
        # joint count is the model's, checked by ``chain_links`` when the rotation is computed.
        if last is not None and sum(map(abs, map(sub, q_rad, last))) <= REUSE_BELOW_RAD:
            return self._rotation
        self._last_q = list(q_rad)
        self._rotation = transpose(matmul(self._flange.rows(q_rad, self._path), self._mount))
        return self._rotation
