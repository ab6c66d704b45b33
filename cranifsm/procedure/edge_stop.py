"""The burr meeting the bone's edge sideways, at depth: when the feed reading says so, how fast the
cutter may move towards it, and how far it backs off.

**Where.** Two moves push the cutter along the feed under the lower surface before milling, with the
spindle at speed or not: engagement's hook (``engagement_hook``: the foot short of the burr hole's edge
is moved forward under it) and insertion's slide (``insertion_point``). Either may meet the bone's edge:
the real edge is up to 0.9 mm off the plan along the feed (``engagement_hook.EDGE_UNCERTAINTY_MM``), so
a move sized to end within the foot's reach may end past the edge, the burr in uncut bone. Envelope
seeds 1107, 1187 and 1189: the hook started 0.61 mm short of the real edge and its 0.7 mm carried the
turning burr 0.02 mm into the bone at 0.5 mm/s (true feed −2.26 N, read −2.48 N): ``engagement_failed``
beyond the ±1.5 N the hook allowed, in all four conditions. Meeting the edge is the premise of the move,
not a fault: the foot is then under the edge, where it should be.

**When the reading shows the edge.** ``WALL_N`` = 0.9 N below zero. Before the edge the feed reading is
the sensor's noise, its drift since the tare and the foot's drag on the dura, nothing else:
- noise: the noisiest envelope sensor, 0.08 N std: 6 σ = 0.48 N (about once in 10⁹ samples);
- drift: 0.2 N/min, the most the envelope states; the tare is at the approach pose, the hook at most
  30 s later (insertion's descent, under 10 s, and engagement's ``timeout_s``, 20 s): 0.10 N;
- drag: the sheath slides on the dura it presses (the load where insertion stopped on it, at most
  0.8 N true on the stiffest dura: ``insertion_dura``), with μ ≤ 0.4 (the envelope's sheath friction):
  0.32 N.
Together 0.90 N. A false stop only ends the move early, short of the edge (the raise then meets
nothing and the run ends in ``engagement_failed``, or milling's approach crosses the rest): no harm.

**How fast, how hard.** From the threshold in the true force to the arm at rest takes
``insertion_dura.STOP_DELAY_S`` (0.07 s: the latest sensor, a loop period, the slowest arm's lag). What
the edge adds over that delay depends on whether the burr turns:
- spindle off (insertion's slide): the bone against the stopped burr is a spring of at most
  ``WALL_STIFFNESS_N_PER_MM`` (200 N/mm: bone against the stiff cutter and arm, the simulated world's
  stall spring), so the stop adds k·v·0.07 s. ``EDGE_FEED_LIMIT_N`` = 5 N is the most the slide may
  push: a stopped burr resting on bone at the dog's smallest feed set-point harms neither, a sixth of
  the monitor's 30 N; v = (5 − 0.9) / (200 · 0.07) = 0.29 mm/s, ``EDGE_SPEED_MM_S`` 0.25 mm/s.
- spindle at speed (engagement's hook): the burr at the edge cuts, and the cut's force follows
  F* = k·h·v^a with a first-order lag (τ ≈ 0.15 s of chip formation, DESIGN.md §4), so over the stop's
  delay it adds at most F*(v)·0.07/0.15 = 0.47·F*(v), and never more than F*(v) itself. At the
  profile's slowest reference velocity the bone's F* is milling's own set-point there on the nominal
  skull (dog 5 N, goat 10 N at 0.1 mm/s), up to twice it on a 2× hard spot: the hook crawls over the
  stretch where the edge can be at that velocity (``engagement_hook``), and its stop reads at most
  0.9 + 0.47 · 2 · F_d(V_min) = 0.94·F_d + 0.9 N (dog 5.6 N, goat 10.3 N). The limit is milling's own
  largest set-point (``hook_feed_limit_n``: dog 10 N, goat 15 N), the force milling is designed to push
  this bone with moments later: it covers F* up to 3.9× (dog) and 3.0× (goat) the nominal. Beyond it
  (more than a stop at the edge explains: a thicker and harder edge than that, or the shaft against
  bone) the hook is ``engagement_failed``.

**How far back.** ``BACK_OFF_MM``: what the stop may have pressed into the stiffest edge, v·0.07 s (the
travel after the threshold) + ``WALL_N``/k (the compression at the threshold) = 0.0175 + 0.0045 =
0.022 mm at 0.25 mm/s (0.012 mm at 0.1 mm/s), rounded up to 0.03 mm; a softer edge is left with less
than ``WALL_N``, and a cut one is free once the burr stops advancing (the cut needs v > 0). The foot
reaches 0.5 mm under the edge (``engagement_hook.FOOT_REACH_MM``): 0.03 mm back leaves it well inside.
"""

