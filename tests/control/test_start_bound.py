"""Why the feed set-point ramps up at the start of milling, and why over T_r = 1/(0.05·K_I·S).

At the first milling tick the force is 0 and the set-point |F_d|. The paper's law then commands
V̂_ref + K_f·|F_d| (0.5 mm/s, the cap, for goat at 0.2 mm/s) while the MFAC integrates the whole
set-point through the 0.15 s the cut's force takes to build: the force overshoots. The feed loop is type 1
for a force set-point (the MFAC integrates the error into a velocity), so a set-point ramp of rate
r = |F_d|/T_r is followed with a steady lag of r/(K_I·S), K_I the MFAC's integral gain, S = a·|F_d|/V_ref
the cutting law's sensitivity at the set-point; when the ramp ends the lag closes with an overshoot of
about that lag when the loop is damped (ζ ≈ 0.67 here). ``cranifsm.control.feed_physics`` sizes T_r so
the lag is 5 % of |F_d|, half the 10 % allowed (the rest is for the cutting noise and the quantisation).

These tests run the shipped controller (the profiles' gains) on the world's own feed laws
(``feedplant``: ``drivers.sim.physics``' cutting law and lags, the sensor's latency and resolution, the
loop's two ticks of delay) over each profile's thickness range, thin and thick, in plain bone and in
bone twice as hard from the start.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from feedplant import TICK_S, FeedPlant, mill

from cranifsm.control.base import ForceSetpoints
from cranifsm.control.feed_physics import START_OVERSHOOT_FRACTION
from cranifsm.control.hybrid import HybridController, HybridSettings
from cranifsm.profiles import load_animal_profile
from drivers.world import CuttingParams

REPO = Path(__file__).resolve().parents[2]
START_S = 3.0
PEAK_LIMIT = 1.10
THICKNESS_RANGE_MM = {"dog": (4.0, 7.0), "goat": (6.0, 20.0)}
HARDNESS = (1.0, 2.0)
CONDITIONS = [(species, vref) for species in ("dog", "goat") for vref in (0.1, 0.2)]


def setup(species: str, vref_mm_s: float, **override: object) -> tuple[HybridSettings, ForceSetpoints]:
    profile = load_animal_profile(REPO / "profiles" / f"{species}.toml")
    assert tuple(profile.skull.thickness_range_mm) == THICKNESS_RANGE_MM[species]
    settings = HybridSettings.model_validate({**profile.controller.hybrid, **override})
    desired = profile.forces.feed_desired_for(vref_mm_s)
    return settings, ForceSetpoints(profile.forces.vertical_desired_n, desired, vref_mm_s)


def integral_gain(settings: HybridSettings) -> float:
    """K_I of (7) at φ̂_1(1), (mm/s)/(N·s): ρ_1·|φ̂_1|/((λ + φ̂_1²)·T²)."""
    phi = settings.mfac_initial_pseudo_gradient_n_per_mm[0]
    return settings.mfac_rho[0] * abs(phi) / ((settings.mfac_lambda_n2_per_mm2 + phi * phi) * TICK_S**2)


def worst_start_peak(species: str, vref_mm_s: float, **override: object) -> float:
    """max over the thickness range's ends and HARDNESS of the true |F_feed| over the first 3 s / |F_d|."""
    settings, setpoints = setup(species, vref_mm_s, **override)
    worst = 0.0
    for thickness in THICKNESS_RANGE_MM[species]:
        for hardness in HARDNESS:
            plant = FeedPlant(((0.0, thickness), (6.0, thickness)), ((0.0, 6.0, hardness),))
            _, force = mill(plant, HybridController(settings, setpoints, TICK_S), START_S)
            worst = max(worst, float(np.max(force)) / setpoints.feed_magnitude_n)
    return worst


def test_the_world_has_the_cutting_law_the_ramp_assumes() -> None:
    settings = HybridSettings()
    assert CuttingParams().velocity_exponent == settings.cutting_velocity_exponent == 0.8
    assert CuttingParams().time_constant_s == pytest.approx(0.15)


@pytest.mark.parametrize(
    ("species", "vref_mm_s", "ramp_s"),
    [("dog", 0.1, 1.67), ("dog", 0.2, 1.67), ("goat", 0.1, 0.84), ("goat", 0.2, 1.11)],
)
def test_the_ramp_is_one_over_five_percent_of_the_integral_rate(
    species: str, vref_mm_s: float, ramp_s: float
) -> None:
    settings, setpoints = setup(species, vref_mm_s)
    sensitivity = 0.8 * setpoints.feed_magnitude_n / vref_mm_s  # a·|F_d|/V_ref, N per mm/s
    expected = 1.0 / (START_OVERSHOOT_FRACTION * integral_gain(settings) * sensitivity)
    controller = HybridController(settings, setpoints, TICK_S)
    assert controller.start_ramp_s == pytest.approx(expected, rel=1e-12)
    assert controller.start_ramp_s == pytest.approx(ramp_s, abs=0.005)
    assert controller.start_ramp_s < START_S  # the ramp is over before the RMSE window opens


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
def test_the_loop_is_damped_enough_for_the_lag_to_bound_the_overshoot(species: str, vref_mm_s: float) -> None:
    # τ·s² + (1 + K_f·S)·s + K_I·S: the force loop's characteristic polynomial with the cut's lag τ.
    settings, setpoints = setup(species, vref_mm_s)
    sensitivity = 0.8 * setpoints.feed_magnitude_n / vref_mm_s
    tau = CuttingParams().time_constant_s
    zeta = (1.0 + settings.admittance_kf_mm_s_per_n * sensitivity) / (
        2.0 * math.sqrt(integral_gain(settings) * sensitivity * tau)
    )
    assert 0.6 < zeta < 0.75


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
def test_the_papers_step_start_overshoots(species: str, vref_mm_s: float) -> None:
    paper = {"start_ramp_s": 0.0, "mfac_follows_sensitivity": False, "start_follows_force": False}
    assert worst_start_peak(species, vref_mm_s, **paper) > 1.3


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
def test_the_ramped_start_stays_within_110_percent(species: str, vref_mm_s: float) -> None:
    assert worst_start_peak(species, vref_mm_s) <= PEAK_LIMIT


def test_the_ramp_not_the_gain_scaling_removes_the_overshoot() -> None:
    # The scaled gains alone, with a step start, still overshoot on the hard 20 mm goat skull.
    assert worst_start_peak("goat", 0.1, start_ramp_s=0.0) > PEAK_LIMIT
    assert worst_start_peak("goat", 0.1, mfac_follows_sensitivity=False) <= PEAK_LIMIT
