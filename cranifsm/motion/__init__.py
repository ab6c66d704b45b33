"""Motion: where the tool is and how the arm gets it there, in the path frame.

- ``kinematics``: the geometric Jacobian, the damped least-squares inverse and the resolved-rate
  controller of eq. (17);
- ``frame``: the path frame (entry point, feed direction) and its conversions to and from the base frame;
- ``reference``: ``Motion``, the tool's reference pose that the phases move with path-frame velocities;
- ``trajectory``: ``LinearMove``, a straight move with a trapezoidal speed profile (positioning).

Motion depends on nothing in ``cranifsm`` above it but the tick's ``PathPosition``.
"""

from cranifsm.motion.reference import Motion

__all__ = ["Motion"]
