"""Engagement's hook: when the foot is under the real lower surface but the raise meets no bone, it is
short of the burr hole's edge; move it forward under the edge and raise again.

**What goes wrong.** The sheath's J-shaped foot hooks under the bone only within ``FOOT_REACH_MM`` of
the burr hole's edge (the simulated world's edge zone, ``BURR_HOLE_EDGE_TOLERANCE_MM``, 0.5 mm: the
foot reaches that far under the edge). The cutter is placed at the planned edge (insertion's slide ends
there, or short of it at the hole's wall: ``insertion_point``), but the real edge
along the feed is off by the burr hole's registration (up to 0.3 mm per axis) plus the arm's calibrated
error at the burr hole (up to 0.6 mm, as along its axis: ``engagement_probe.CALIBRATION_HEIGHT_MM``):
``EDGE_UNCERTAINTY_MM`` = 0.9 mm, more than the foot's reach. Short of the edge by more than the reach,
the foot is in the open burr hole: the raise lifts it out and never meets bone, and before this module
the run ended in ``engagement_failed``. Envelope seed 1048: registration +0.30 mm along the feed (the
real edge further on) and the calibration −0.42 mm put the cutter 0.72-0.78 mm short of it; the foot
pressed the dura (−0.5 N read at the raise's start) and the probe (``engagement_probe``) found the dura
again at the same depth, but no raise met bone.

**How it is told apart from a lower surface.** A raise that meets nothing has two causes: the foot
above the real lower surface (the surface lower than planned: the probe's case) or the foot under it
but off the bone (this one). The reading says which: at rest during spin-up the foot either presses
the dura or touches nothing. The mean vertical reading over the spin-up (``SpinUpMean``; at least
``ON_DURA_SAMPLES_MIN`` samples, after the insertion's coast) at or below −``ON_DURA_N`` means the
foot was on the dura, under the real lower surface; so is a probe that stopped on the dura's reading.
``ON_DURA_N`` = 0.2 N: the mean of ≥ 20 samples of the noisiest envelope sensor (0.08 N) has a std
under 0.02 N, the drift since the tare adds at most 0.05 N (0.2 N/min, under 15 s), so an untouched
foot never reads it (10 σ plus the drift); on the stated dura (2 N/mm) it is 0.1 mm of depth.

**The hook.** After a raise without contact that began on the dura, engagement descends back to where
that raise began (the foot on the dura there), moves forward along the feed by ``HOOK_MM``, and raises
again; once per engagement. Before the hook the cutter is short of the edge by more than the reach and
by at most the uncertainty: s ∈ [−0.9, −0.5) mm from the real edge. After it, it must be within the
reach, s ∈ [−0.5, 0.5]: ``HOOK_MM`` ∈ [0.9 − 0.5, 2 · 0.5] = [0.4, 1.0]; 0.7 mm, its middle, leaves
0.3 mm either way. A hook that ends past the edge (s > 0) takes the turning burr into the bone's edge,
where it cuts: envelope seeds 1107, 1187 and 1189 started 0.60-0.61 mm short of it and their 0.7 mm
ended 0.09 mm past it. So the hook watches for the edge (``edge_stop``): the first ``HOOK_CLEAR_MM``
(0.45 mm, where the edge cannot be: the foot was more than 0.5 mm short of it) at
``edge_stop.EDGE_SPEED_MM_S``, the rest at the profile's slowest reference velocity (where the bone's cut
force is milling's own set-point), and a feed reading of ``edge_stop.WALL_N`` there is the edge: stop,
back off ``edge_stop.BACK_OFF_MM``, raise; the foot is then under the edge. A feed reading beyond
``insertion.contact_limit_n`` on the way back down, or beyond ``edge_stop.hook_feed_limit_n`` along the
feed (more than a stop at the edge explains), is ``engagement_failed`` at once; a raise without contact
after the hook is too. Engagement's ``timeout_s`` counts one raise: a probe and a hook each extend its
deadline by their own moves and one more raise (both are bounded by their geometry).

**What it protects.** The dura: the hook moves at the height where the foot already pressed it at
rest (the load there, up to a few tenths of a newton, is unchanged; the sheath's friction on it,
0.1-0.4 of that, is the only new force) and the monitor's force and travel limits act throughout.
"""

from __future__ import annotations

from cranifsm.procedure.engagement_probe import CALIBRATION_HEIGHT_MM, REGISTRATION_HEIGHT_MM

FOOT_REACH_MM = 0.5
"""How far from the burr hole's edge the sheath's foot still hooks under the bone (see the module)."""
EDGE_UNCERTAINTY_MM = REGISTRATION_HEIGHT_MM + CALIBRATION_HEIGHT_MM
"""How far the real burr hole's edge may be from the planned one along the feed (0.9 mm)."""
HOOK_MM = 0.5 * ((EDGE_UNCERTAINTY_MM - FOOT_REACH_MM) + 2.0 * FOOT_REACH_MM)
"""The hook's forward move: the middle of [uncertainty − reach, 2 · reach] (0.7 mm; see the module)."""
HOOK_CLEAR_MM = 0.45
"""The hook's first stretch, where the edge cannot be (the foot was short of it by more than the reach,
0.5 mm), less the 0.0175 mm a stop from ``edge_stop.EDGE_SPEED_MM_S`` travels and a margin: it moves at
that speed there, at the crawl speed beyond (see the module)."""
ON_DURA_N = 0.2
"""A spin-up mean this far below zero: the foot rests on the dura (see the module)."""
ON_DURA_SAMPLES_MIN = 20
"""The spin-up mean judges the foot only over at least this many new samples."""
COAST_S = 0.2
"""Samples this soon after engagement's start are left out of the mean: the arm still coasts from the
insertion (a first-order arm settles within 4 τ of the slowest 0.05 s)."""


class SpinUpMean:
    """The mean vertical reading while the cutter rests during spin-up (see the module)."""

    __slots__ = ("_count", "_sum_n")

    def __init__(self) -> None:
        self._sum_n = 0.0
        self._count = 0

    def reset(self) -> None:
        self._sum_n = 0.0
        self._count = 0

    def add(self, vertical_force_n: float) -> None:
        self._sum_n += vertical_force_n
        self._count += 1

    def on_dura(self) -> bool:
        """The foot rested on the dura: enough samples, their mean at or below −``ON_DURA_N``."""
        return self._count >= ON_DURA_SAMPLES_MIN and self._sum_n / self._count <= -ON_DURA_N
