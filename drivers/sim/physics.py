"""Pure force laws of the simulated world (DESIGN.md section 4). No state, no randomness, no I/O.

Units: lengths in mm, velocities in mm/s, forces in N, times in s. Signs follow the sensor's path frame
(``drivers.types``): the feed force is negative while the bone resists the feed, the vertical force is
positive while the sheath presses up on the skull's lower surface and negative on the dura.

The edge zone. The burr hole's edge is at s = 0, but neither navigation nor the arm put the cutter there
to the micrometre, and the J-shaped sheath's foot reaches a little under the edge. So within
``BURR_HOLE_EDGE_TOLERANCE_MM`` of the edge the cutter may pass through the bone's height without a
collision (s ≤ +tolerance), its sheath may hook under the bone (s ≥ −tolerance), and the bone counts as
already open for the stall spring (nothing to cut there until the cutter is at speed).

Uncut bone as a solid block. Over the path, beyond the edge zone and the cut front, the bone the cutter
has not milled fills ``wall < s ≤ path_mm``, ``surface < height < top`` (``wall`` = max(edge zone, cut
front)). A cutter the foot has not hooked under the bone (not engaged) that is inside this block has
come in through one of its two faces the cutter can reach: the top (descending onto the skull beside
the burr hole) or the wall (moving sideways, below the top, out of the burr hole's edge zone or the
kerf). Bone against the stiff cutter and arm is a stiff spring along that face's normal, as in any
penalty contact: the top pushes up, +k_coll · (top − height); the wall pushes back along the feed,
−k_stall · (s − wall), the stall spring's law (the same bone, the same stiffness as when the spindle is
below speed: the cut's lateral resistance). Which face: the one with the smaller penetration
(``bone_block_face``), the minimum-translation rule of penalty contact. With steps of micrometres and
these stiffnesses it is the face crossed: it stays the entry face until the penetration through that
face exceeds the depth along the other, and by then the force, k · min(depth), is beyond what any
phase allows (insertion's contact limit, 1.5 N, is 0.0075 mm at 200 N/mm). Before, the wall was not
there: a cutter crossing it sideways got the top's push for its whole depth below the top, a step of
k_coll · (top − height) in one tick (envelope seed 1060: 0.0003 mm past the edge zone 1.2 mm above the
lower surface, 839 N up instead of 0.06 N along the feed). An unengaged cutter does not cut (the world
cuts with the foot under the bone only) and its shaft's friction on the wall (μ · |F_wall|, under
0.6 N before the 1.5 N limit trips) is left out.
"""

from __future__ import annotations

import math

from drivers.sim.tables import PiecewiseLinear

BURR_HOLE_EDGE_TOLERANCE_MM = 0.5
"""Half-width of the edge zone around the burr hole's edge (s = 0); see the module docstring."""

COLLISION_STIFFNESS_N_PER_MM = 200.0
"""Uncut bone pushing back on a cutter that was driven into it from above (insertion off the hole).
The same order as the default stall stiffness: both are bone against the stiff cutter and arm."""

UNIT_FEED_VELOCITY_MM_S = 1.0
"""The feed law is written for v / (1 mm/s): k is the force per mm of thickness at 1 mm/s."""

NOISE_REFERENCE_VELOCITY_MM_S = 0.2
"""``noise_fraction`` is the cutting noise's std as a fraction of the force at this feed velocity."""


def lag_fraction(dt_s: float, time_constant_s: float) -> float:
    """Exact discretisation of a first-order lag: the fraction of the gap to the target closed in ``dt_s``
    (1 − exp(−dt/τ))."""
    return 1.0 - math.exp(-dt_s / time_constant_s)


def cutting_force_target_n(
    k_n_per_mm: float,
    thickness_mm: float,
    hardness: float,
    feed_velocity_mm_s: float,
    velocity_exponent: float,
) -> float:
    """The steady cutting force F* = −k · h · hard · (max(v, 0) / 1 mm/s)^a (the lag acts on top).

    A cutter that stands still or moves back cuts nothing, so the force is 0 for v ≤ 0.
    """
    if feed_velocity_mm_s <= 0.0:
        return 0.0
    return (
        -k_n_per_mm
        * thickness_mm
        * hardness
        * (feed_velocity_mm_s / UNIT_FEED_VELOCITY_MM_S) ** velocity_exponent
    )


def cutting_noise_std_n(noise_fraction: float, cutting_force_n: float, feed_velocity_mm_s: float) -> float:
    """The cutting noise's std: ``noise_fraction`` of |F_cut| at 0.2 mm/s, growing linearly with the feed
    velocity (a faster feed tears bigger chips), 0 when the cutter does not advance."""
    if feed_velocity_mm_s <= 0.0:
        return 0.0
    return noise_fraction * abs(cutting_force_n) * (feed_velocity_mm_s / NOISE_REFERENCE_VELOCITY_MM_S)


def stall_force_n(s_mm: float, cut_front_mm: float, stall_stiffness_n_per_mm: float) -> float:
    """A cutter pushed into bone it has not milled (spindle below speed) meets a stiff spring:
    −k_stall · max(0, s − s_front)."""
    return -stall_stiffness_n_per_mm * max(0.0, s_mm - cut_front_mm)


SLIDING_VELOCITY_MM_S = 0.01
"""The sheath's Coulomb drag is full once it slides at this speed (a tenth of the slowest V_ref) and
scales linearly below it: the arm is kinematic, so at rest the drag is whatever the feed asks, and the
regularisation keeps it from flipping sign on the arm's micrometre jitter."""


