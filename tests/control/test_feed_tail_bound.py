"""The feed loop's tail on the envelope (issue 15 point 5): three bounds the cutting law and the loop's
lags set, and the controller held to them (``cranifsm.control.feed_physics``, its tail section).

1. **The MFAC's integral gain is the one the ceiling was designed with.** K_I = ρ_1·|φ̂_1|/((λ + φ̂_1²)·T²)
   grows with |φ̂_1| (λ ≫ φ̂_1²), and the estimate (5) drifts on a noisy, late sensor: envelope seed 1070
   (dog, 0.1 mm/s, 0.078 N noise, 3 samples late, a 0.039 s arm) took φ̂_1 from −300 to −790 N/mm, and
   the loop at its gain ceiling lost its phase margin and rang at the arm's resonance (3.4 Hz, 11 % true
   feed RMSE). The error is scaled so that K_I never exceeds K_I(φ̂_1(1)).
2. **Thin bone keeps the set-point's loop gain.** On bone less sensitive than the set-point's the loop's
   gain K·S falls with S = S_0·V_ref/V̂; the gains are raised by V̂/V_ref (at most 3), never past the
   lags' ceiling.
3. **The start feeds no faster than the force says bone allows.** A cut started by a contact that was
   not bone (envelope seed 1048: goat, 0.1 mm/s; the ramp ran in the air) wound the MFAC up to 2.7·V_ref
   and met the face at 184 % of |F_d|; the cap from the cutting law holds the feed at the approach's
   speed until the force rises.
4. **What is left at 0.2 mm/s is partly a floor.** A hard spot's edge is a force step no feedback can
   see before it happens; with the world's lags the edges alone of seed 1119 (dog, 0.2 mm/s, 4.45 %
   measured) leave at least 1.3 % true feed RMSE, the cutting noise (its std grows with the feed) more.
5. **The loop at its ceiling, not below it.** The ceiling was only an upper bound: on the set-point's
   and on thinner bone the gains were the tuned ones, a loop 1.3–2.7× slower than the 30° margin allows
   with the envelope's lags. ``feed_physics.ceiling_ratio`` puts the loop at the ceiling on every bone
   (dog 0.2 mm/s seed 1095 4.11 → 3.29 %, 1012 4.04 → 3.09 %); a loop past it (1.33× the ceiling's
   gain, measured with K_f = 0.045) rings on the latest sensors (seed 1070 2.94 → 3.58 %, 1095 3.24 →
   3.33 %), so with this PI structure the 30° ceiling binds.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from feedplant import TICK_S, VERTICAL_N, FeedPlant

from cranifsm.campaign.envelope import draw, lab_envelope
from cranifsm.control import feed_physics
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.feed_physics import FeedLoopLags
from cranifsm.control.hybrid import HybridController, HybridSettings
from drivers.world import ArmParams, CuttingParams, SensorParams
from safety.limits import FEED_VELOCITY_LIMIT_MM_S

REPO = Path(__file__).resolve().parents[2]
DOG_01 = ForceSetpoints(vertical_n=VERTICAL_N, feed_magnitude_n=5.0, vref_mm_s=0.1)
GOAT_01 = ForceSetpoints(vertical_n=VERTICAL_N, feed_magnitude_n=10.0, vref_mm_s=0.1)
LAMBDA = 4.0e7
PHI_0 = -300.0
SEED_1070_ARM_S = 0.0389
SEED_1070_DRIFTED_PHI = -790.0


def integral_gain(phi_1: float) -> float:
    return feed_physics.integral_gain_mm_s_per_n_s(LAMBDA, phi_1, 1.0, TICK_S)


def test_the_integral_gain_scale_undoes_a_rise_and_keeps_a_fall() -> None:
    assert feed_physics.integral_gain_scale(PHI_0, PHI_0, LAMBDA) == 1.0
    scale = feed_physics.integral_gain_scale(SEED_1070_DRIFTED_PHI, PHI_0, LAMBDA)
    assert scale * integral_gain(SEED_1070_DRIFTED_PHI) == pytest.approx(integral_gain(PHI_0), rel=1e-12)
    assert scale < 0.4
    assert feed_physics.integral_gain_scale(-150.0, PHI_0, LAMBDA) == 1.0  # a slower loop is kept


def test_the_drifted_estimate_takes_the_ceilings_margin_away() -> None:
    """At the gain ceiling of seed 1070's arm and latency, the designed K_I keeps 30° of phase margin;
    the drifted φ̂_1's K_I leaves the loop at the edge of instability, where it rang."""
    kf = 0.02
    lags = FeedLoopLags(arm_time_constant_s=SEED_1070_ARM_S)
    ceiling = feed_physics.sensitivity_ceiling(kf, integral_gain(PHI_0), lags)
    designed = feed_physics.feed_loop_phase_margin_deg(ceiling, kf, integral_gain(PHI_0), lags)
    drifted = feed_physics.feed_loop_phase_margin_deg(ceiling, kf, integral_gain(SEED_1070_DRIFTED_PHI), lags)
    assert designed == pytest.approx(feed_physics.FEED_PHASE_MARGIN_DEG, abs=0.5)
    assert drifted < 10.0
    held = feed_physics.integral_gain_scale(SEED_1070_DRIFTED_PHI, PHI_0, LAMBDA)
    assert feed_physics.feed_loop_phase_margin_deg(
        ceiling, kf, held * integral_gain(SEED_1070_DRIFTED_PHI), lags
    ) == pytest.approx(designed, abs=0.5)


