"""Engagement's probe: when the raise finds no lower surface, look for it below the insertion depth.

**What goes wrong.** Insertion stops the sheath's foot ``insertion_below_surface_mm`` (0.3 mm in the
shipped profiles) below the *planned* lower surface at the burr hole. The real one is not where the
plan puts it: the burr hole's registration is off by up to ``REGISTRATION_HEIGHT_MM`` (0.3 mm, a lab's
set-up: DESIGN.md section 4's ``[registration] entry_offset_mm``, the envelope's range), and an arm
registered away from the burr hole reaches it with a height error of its calibration
(``CALIBRATION_HEIGHT_MM``). A real surface lower than the plan by more than the insertion depth leaves
the foot above it, beside the bone's edge instead of under it: the raise then lifts it out of the hole
and never meets bone. On the envelope's worlds this is every ``engagement_failed`` (seeds 1002 and
1008: entry offsets of −0.23 and −0.29 mm down, calibration errors adding to them).

**The probe.** After a raise of ``engagement.max_raise_mm`` without contact, engagement descends once
more at the raise speed, through the insertion depth, until the reading shows the dura
(``PROBE_DURA_N`` below zero: the foot is under the lower surface) or the cutter reaches
``PROBE_LOWEST_MM`` below the planned surface, then raises again. A second raise without contact is
``engagement_failed``: no bone there (a foot in a burr hole far off the plan, no skull at all). A raise
that began with the foot already on the dura is not this case but a foot short of the burr hole's edge:
``cranifsm.procedure.engagement_hook`` (envelope seed 1048).

**How deep.** The probe must reach below the lowest real surface the set-up allows: the plan's
surface less ``SURFACE_UNCERTAINTY_MM`` (registration 0.3 mm + calibration 0.6 mm), and then
``FOOT_MARGIN_MM`` (0.3 mm, the shipped profiles' own insertion margin) further, for the foot to be
under the bone: ``PROBE_LOWEST_MM`` = 1.2 mm below the planned surface.

**What it protects: the dura.** The probe presses the dura and must never press it beyond the vertical
limit. With an honest reading it stops at ``PROBE_DURA_N`` (0.6 N), plus what the stop's delay adds:
the raise speed (0.5 mm/s) over the sensor's latency and the arm's lag (≤ 3 ticks + 0.05 s, 0.065 s)
is 0.03 mm, 0.13 N on the stiffest dura (4 N/mm): under 1 N. Whatever the reading: the probe starts
only after a raise from the insertion depth met no contact, so (the sensor honest until then) the real
surface is below the insertion depth, and the probe's bottom is at most ``PROBE_LOWEST_MM`` −
``insertion_below_surface_mm`` (0.9 mm in the shipped profiles) below it: 3.6 N on the stiffest dura,
within ``DURA_ALLOWANCE_MM`` (1.5 mm, 6 N). A single lie that *hid* the contact during the raise reads
below the contact fraction of a loaded sheath, i.e. negative, and so stops the probe at once. The
monitor's descent limit (1.5 mm below engagement's start, the insertion depth) and its force limits
act throughout. A profile inserting as deep as ``PROBE_LOWEST_MM`` gets no probe.

**The numbers.** ``CALIBRATION_HEIGHT_MM`` 0.6: the calibration's height error at the burr hole of an
arm registered at its home pose, 0.1 m away, measured over ten envelope worlds with errors of
0.05-0.48 mm and 0.0003-0.19° at −0.09 to +0.49 mm (seed 1001: 0.45 mm, 0.19°); 0.6 mm is that largest
with a fifth to spare, not a tail bound. The simulated world is now registered at the burr hole
(``drivers.sim.calibration``: at most 0.005 mm there over envelope seeds 1000-1249), as a lab registers
it; the allowance stays, for a set-up registered elsewhere, since a deeper probe costs only dura
pressure within the bound below. ``PROBE_DURA_N`` 0.6 N: the reading's noise, up to
0.08 N std on the envelope's sensors, goes below −0.48 N (6 σ) about once in 10⁹ samples, and the drift
since the tare (up to 0.2 N/min, under half a minute before the probe) adds at most 0.1 N; a false stop
only ends the probe early. On the stated dura (2 N/mm) it stops 0.3 mm under the real surface.
"""

from __future__ import annotations

from safety.plausibility import DURA_ALLOWANCE_MM

REGISTRATION_HEIGHT_MM = 0.3
"""The burr hole's registration error along the cutter's axis a lab's set-up allows (see the module)."""
CALIBRATION_HEIGHT_MM = 0.6
"""The arm's calibrated height error at the burr hole when registered at home, 0.1 m away (see the
module)."""
SURFACE_UNCERTAINTY_MM = REGISTRATION_HEIGHT_MM + CALIBRATION_HEIGHT_MM
"""How far the real lower surface at the burr hole may be from the planned one, either way."""
FOOT_MARGIN_MM = 0.3
"""How far below the lower surface the foot must be to be under the bone (the profiles' insertion)."""
PROBE_LOWEST_MM = SURFACE_UNCERTAINTY_MM + FOOT_MARGIN_MM
"""The probe goes no lower than this below the planned lower surface (1.2 mm; see the module)."""
PROBE_DURA_N = 0.6
"""A reading this far below zero while probing: the foot presses the dura, it is under the bone."""


def probe_bottom_mm(insertion_below_surface_mm: float) -> float | None:
    """The probe's lowest height in the path frame (the planned surface at 0), or None when the
    insertion already goes as deep as the probe may (a deeper profile gets no probe)."""
    if insertion_below_surface_mm >= PROBE_LOWEST_MM:
        return None
    # Never more than DURA_ALLOWANCE_MM below the insertion depth: a real surface below the insertion
    # depth is then indented by no more than the stiffest dura allows at the limit (see the module).
    return -min(PROBE_LOWEST_MM, insertion_below_surface_mm + DURA_ALLOWANCE_MM)


def probe_done(height_mm: float, bottom_mm: float, vertical_force_n: float) -> bool:
    """The probe ends at its bottom or when the reading shows the dura."""
    return height_mm <= bottom_mm or vertical_force_n <= -PROBE_DURA_N
