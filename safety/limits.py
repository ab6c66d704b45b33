"""Hard limits, as named constants. A profile may tighten any of them and never loosen one."""

from __future__ import annotations

# Forces in the path frame (see drivers.types): feed force negative against the feed, vertical force
# negative while the sheath presses on the dura mater.
FEED_FORCE_LIMIT_N = 30.0
"""|feed force| above this trips ``feed_force_limit`` (the paper's F_feed,th: bone and cutter damage)."""

VERTICAL_FORCE_LIMIT_N = -6.0
"""Vertical force below this trips ``vertical_force_limit`` (the paper's F_vertical,th; the dura is
estimated to be damaged below −6.24 N)."""

DURA_DAMAGE_FORCE_N = -6.24
"""The paper's estimate of the force the dura mater withstands; the report counts true forces below it."""

FEED_VELOCITY_LIMIT_MM_S = 0.5
"""The cutter's feed velocity along the path never exceeds this (the paper's V_ref is at most 0.2)."""

VERTICAL_VELOCITY_LIMIT_MM_S = 2.0
"""Speed of the cutter along its axis while it is inside the bone (insertion, engagement, milling)."""

VERTICAL_TRAVEL_LIMIT_MM = 3.0
"""From engagement on, while the cutter is in the bone (engagement, milling, retraction until it lifts
out), it stays within this distance above its height at the start of engagement."""

VERTICAL_DESCENT_LIMIT_MM = 1.5
"""From engagement on the cutter never goes more than this below its height at the start of engagement
(the insertion depth, already just under the lower surface): with the dura's 2 N/mm and a lower surface
uneven by up to 0.5 mm this keeps the dura force above about −4.6 N even when the force sensor lies."""

MAX_DURA_STIFFNESS_N_PER_MM = 4.0
"""The stiffest dura mater the kinematic bounds are made for: twice the simulated default (2 N/mm). The
geometric bounds (``safety.plausibility.dura_floor_mm``, the retraction's unload) allow the sheath
|VERTICAL_FORCE_LIMIT_N| / this = 1.5 mm of indentation; a stiffer dura needs a tighter bound."""

JOINT_VELOCITY_LIMIT_RAD_S = 1.0
"""No joint is commanded faster than this, whatever the arm itself allows."""