@pytest.mark.parametrize("headroom", [0.8, 1.0, 2.3])
def test_thin_bone_keeps_the_set_points_loop_gain_within_the_ceiling(headroom: float) -> None:
    nominal = 0.0005
    for velocity_ratio in (1.0, 1.3, 1.9, 2.9):
        ratio = feed_physics.sensitivity_ratio(
            velocity_ratio * nominal, nominal, headroom, feed_physics.MAX_VELOCITY_RATIO
        )
        # The loop gain r·S over S_0's tuned one, with S = S_0/(V̂/V_ref): that of min(S_0, S_max).
        assert ratio / velocity_ratio == pytest.approx(min(1.0, headroom), rel=1e-12)
    capped = feed_physics.sensitivity_ratio(5.0 * nominal, nominal, 2.3, feed_physics.MAX_VELOCITY_RATIO)
    assert capped == feed_physics.MAX_VELOCITY_RATIO
    # Without the raise: never above the tuned gains (the previous law).
    assert feed_physics.sensitivity_ratio(1.9 * nominal, nominal, 2.3) == 1.0


def test_the_start_cap_never_binds_on_bone_the_loop_is_made_for() -> None:
    a = 0.8
    v_a = feed_physics.approach_velocity_mm_s(0.1, a)
    for force_fraction in np.linspace(0.05, 1.0, 20):
        cap = feed_physics.start_velocity_cap_mm_s(0.1, 10.0, force_fraction * 10.0, v_a, a)
        # The feed that makes this force on the set-point's bone, and on the least resistant one.
        on_set_points_bone = 0.1 * force_fraction ** (1.0 / a)
        c_min = feed_physics.MAX_VELOCITY_RATIO ** (-a)
        on_softest_bone = 0.1 * (force_fraction / c_min) ** (1.0 / a)
        assert on_set_points_bone < cap
        assert on_softest_bone == pytest.approx(cap, rel=1e-9) or cap == v_a
    # No force: the approach's speed, whose meeting with the hardest bone the loop catches.
    assert feed_physics.start_velocity_cap_mm_s(0.1, 10.0, 0.0, v_a, a) == v_a


