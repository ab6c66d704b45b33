"""Hard limits, as named constants. A profile may tighten any of them and never loosen one."""

from __future__ import annotations

# Forces in the path frame (see drivers.types): feed force negative against the feed, vertical force
# negative while the sheath presses on the dura mater.
FEED_FORCE_LIMIT_N = 30.0
"""|feed force| above this trips ``feed_force_limit`` (the paper's F_feed,th: bone and cutter damage)."""

VERTICAL_FORCE_LIMIT_N = -6.0
"""Vertical force below this trips ``vertical_force_limit`` (the paper's F_vertical,th; the dura is
estimated to be damaged below −6.24 N)."""

CUT_VERTICAL_FRACTION_MAX = 0.3
"""The largest vertical force the cut can put on the cutter per newton of feed force, |k| (signed k:
+ pushes the cutter up, as the sheath's contact on the lower surface does). Physics: a side-cutting
spiral burr pulls (or pushes) along its axis by its flutes' helix and by friction on the kerf's walls;
that axial component is 0.05–0.3 of the feed force for real craniotome burrs
(``drivers.scenario_ranges.CUTTING_VERTICAL_FRACTION``), the envelope of plausible worlds draws 0–0.2.

Two users, one bound. The controllers' estimate of k (``cranifsm.control.contact``) may lie only
within ±this, and falls back to +this when it cannot be trusted (the contact then is at least its
set-point for every k ≤ this). The safety layer cannot know k: a force sensor on the cutter reads the
sheath's contact plus k·|F_feed|, so the contact is at least ``sensed − this·|F_feed|``
(``contact_floor_n``), and the vertical force limit holds for that floor, for every burr within the
bound, whatever the controller believes.

The price, and the physical window. With the contact on its 2 N set-point and a burr of k, the floor
is 2 − (this − k)·|F_feed|: it reaches the −6 N limit at |F_feed| = 8 N/(this − k), 26.7 N for k = 0,
40 N for the default 0.1. Between 26.7 N and the 30 N feed limit a k = 0 burr trips the vertical
limit: rightly, since the layer cannot tell it from a k = 0.3 burr whose sheath presses the dura at
−6 N. A smaller bound (0.267 = 8/30 makes the floor stay above −6 N up to the feed limit at k = 0)
would leave real spiral burrs of 0.27–0.3 unprotected; 0.3 follows the burrs, not the simulator. A
burr beyond it (a helix steeper than a craniotome's) needs its own, larger bound; a hardware profile
may raise it (tighten), never lower it."""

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


SPINDLE_TURNING_RPM = 100.0
"""Below this measured speed the burr is at rest for the cut's vertical component: that component is
the turning helix's pull (and friction along the flutes as they turn); a burr that does not turn pushed
sideways into bone meets friction that opposes sideways motion only, with no axial part. 100 rpm is
1/800 of the craniotome's 80 000 rpm. Below it the vertical limit holds for the reading itself."""


def contact_floor_n(
    vertical_n: float,
    feed_n: float,
    cut_vertical_fraction_max: float,
    feed_limit_n: float = FEED_FORCE_LIMIT_N,
) -> float:
    """The lowest the sheath's contact can be (N) when the sensor reads ``vertical_n`` while the feed
    force is ``feed_n``: ``vertical_n − cut_vertical_fraction_max·min(|feed_n|, feed_limit_n)`` (a cut
    whose vertical component pushes the cutter up by the most the bound allows hides that much of the
    dura's load). |feed_n| counts up to the feed limit only: beyond it the feed limit trips in the same
    tick, and a saturated or non-finite feed reading must not turn into a vertical fault of its own."""
    return vertical_n - cut_vertical_fraction_max * min(abs(feed_n), feed_limit_n)