def sheath_drag_n(friction: float, contact_force_n: float, feed_velocity_mm_s: float) -> float:
    """The sheath's friction on what it presses (bone or dura) against the feed, in the feed force's
    sign (negative while it slides forward): −μ · |F_contact| · sat(v / ``SLIDING_VELOCITY_MM_S``)."""
    slide = feed_velocity_mm_s / SLIDING_VELOCITY_MM_S
    slide = 1.0 if slide > 1.0 else -1.0 if slide < -1.0 else slide
    return -friction * abs(contact_force_n) * slide


def sheath_force_n(deformation_mm: float, stiffness_n_per_mm: PiecewiseLinear) -> float:
    """The engaged J-sheath pressed up against the lower surface: k_c(z) · z for z ≥ 0 (0 for z < 0)."""
    if deformation_mm <= 0.0:
        return 0.0
    return stiffness_n_per_mm(deformation_mm) * deformation_mm


def dura_force_n(deformation_mm: float, dura_stiffness_n_per_mm: float) -> float:
    """The dura pushed down below the skull's lower surface: k_dura · z, negative for z < 0 (0 above)."""
    if deformation_mm >= 0.0:
        return 0.0
    return dura_stiffness_n_per_mm * deformation_mm


def collision_force_n(height_mm: float, top_mm: float) -> float:
    """Uncut bone pushing back up on a cutter that entered it from above: k_coll · (top − height) > 0."""
    return COLLISION_STIFFNESS_N_PER_MM * (top_mm - height_mm)


def next_engagement(engaged: bool, s_mm: float, deformation_mm: float, path_mm: float) -> bool:
    """The sheath-engagement latch after a move.

    It sets when the cutter is below the lower surface (z < 0) over the path (edge zone included), so its
    foot is under the bone; it stays set while the cutter stays over the path; and it clears once the
    cutter leaves the path: past ``path_mm`` (a closed craniotomy path ends in a burr hole, where the
    foot comes free) or back into the burr hole beyond the edge zone.
    """
    if not -BURR_HOLE_EDGE_TOLERANCE_MM <= s_mm <= path_mm:
        return False
    return engaged or deformation_mm < 0.0


def bone_block_face(
    *,
    engaged: bool,
    s_mm: float,
    height_mm: float,
    surface_mm: float,
    top_mm: float,
    cut_front_mm: float,
    path_mm: float,
) -> tuple[str, float]:
    """Which face of the uncut bone an unengaged cutter inside it pushes against, and how deep (mm):
    ``("top", top − height)``, ``("wall", s − wall)`` or ``("", 0.0)`` when it is not inside (engaged,
    in the burr hole, the edge zone or the kerf, past the path, above the top or at or below the lower
    surface). The face with the smaller penetration wins, the top on a tie (see the module)."""
    if engaged:
        return "", 0.0
    wall_mm = max(BURR_HOLE_EDGE_TOLERANCE_MM, cut_front_mm)
    if not (wall_mm < s_mm <= path_mm and surface_mm < height_mm < top_mm):
        return "", 0.0
    top_depth_mm = top_mm - height_mm
    wall_depth_mm = s_mm - wall_mm
    if top_depth_mm <= wall_depth_mm:
        return "top", top_depth_mm
    return "wall", wall_depth_mm


def contact_forces_n(
    *,
    engaged: bool,
    s_mm: float,
    height_mm: float,
    surface_mm: float,
    top_mm: float,
    cut_front_mm: float,
    path_mm: float,
    stiffness_n_per_mm: PiecewiseLinear,
    dura_stiffness_n_per_mm: float,
    stall_stiffness_n_per_mm: float,
) -> tuple[float, float]:
    """The forces on the cutter from what it touches, other than the cut: (vertical N, feed N).

    The vertical force, in order of precedence:

    - below the lower surface (z < 0, under the skull or the burr hole): the dura, k_dura · z;
    - engaged (the foot under the bone), z ≥ 0: the sheath spring, k_c(z) · z;
    - not engaged, inside the uncut bone (beyond the edge zone and the cut front, within the path,
      surface < height < top) and come in through its top (``bone_block_face``): a collision,
      +k_coll · (top − height);
    - otherwise nothing touches the cutter from above or below: 0.

    The feed-direction force is the uncut bone's wall on an unengaged cutter that came into it sideways
    (``bone_block_face`` gives the wall): −k_stall · (s − wall), negative, against the feed; else 0.
    The block's face is found once for both (one cutter, one face it pushes against).
    """
    deformation_mm = height_mm - surface_mm
    if deformation_mm < 0.0:
        return dura_force_n(deformation_mm, dura_stiffness_n_per_mm), 0.0
    if engaged:
        return sheath_force_n(deformation_mm, stiffness_n_per_mm), 0.0
    face, depth_mm = bone_block_face(
        engaged=engaged,
        s_mm=s_mm,
        height_mm=height_mm,
        surface_mm=surface_mm,
        top_mm=top_mm,
        cut_front_mm=cut_front_mm,
        path_mm=path_mm,
    )
    if face == "top":
        return collision_force_n(height_mm, top_mm), 0.0
    if face == "wall":
        return 0.0, -stall_stiffness_n_per_mm * depth_mm
    return 0.0, 0.0
