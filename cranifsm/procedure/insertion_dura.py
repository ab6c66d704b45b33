"""Insertion's end on the dura: the descent stops where the sheath's foot meets the real lower surface.

**What goes wrong.** Insertion descends to ``insertion_below_surface_mm`` (0.3 mm in the shipped
profiles) below the *planned* lower surface at the burr hole. The real one is not where the plan puts
it: the burr hole's registration is off by up to ``REGISTRATION_HEIGHT_MM`` (0.3 mm) and the arm reaches
the burr hole with a height error of its calibration (``CALIBRATION_HEIGHT_MM``, 0.6 mm: sized for an
arm registered at home; the simulated world is registered at the hole, where what is left is
micrometres, so the allowance also covers a registration worse than a lab's): ``SURFACE_UNCERTAINTY_MM``
= 0.9 mm either way (``cranifsm.procedure.engagement_probe``, which handles a surface *lower* than the
plan). A real surface higher than the plan leaves the planned depth that much deeper under it: the foot
pushes the dura down by up to 0.3 + 0.9 = 1.2 mm, 2.4 N on the stated dura (2 N/mm) and 4.8 N on the
stiffest (``safety.limits.MAX_DURA_STIFFNESS_N_PER_MM``, 4 N/mm), past ``insertion.contact_limit_n``
(1.5 N). On the envelope this was every ``insertion_contact`` but one: seeds 1025 and 1083 (registration
+0.23 mm up, the calibration adding 0.34 and 0.32 mm: the real surface 0.57 and 0.55 mm above the plan),
the foot 0.74 mm under the real surface at the trip, the true dura load −1.48 N.

**Why stop on the contact, not deeper or with a wider limit.** Widening the contact limit to the
uncertainty's 4.8 N would let insertion press the dura at 80 % of the vertical limit (6 N) for
nothing, and would blunt the check against everything else the descent can meet. What the insertion
is for is the foot *under the lower surface*, and the dura says where that is: the dura lies against
the bone, so the first reading of the dura while descending in the burr hole is the foot passing the
real lower surface. The planned depth stays as the deepest the descent goes (a real surface lower than
planned is then engagement's probe's).

**The rule.** While descending, a vertical reading at or below −``INSERTION_DURA_N`` (0.6 N) at a
height at or below ``DURA_ZONE_TOP_MM`` above the planned surface (the highest the real surface can
be) ends the descent: the foot is on the dura, under the real lower surface, and engagement's raise
starts from there (``dura_stop``). Everything else keeps its meaning: any force component beyond
``contact_limit_n`` is ``insertion_contact``, whatever the height (the dura's load included: the stop
below keeps an honest one far inside it); a dura-like reading above the zone is not the dura and ends
nothing (it faults once it passes the limit, as before).

**The numbers.** ``INSERTION_DURA_N`` is engagement's probe's ``PROBE_DURA_N``, for the same reason:
the noisiest envelope sensor (0.08 N std) reads −0.48 N (6 σ) from noise about once in 10⁹ samples,
and its drift since the tare (0.2 N/min, under 15 s of insertion) adds 0.05 N; a false stop only ends
the descent early, above the real surface, where engagement's raise meets nothing and probes (no
harm to the dura). On the stated dura 0.6 N is 0.3 mm under the surface, the profiles' own insertion
margin (``engagement_probe.FOOT_MARGIN_MM``); on the stiffest 0.15 mm. The stop takes
``STOP_DELAY_S`` to act: the envelope's latest sensor (3 samples at 200 Hz, 0.015 s), one loop period
(0.005 s) and the slowest arm's lag (τ 0.05 s: a first-order arm coasts v·τ after a stop), 0.07 s.
Through the zone the descent is capped at ``DURA_ZONE_SPEED_MM_S`` so that what it adds after the
threshold, on the stiffest dura, is at most ``DURA_OVERSHOOT_N`` (0.2 N): 0.2 / (4 · 0.07) = 0.71 mm/s.
The true load at the stop is then about 0.6 + 0.2 = 0.8 N on the stiffest dura (0.7 N on the stated
one), against 0.6 N (stated) and 1.2 N (stiffest) at the planned depth under a surface where the plan
puts it; the reading's noise (6 σ = 0.48 N) leaves it inside the 1.5 N limit. The cap costs
(0.9 + 0.3) mm / 0.71 mm/s = 1.7 s against 0.6 s at the profiles' 2 mm/s.
"""

from __future__ import annotations

from cranifsm.procedure.engagement_probe import PROBE_DURA_N, SURFACE_UNCERTAINTY_MM
from safety.limits import MAX_DURA_STIFFNESS_N_PER_MM

INSERTION_DURA_N = PROBE_DURA_N
"""A reading this far below zero, low enough in the burr hole: the foot presses the dura (see the module)."""
DURA_ZONE_TOP_MM = SURFACE_UNCERTAINTY_MM
"""The highest the real lower surface can be above the planned one: below this, the dura may be met."""
STOP_DELAY_S = 0.07
"""From the dura's threshold in the true force to the arm at rest: 3 sensor samples at 200 Hz, one loop
period, the slowest arm's time constant (see the module)."""
DURA_OVERSHOOT_N = 0.2
"""What the stop's delay may add to the dura's load on the stiffest dura (see the module)."""
DURA_ZONE_SPEED_MM_S = DURA_OVERSHOOT_N / (MAX_DURA_STIFFNESS_N_PER_MM * STOP_DELAY_S)
"""The descent's speed cap where the dura may be met (0.71 mm/s)."""


def dura_stop(height_mm: float, vertical_force_n: float) -> bool:
    """The descent ends here: the reading shows the dura at a height (path frame, the planned lower
    surface at 0) where the real lower surface can be."""
    return height_mm <= DURA_ZONE_TOP_MM and vertical_force_n <= -INSERTION_DURA_N


def descent_speed_cap_mm_s(height_mm: float, slowdown_s: float) -> float:
    """The fastest the descent may go at ``height_mm``: ``DURA_ZONE_SPEED_MM_S`` in the zone, rising
    above it as the height over the zone's top over ``slowdown_s`` (the profile's exponential approach),
    so that the descent reaches the zone at the zone's speed without a step."""
    return DURA_ZONE_SPEED_MM_S + max(0.0, height_mm - DURA_ZONE_TOP_MM) / slowdown_s
