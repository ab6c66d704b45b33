"""Insertion's point in the burr hole, and the slide under the edge at depth.

**What goes wrong.** The cutter was inserted at the planned edge (s = 0). The real edge along the feed
is off by the burr hole's registration (up to 0.3 mm per axis) plus the arm's calibrated error at the
burr hole (up to 0.6 mm for an arm registered at home; the simulated world is registered at the hole,
where it is micrometres): ``EDGE_UNCERTAINTY_MM`` = 0.9 mm either way (``engagement_hook``). The burr
passes down through the hole only while its axis stands at most ``EDGE_CLEARANCE_MM`` past the real
edge (the rim of a burr hole is not a sharp step: the sheath's foot reaches that far under the edge and
the burr that far over it, the simulated world's edge zone, ``BURR_HOLE_EDGE_TOLERANCE_MM``); further,
it lands on the skull's top beside the hole. Envelope seed 1058: registration −0.20 mm and calibration
+0.40 mm put the cutter +0.60 mm (dog) and +0.51 mm (goat) past the real edge, and the descent's tilt
(the calibration's, 0.006 mm per mm of descent) another 0.05 mm by the top: it met the bone's top with
10 N true (``insertion_contact``) in all four conditions.

**Where to insert.** A cutter inserted at s_i stands at s_i + e from the real edge, |e| ≤ U. It clears
the rim whatever the error if s_i + U ≤ C: ``INSERTION_POINT_MM`` = C − U = 0.5 − 0.9 = −0.4 mm, the
cutter's axis 0.4 mm inside the hole from the planned edge. It then clears the rim at the worst stated
error with nothing to spare, and by 0.4 mm more than before at any smaller one; the descent's tilt
(0.05-0.08 mm over a 7-12 mm descent at the measured 0.37°) is inside the calibration's 0.6 mm, which is
the largest height error measured at the burr hole (0.49 mm) with a fifth to spare.

**The slide.** Inserted there, the foot is under the lower surface 0.4 mm short of where the plan puts
the start; engagement's raise and milling's approach would start 0.4 mm back, and milling's approach
crosses air at v_a (0.016 mm/s at 0.1 mm/s: 25 s for 0.4 mm). So at depth the cutter slides forward
along the feed, at the height where the descent ended (the foot on the dura or just above it: the load
there is the insertion's, the sheath's friction on it 0.1-0.4 of that is the only new force), back to
the planned start (s = 0), as a craniotome's footplate is slid under the bone's edge: engagement and
milling start where they did. If the real edge is behind the plan by more than C, the burr meets the
hole's wall on the way: the slide stops when the feed reading shows it (``WALL_N``) and backs off by
``BACK_OFF_MM``; the cutter then stands at the wall, its foot under the edge.

**The numbers** are ``edge_stop``'s, shared with engagement's hook (the spindle is off here, so the
wall is the stall spring's 200 N/mm): ``WALL_N`` 0.9 N (the noisiest envelope sensor's 6 σ, its drift
since the tare and the foot's drag on the dura; a false stop only ends the slide early, short of the
start, and milling's approach then crosses the rest), ``SLIDE_SPEED_MM_S`` = ``EDGE_SPEED_MM_S``
0.25 mm/s, under (5 − 0.9)/(200 · 0.07) = 0.29 mm/s so that the stop's overshoot stays within
``SLIDE_FEED_LIMIT_N`` = ``EDGE_FEED_LIMIT_N`` 5 N (beyond it, the shaft against bone, the premise wrong:
``insertion_contact``): 1.6 s for 0.4 mm; ``BACK_OFF_MM`` 0.03 mm, over what the stop pressed into the
stiffest wall (v·0.07 + ``WALL_N``/k = 0.022 mm).
"""

from __future__ import annotations

from cranifsm.procedure.edge_stop import EDGE_FEED_LIMIT_N, EDGE_SPEED_MM_S
from cranifsm.procedure.engagement_hook import EDGE_UNCERTAINTY_MM, FOOT_REACH_MM

SLIDE_SPEED_MM_S = EDGE_SPEED_MM_S
"""The slide's speed along the feed: ``edge_stop.EDGE_SPEED_MM_S`` (the stall spring's bound)."""
SLIDE_FEED_LIMIT_N = EDGE_FEED_LIMIT_N
"""The most the slide may push on the wall; beyond it, ``insertion_contact`` (``edge_stop``)."""

EDGE_CLEARANCE_MM = FOOT_REACH_MM
"""How far past the real edge the cutter's axis may stand and still pass down through the burr hole
(see the module)."""
INSERTION_POINT_MM = EDGE_CLEARANCE_MM - EDGE_UNCERTAINTY_MM
"""The insertion's path position: inside the hole, clear of the rim by the worst stated error (−0.4 mm)."""
SLIDE_TO_MM = 0.0
"""The slide at depth ends at the planned start of the path, where the cutter was inserted before."""

SLIDE_ARRIVAL_MM = 0.01
"""The slide has arrived within this of its end (the arm's lag at the slowed speed is a micrometre)."""


def slide_velocity_mm_s(s_mm: float, slowdown_s: float) -> float:
    """The slide's feed velocity at path position ``s_mm`` (plan): ``SLIDE_SPEED_MM_S``, slowing over the
    last stretch as the descent does (the remaining distance over ``slowdown_s``), 0 at the start."""
    remaining_mm = SLIDE_TO_MM - s_mm
    if remaining_mm <= 0.0:
        return 0.0
    return min(SLIDE_SPEED_MM_S, remaining_mm / slowdown_s)


def slide_arrived(s_mm: float) -> bool:
    """The slide is at its end, the planned start of the path."""
    return s_mm >= SLIDE_TO_MM - SLIDE_ARRIVAL_MM