def _start_in_air(follow_force: bool) -> tuple[float, float]:
    """A cut started (``start_cut``) 0.06 mm short of a 17.2 mm goat skull's face, as a drag read as
    contact would (envelope seed 1048's arm and sensor latency): the peak true |F| over the first 3 s
    after the face is met, % of |F_d|, and the fastest feed commanded before it (mm/s)."""
    settings = HybridSettings(start_follows_force=follow_force, mfac_error_limit_fraction=0.45)
    controller = HybridController(settings, GOAT_01, TICK_S)
    plant = FeedPlant(
        ((0.0, 17.2), (6.0, 17.2)),
        face_mm=0.06,
        arm=ArmParams(time_constant_s=0.0401),
        sensor=SensorParams(latency_ticks=3),
    )
    v_a = feed_physics.approach_velocity_mm_s(GOAT_01.vref_mm_s, 0.8)
    controller.start_cut(0.0, v_a, 1.2)
    t, met_s, peak, fastest = 0.0, None, 0.0, 0.0
    while t < 20.0 and (met_s is None or t < met_s + 3.0):
        out = controller.mill(t, plant.measure(), VERTICAL_N)
        plant.step(out.feed_velocity_mm_s)
        if met_s is None and plant.s_mm >= plant.face_mm:
            met_s = t
        if met_s is None:
            fastest = max(fastest, out.feed_velocity_mm_s)
        else:
            peak = max(peak, -plant.force_n)
        t += TICK_S
    return 100.0 * peak / GOAT_01.feed_magnitude_n, fastest


def test_a_start_in_the_air_meets_the_face_at_the_approachs_speed() -> None:
    peak_pct, fastest = _start_in_air(follow_force=True)
    v_a = feed_physics.approach_velocity_mm_s(GOAT_01.vref_mm_s, 0.8)
    assert fastest == pytest.approx(v_a, rel=1e-6)
    assert peak_pct <= 110.0
    wound_peak_pct, wound_fastest = _start_in_air(follow_force=False)
    assert wound_fastest > 2.0 * GOAT_01.vref_mm_s
    assert wound_peak_pct > 150.0


# --------------------------------------------------------------------------- the floor at 0.2 mm/s
def edge_area_n2_s(desired_n: float, thickness_mm: float, before: float, after: float, arm_s: float) -> float:
    """The least ∫e² dt (N²·s) any controller can leave at a hard spot's edge (hardness ``before`` →
    ``after`` at t = 0, the cut holding |F_d| until then): nothing reaches the cutter for the sensor's
    latency and the loop's delay (``DEAD_S``); then the best is the command cut to 0 (entering a spot)
    or to the feed cap (leaving it) at once, followed through the arm's first-order lag (the resolved
    rate only slows that) and the cut's lag; counted until the force is back at |F_d|."""
    cut = CuttingParams()
    dt = 1.0e-4
    velocity = (desired_n / (cut.k_n_per_mm * thickness_mm * before)) ** (1.0 / cut.velocity_exponent)
    command = 0.0 if after > before else FEED_VELOCITY_LIMIT_MM_S
    force, t, area = desired_n, 0.0, 0.0
    while t < 5.0:
        if t >= DEAD_S:
            velocity += (command - velocity) * (1.0 - math.exp(-dt / arm_s))
        target = cut.k_n_per_mm * thickness_mm * after * velocity**cut.velocity_exponent
        force += (target - force) * (1.0 - math.exp(-dt / cut.time_constant_s))
        error = force - desired_n
        if t > DEAD_S and error * (after - before) <= 0.0:
            break
        area += error * error * dt
        t += dt
    return area


DEAD_S = 0.020
"""3 samples of sensor latency and a tick from the sample to the command at 200 Hz."""