from __future__ import annotations

from collections.abc import Sequence

from cranifsm.procedure.insertion_dura import STOP_DELAY_S

WALL_N = 0.9
"""A feed reading this far below zero while moving along the feed at depth: the burr is at the bone's edge."""
WALL_STIFFNESS_N_PER_MM = 200.0
"""The stiffest edge the moves are sized for: bone against the stopped (or cutting) burr and the arm."""
EDGE_FEED_LIMIT_N = 5.0
"""The most insertion's slide (spindle off) may push on the edge; beyond it, a fault (see the module)."""
EDGE_SPEED_MM_S = 0.25
"""Under (``EDGE_FEED_LIMIT_N`` − ``WALL_N``) / (k · stop delay) = 0.29 mm/s (see the module)."""
BACK_OFF_MM = 0.03
"""After the edge's stop: over the stop's travel into the stiffest edge, v · delay + ``WALL_N`` / k."""
CUT_LAG_S = 0.15
"""The cut force's first-order lag (DESIGN.md §4; ``control.feed_physics.CUT_LAG_S``): over the stop's
delay the cut rises by at most delay/lag of its target."""
HARD_BONE_FACTOR = 2.0
"""The hardest bone against the nominal one the hook is sized for: a 2× hard spot at the edge."""


def hook_feed_limit_n(feed_desired_n: Sequence[tuple[float, float]]) -> float:
    """The most engagement's hook may push on the edge: the profile's largest feed set-point (see the
    module)."""
    return max(abs(force) for _, force in feed_desired_n)


def hook_crawl_speed_mm_s(feed_desired_n: Sequence[tuple[float, float]]) -> float:
    """The hook's speed where the edge can be: the profile's slowest reference velocity (see the module)."""
    return min(EDGE_SPEED_MM_S, min(v for v, _ in feed_desired_n))


def hook_stop_bound_n(feed_desired_n: Sequence[tuple[float, float]]) -> float:
    """What a hook's stop at the crawl speed reads at most on the 2× bone: ``WALL_N`` + delay/lag ·
    ``HARD_BONE_FACTOR`` · F_d at the profile's slowest reference velocity (see the module)."""
    _, force_n = min(feed_desired_n)  # the set-point at the slowest reference velocity
    return WALL_N + STOP_DELAY_S / CUT_LAG_S * HARD_BONE_FACTOR * abs(force_n)


def at_wall(feed_force_n: float) -> bool:
    """The feed reading shows the burr at the bone's edge (``WALL_N`` or more against the feed)."""
    return feed_force_n <= -WALL_N


def stop_overshoot_n(speed_mm_s: float) -> float:
    """What a stop at ``speed_mm_s`` adds to the threshold on the stiffest edge: k · v · stop delay."""
    return WALL_STIFFNESS_N_PER_MM * speed_mm_s * STOP_DELAY_S


def back_off_bound_mm(speed_mm_s: float) -> float:
    """How far a stop at ``speed_mm_s`` may press into the stiffest edge: v · stop delay + ``WALL_N`` / k."""
    return speed_mm_s * STOP_DELAY_S + WALL_N / WALL_STIFFNESS_N_PER_MM
