"""The tool's reference pose and its resolved-rate tracking (eq. 17).

The phases speak path-frame velocities (mm/s); ``Motion`` integrates them into a reference pose, holds
the tool's orientation fixed (the cutter stays perpendicular to the skull), and turns reference and
velocity into joint velocities through ``ResolvedRateController``: q̇ = J†(ṗ_d + K_p · p_offset).
"""

from __future__ import annotations

import numpy as np

from cranifsm.motion.frame import PathFrame
from cranifsm.motion.kinematics import ResolvedRateController
from drivers.types import FloatArray


class Motion:
    def __init__(self, frame: PathFrame, resolved_rate: ResolvedRateController) -> None:
        self.frame = frame
        self.resolved_rate = resolved_rate
        self._reference = np.eye(4)
        self._twist = np.zeros(6)

    @property
    def reference_pose(self) -> FloatArray:
        return self._reference

    def reset(self, tool_pose: FloatArray) -> None:
        """Make the current pose the reference (hold here)."""
        self._reference = tool_pose.copy()

    def velocity(
        self,
        tool_pose: FloatArray,
        jacobian: FloatArray,
        feed_mm_s: float,
        lateral_mm_s: float,
        vertical_mm_s: float,
        period_s: float,
    ) -> FloatArray:
        """Joint velocities that move the tool at the path-frame velocity given, for one period; the
        reference advances by the same velocity so that the tracking term corrects any lag."""
        vx, vy, vz = self.frame.velocity_to_base_m_s(feed_mm_s, lateral_mm_s, vertical_mm_s)
        twist = self._twist
        twist[0], twist[1], twist[2] = vx, vy, vz
        reference = self._reference
        q_dot = self.resolved_rate.update_from_jacobian(
            jacobian, tool_pose, twist, reference
        ).joint_velocities_rad_s
        # Element by element on Python floats: the same float64 products and sums as numpy's
        # ``reference[:3, 3] += v · period`` on the array, without its temporaries.
        reference[0, 3] += vx * period_s
        reference[1, 3] += vy * period_s
        reference[2, 3] += vz * period_s
        return q_dot

    def track(
        self, tool_pose: FloatArray, jacobian: FloatArray, position_m: FloatArray, velocity_m_s: FloatArray
    ) -> FloatArray:
        """Joint velocities that follow a trajectory sample (base-frame position and velocity)."""
        self._reference[:3, 3] = position_m
        self._twist[:3] = velocity_m_s
        return self.resolved_rate.update_from_jacobian(
            jacobian, tool_pose, self._twist, self._reference
        ).joint_velocities_rad_s