def test_the_edges_alone_leave_a_floor_at_0_2_mm_s() -> None:
    """Envelope seed 1119, dog at 0.2 mm/s (a 4.0–4.2 mm skull with 1.95× and 1.52× spots, a 0.049 s
    arm, 3 samples late; 4.45 % true feed RMSE measured): the four edges alone leave at least 1.3 % over
    the cut's window (the path at the velocity that holds |F_d| on each part of the bone, less the first
    3 s), a floor no feedback can pass without knowing where the spots are."""
    world = draw(lab_envelope({"dog": REPO / "profiles" / "dog.toml"}), "dog", 1119)
    skull = world["skull"]
    positions = [p for p, _ in skull["thickness_mm"]]
    values = [h for _, h in skull["thickness_mm"]]
    desired_n, arm_s = 10.0, world["arm"]["time_constant_s"]
    assert world["sensor"]["latency_ticks"] == 3
    area = 0.0
    for start, end, factor in skull["hard_spots"]:
        area += edge_area_n2_s(desired_n, float(np.interp(start, positions, values)), 1.0, factor, arm_s)
        area += edge_area_n2_s(desired_n, float(np.interp(end, positions, values)), factor, 1.0, arm_s)
    s = np.linspace(0.0, skull["path_mm"], 6001)
    hardness = np.ones_like(s)
    for start, end, factor in skull["hard_spots"]:
        hardness[(s >= start) & (s < end)] *= factor
    cut = CuttingParams()
    velocity = (desired_n / (cut.k_n_per_mm * np.interp(s, positions, values) * hardness)) ** (
        1.0 / cut.velocity_exponent
    )
    window_s = float(np.sum(np.diff(s) / velocity[1:])) - 3.0
    floor_pct = 100.0 * math.sqrt(area / window_s) / desired_n
    assert 1.3 < floor_pct < 2.0


# --------------------------------------------------------------------------- the loop at its ceiling
@pytest.mark.parametrize(("arm_s", "latency_s"), [(0.02, 0.015), (0.0337, 0.015), (0.049, 0.0)])
def test_the_ceiling_schedule_puts_the_loop_at_its_margin(arm_s: float, latency_s: float) -> None:
    """``feed_physics.ceiling_ratio``: on bone whose sensitivity is S = S_0·V_ref/V̂ (the cutting law),
    the gains scaled by the ratio make the loop the ceiling's, ``FEED_PHASE_MARGIN_DEG`` of margin,
    wherever the ratio is inside its bounds; the previous law (``sensitivity_ratio``) left thin and
    nominal bone well above that margin, a slower loop than the lags allow."""
    kf, ki = 0.02, integral_gain(PHI_0)
    lags = FeedLoopLags(arm_time_constant_s=arm_s, sensor_latency_s=latency_s)
    s0 = feed_physics.nominal_sensitivity_n_per_mm_s(10.0, 0.2, 0.8)
    headroom = feed_physics.sensitivity_ceiling(kf, ki, lags) / s0
    nominal = 0.001
    inside = 0
    for velocity_ratio in (0.35, 0.6, 1.0, 1.4, 1.75):
        sensitivity = s0 / velocity_ratio
        ratio = feed_physics.ceiling_ratio(
            velocity_ratio * nominal, nominal, headroom, feed_physics.MAX_VELOCITY_RATIO
        )
        margin = feed_physics.feed_loop_phase_margin_deg(ratio * sensitivity, kf, ki, lags)
        if feed_physics.MIN_SENSITIVITY_RATIO < ratio < feed_physics.MAX_VELOCITY_RATIO:
            inside += 1
            assert margin == pytest.approx(feed_physics.FEED_PHASE_MARGIN_DEG, abs=0.5)
        else:  # held at a bound: never past the ceiling
            assert ratio == feed_physics.MAX_VELOCITY_RATIO and margin > feed_physics.FEED_PHASE_MARGIN_DEG
        old = feed_physics.sensitivity_ratio(
            velocity_ratio * nominal, nominal, headroom, feed_physics.MAX_VELOCITY_RATIO
        )
        assert old <= ratio
        if velocity_ratio >= 1.0 and headroom > 1.2:
            old_margin = feed_physics.feed_loop_phase_margin_deg(old * sensitivity, kf, ki, lags)
            assert old_margin > feed_physics.FEED_PHASE_MARGIN_DEG + 5.0
    assert inside >= 3
