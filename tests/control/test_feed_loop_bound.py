"""Why the paper's fixed MFAC law rings on hard bone, and how far the feed loop's gain may go.

By the cutting law |F| = k·h·hard·v^a the sensitivity dF/dv at the set-point grows as the bone resists
more: S = S_0·c^(1/a) for a bone c times as resistant as the set-point's (S_0 = a·|F_d|/V_ref). The feed
loop's gains are K_f·S (the admittance's proportional gain) and K_I·S (the MFAC's integral rate), so the
loop's crossover moves up with S, into the arm's lag (0.02 s) and the loop's delays (the sensor's one
tick and two ticks from command to motion, ``feedplant``): the phase margin falls. The linearised loop

    L(jω) = S·(K_f + K_I/(jω))·exp(−jω·T_d) / ((1 + jω·τ_cut)·(1 + jω·τ_arm))

with the world's lags gives the bound: at the shipped goat gains the margin is ~41° on the set-point's
bone, ~29° at twice its sensitivity, and 0.2° in the 2.2× hard spot of a 19 mm goat skull (S = 5.3·S_0),
where the fixed law's integral rings (8 Hz; 5.8 % true feed RMSE in the simulated world). Scaling the
MFAC's gain by min(1, 2·V̂/V_ref) (``feed_physics.sensitivity_ratio``) leaves the set-point's loop as
tuned and keeps 14° there; the proportional loop alone (K_f·S, no integral) would keep 22°, the
ceiling that no scaling of the integral can pass: on bone that sensitive K_f itself nears the lags' limit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from feedplant import COMMAND_DELAY_TICKS, TICK_S, VERTICAL_N, FeedPlant

from cranifsm.campaign.envelope import draw, lab_envelope
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.feed_physics import (
    FEED_PHASE_MARGIN_DEG,
    RESOLVED_RATE_GAIN_PER_S,
    SENSITIVITY_HEADROOM,
    FeedLoopLags,
    arm_feed_response,
    feed_loop_phase_margin_deg,
    sensitivity_ceiling,
)
from cranifsm.control.feed_predictor import PREDICTOR_HEADROOM
from cranifsm.control.hybrid import HybridController, HybridSettings
from cranifsm.loop.loop import LoopOptions
from cranifsm.profiles import load_animal_profile
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from drivers.world import ArmParams, CuttingParams, SensorParams, load_scenario

REPO = Path(__file__).resolve().parents[2]
HARD_SKULL = load_scenario(REPO / "docs" / "scenarios" / "goat-hard.toml").skull
"""Issue 15's harder skull: a 16–19 mm goat skull with 1.8× and 2.2× hard spots."""
assert HARD_SKULL.thickness_mm is not None and HARD_SKULL.hard_spots is not None
HARD_THICKNESS_MM = tuple(HARD_SKULL.thickness_mm)
HARD_SPOTS = tuple(HARD_SKULL.hard_spots)
WORST_FEED_PCT = 1.94
"""The paper's worst feed RMSE (Table IV)."""
SENSOR_NOISE_N = SensorParams().noise_n


def goat(vref_mm_s: float, **override: object) -> tuple[HybridSettings, ForceSetpoints]:
    profile = load_animal_profile(REPO / "profiles" / "goat.toml")
    settings = HybridSettings.model_validate({**profile.controller.hybrid, **override})
    return settings, ForceSetpoints(VERTICAL_N, profile.forces.feed_desired_for(vref_mm_s), vref_mm_s)


def integral_gain(settings: HybridSettings) -> float:
    phi = settings.mfac_initial_pseudo_gradient_n_per_mm[0]
    return settings.mfac_rho[0] * abs(phi) / ((settings.mfac_lambda_n2_per_mm2 + phi * phi) * TICK_S**2)


def phase_margin_deg(sensitivity: float, kf: float, ki: float) -> float:
    """180° + arg L(jω_c) at the (highest) gain crossover of the linearised feed loop."""
    delay_s = (SensorParams().latency_ticks + COMMAND_DELAY_TICKS) * TICK_S
    tau_cut, tau_arm = CuttingParams().time_constant_s, ArmParams().time_constant_s
    w = np.logspace(-1, 3, 200_000)
    loop = (
        sensitivity
        * (kf + ki / (1j * w))
        * np.exp(-1j * w * delay_s)
        / ((1 + 1j * w * tau_cut) * (1 + 1j * w * tau_arm))
    )
    crossing = int(np.flatnonzero(np.diff(np.sign(np.abs(loop) - 1.0)))[-1])
    phase = np.unwrap(np.angle(loop))  # from −90° (the integral) at low frequency, falling
    return 180.0 + float(np.degrees(phase[crossing]))


def margin(sensitivity_multiple: float, *, scaled: bool) -> float:
    settings, setpoints = goat(0.1)
    s0 = settings.cutting_velocity_exponent * setpoints.feed_magnitude_n / setpoints.vref_mm_s
    factor = min(1.0, SENSITIVITY_HEADROOM / sensitivity_multiple) if scaled else 1.0
    return phase_margin_deg(
        s0 * sensitivity_multiple, settings.admittance_kf_mm_s_per_n, integral_gain(settings) * factor
    )


def hardest_spot_multiple() -> float:
    """S/S_0 in the 2.2× spot at 19 mm, against the bone that gives |F_d| at V_ref (goat, 0.1 mm/s)."""
    cut = CuttingParams()
    _, sp = goat(0.1)
    nominal_mm = sp.feed_magnitude_n / (cut.k_n_per_mm * sp.vref_mm_s**cut.velocity_exponent)
    thickest_mm = max(h for _, h in HARD_THICKNESS_MM)
    hardest = max(f for _, _, f in HARD_SPOTS)
    return (thickest_mm * hardest / nominal_mm) ** (1.0 / cut.velocity_exponent)


def test_the_world_has_the_lags_this_bound_assumes() -> None:
    assert CuttingParams().time_constant_s == pytest.approx(0.15)
    assert ArmParams().time_constant_s == pytest.approx(0.02)
    assert SensorParams().latency_ticks == 1


def test_the_margin_falls_with_the_bones_sensitivity() -> None:
    assert hardest_spot_multiple() == pytest.approx(5.3, abs=0.05)
    assert margin(1.0, scaled=False) > 40.0
    assert margin(SENSITIVITY_HEADROOM, scaled=False) > 25.0  # the headroom: tuned gains act unchanged
    assert margin(hardest_spot_multiple(), scaled=False) < 2.0  # none left: the fixed law rings there


def test_scaling_the_mfac_keeps_a_margin_in_the_hardest_spot() -> None:
    assert margin(1.0, scaled=True) == margin(1.0, scaled=False)
    assert margin(hardest_spot_multiple(), scaled=True) > 10.0
    # The proportional loop alone bounds what any integral scaling can give.
    settings, setpoints = goat(0.1)
    s0 = settings.cutting_velocity_exponent * setpoints.feed_magnitude_n / setpoints.vref_mm_s
    p_only = phase_margin_deg(s0 * hardest_spot_multiple(), settings.admittance_kf_mm_s_per_n, 1e-9)
    assert margin(hardest_spot_multiple(), scaled=True) < p_only < 25.0


class NoisyFeedPlant(FeedPlant):
    """The feed plant with the sensor's Gaussian noise (seeded) before the quantisation."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self._rng = np.random.default_rng(0)

    def measure(self) -> float:
        q = self.sensor.resolution_n
        return round((self._samples[0] + float(self._rng.normal(0.0, SENSOR_NOISE_N))) / q) * q


def hard_skull_rmse_pct(vref_mm_s: float, **override: object) -> float:
    """True feed RMSE after the first 3 s over the harder skull's whole 6 mm path, % of |F_d|."""
    settings, setpoints = goat(vref_mm_s, **override)
    controller = HybridController(settings, setpoints, TICK_S)
    plant = NoisyFeedPlant(HARD_THICKNESS_MM, HARD_SPOTS)
    t, errors = 0.0, []
    while plant.s_mm < 6.0:
        out = controller.mill(t, plant.measure(), VERTICAL_N)
        plant.step(out.feed_velocity_mm_s)
        t += TICK_S
        if t >= 3.0:
            errors.append(-plant.force_n - setpoints.feed_magnitude_n)
    return 100.0 * math.sqrt(float(np.mean(np.square(errors)))) / setpoints.feed_magnitude_n


def test_the_fixed_law_rings_on_the_harder_skull() -> None:
    fixed = {
        "mfac_follows_sensitivity": False,
        "feed_gains_follow_lags": False,
        "mfac_gain_held_to_design": False,
        "feed_gains_follow_thin_bone": False,
    }
    assert hard_skull_rmse_pct(0.1, **fixed) > 2.0 * WORST_FEED_PCT


@pytest.mark.parametrize("vref_mm_s", [0.1, 0.2])
def test_the_shipped_controller_holds_the_harder_skull_within_the_papers_worst(vref_mm_s: float) -> None:
    assert hard_skull_rmse_pct(vref_mm_s) < WORST_FEED_PCT


# --------------------------------------------------------------------------- the arm's lag (issue 15.5)
# The envelope's slow arms: eq. (17)'s resolved rate integrates the feed command into the reference pose
# and pulls the arm onto it (K_p = 20/s), so the tool's velocity answers a feed command as
# (s + K_p)/(τ·s² + s + K_p), resonant near the feed loop's crossover on a slow arm. The fixed headroom
# (twice the set-point's sensitivity) then leaves no margin; the ceiling from the measured lag does.

ENVELOPE = lab_envelope({"goat": REPO / "profiles" / "goat.toml"})


def envelope_world(
    seed: int,
) -> tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float, float], ...], ArmParams, SensorParams]:
    world = draw(ENVELOPE, "goat", seed)
    skull = world["skull"]
    return (
        tuple((float(s), float(h)) for s, h in skull["thickness_mm"]),
        tuple((float(a), float(b), float(f)) for a, b, f in skull["hard_spots"]),
        ArmParams(time_constant_s=world["arm"]["time_constant_s"]),
        SensorParams(latency_ticks=world["sensor"]["latency_ticks"]),
    )


def test_a_slow_arm_under_the_resolved_rate_resonates_at_the_feed_loops_crossover() -> None:
    def peak_gain(tau_s: float) -> float:
        return max(
            abs(arm_feed_response(1j * w, tau_s, RESOLVED_RATE_GAIN_PER_S)) for w in np.linspace(1, 100, 2000)
        )

    assert peak_gain(0.02) < 1.25  # the nominal arm: damping 0.79
    assert peak_gain(0.047) > 1.4  # envelope seed 1008's arm: damping 0.52
    assert abs(arm_feed_response(20j, 0.047, RESOLVED_RATE_GAIN_PER_S)) > 1.35


def test_the_fixed_headroom_has_no_margin_on_a_slow_arm_and_the_ceiling_keeps_it() -> None:
    settings, setpoints = goat(0.1)
    s0 = settings.cutting_velocity_exponent * setpoints.feed_magnitude_n / setpoints.vref_mm_s
    kf, ki = settings.admittance_kf_mm_s_per_n, integral_gain(settings)

    def pm(sensitivity: float, tau_s: float) -> float:
        return feed_loop_phase_margin_deg(sensitivity, kf, ki, FeedLoopLags(arm_time_constant_s=tau_s))

    # Seed 1008's goat skull holds |F_d| at V̂ = 0.58·V_ref: S = 1.7·S_0, inside the fixed headroom.
    assert pm(1.7 * s0, 0.02) > 15.0
    assert pm(1.7 * s0, 0.047) < 0.0  # unstable: the ring
    ceiling = sensitivity_ceiling(kf, ki, FeedLoopLags(arm_time_constant_s=0.047))
    assert 0.7 < ceiling / s0 < 0.8
    assert pm(ceiling, 0.047) == pytest.approx(FEED_PHASE_MARGIN_DEG, abs=0.5)
    # On the nominal arm the ceiling lies near the fixed headroom (the tuned loop's own margin there).
    nominal = sensitivity_ceiling(kf, ki, FeedLoopLags(arm_time_constant_s=0.02))
    assert 1.3 < nominal / s0 < SENSITIVITY_HEADROOM


def measured_on(controller: HybridController, arm: ArmParams) -> None:
    """Show the controller the arm moving (a joint-velocity ramp through its lag), as positioning does."""
    alpha = 1.0 - math.exp(-TICK_S / arm.time_constant_s)
    measured = 0.0
    for k in range(400):
        command = 0.2 * min(k * TICK_S / 0.5, 1.0)
        controller.observe_arm(k * TICK_S, (command,), (measured,))
        measured += alpha * (command - measured)


def envelope_rmse_pct(seed: int, vref_mm_s: float, *, follow_lags: bool) -> float:
    """True feed RMSE after 3 s over the 6 mm path of envelope seed ``seed``'s goat skull, arm and sensor
    latency, with the resolved rate's tracking, % of |F_d|."""
    thickness, spots, arm, sensor = envelope_world(seed)
    settings, setpoints = goat(vref_mm_s, feed_gains_follow_lags=follow_lags)
    controller = HybridController(settings, setpoints, TICK_S)
    measured_on(controller, arm)
    plant = NoisyFeedPlant(
        thickness, spots, arm=arm, sensor=sensor, position_gain_per_s=RESOLVED_RATE_GAIN_PER_S
    )
    t, errors = 0.0, []
    while plant.s_mm < 6.0 and t < 200.0:
        out = controller.mill(t, plant.measure(), VERTICAL_N)
        plant.step(out.feed_velocity_mm_s)
        t += TICK_S
        if t >= 3.0:
            errors.append(-plant.force_n - setpoints.feed_magnitude_n)
    if follow_lags:
        assert controller.arm_lag is not None
        assert controller.arm_lag.time_constant_s == pytest.approx(arm.time_constant_s, rel=1e-6)
    return 100.0 * math.sqrt(float(np.mean(np.square(errors)))) / setpoints.feed_magnitude_n


@pytest.mark.parametrize(("seed", "vref_mm_s"), [(1008, 0.1), (1030, 0.1), (1030, 0.2)])
def test_the_measured_lag_holds_the_envelopes_slow_arms_within_the_papers_worst(
    seed: int, vref_mm_s: float
) -> None:
    # 1008: a 15–17 mm skull on a 0.047 s arm; 1030: 16.6–18.3 mm, a 0.049 s arm and 3 samples of latency.
    assert envelope_rmse_pct(seed, vref_mm_s, follow_lags=False) > 2.0 * WORST_FEED_PCT
    assert envelope_rmse_pct(seed, vref_mm_s, follow_lags=True) < WORST_FEED_PCT


def test_the_ceiling_follows_the_position_gain_in_force() -> None:
    """The arm's feed response depends on the resolved rate's K_p (``arm_feed_response``): a profile's
    ``[controller.resolved_rate] position_gain_per_s`` reaches the lag design through
    ``use_position_gain``, and the headroom is the ceiling at that gain, not at the default 20/s."""
    settings, setpoints = goat(0.1)
    controller = HybridController(settings, setpoints, TICK_S)
    default_headroom = controller.gain_headroom
    controller.use_position_gain(8.0)
    slow_headroom = controller.gain_headroom
    assert slow_headroom != pytest.approx(default_headroom, rel=0.01)
    controller.use_position_gain(RESOLVED_RATE_GAIN_PER_S)
    assert controller.gain_headroom == default_headroom


def _headroom_in_a_run(profile_path: Path) -> float:
    """The hybrid's gain headroom as the run's pipeline built it (read in the run's first tick)."""
    seen: list[float] = []

    def first_tick(inputs: object, procedure: object, hardware: object) -> None:
        milling = procedure.controller  # type: ignore[attr-defined]
        while not isinstance(milling, HybridController):
            milling = milling.inner  # the guard and the injection wrap it
        seen.append(milling.gain_headroom)

    execute(prepare(RunRequest(profile_path, 0.1)), options=LoopOptions(end_at_s=0.01), on_tick=first_tick)
    return seen[0]


def test_the_pipeline_gives_the_controller_the_profiles_position_gain(tmp_path: Path) -> None:
    goat_toml = REPO / "profiles" / "goat.toml"
    text = goat_toml.read_text()
    assert "[controller.resolved_rate]" not in text
    edited = tmp_path / "goat.toml"
    edited.write_text(text + "\n[controller.resolved_rate]\nposition_gain_per_s = 8.0\n")
    settings, setpoints = goat(0.1)
    expected = HybridController(settings, setpoints, TICK_S)
    expected.use_sensor_latency(SIM_STATED_LATENCY_S)
    default = HybridController(settings, setpoints, TICK_S)
    default.use_sensor_latency(SIM_STATED_LATENCY_S)
    expected.use_position_gain(8.0)
    assert _headroom_in_a_run(goat_toml) == default.gain_headroom
    assert _headroom_in_a_run(edited) == expected.gain_headroom


# --------------------------------------------------------------------------- the sensor's latency
# The ceiling's dead time holds the sensor's latency: the hardware profile's stated one when it states
# it ([channels] ft_latency_s), else DESIGN_SENSOR_LATENCY_S, the latest the controller is made for.

SIM_STATED_LATENCY_S = 0.005
"""``profiles/hardware/sim.toml``'s ``[channels] ft_latency_s``."""


def test_a_later_sensor_than_the_design_latency_takes_the_ceilings_margin() -> None:
    settings, _setpoints = goat(0.1)
    kf, ki = settings.admittance_kf_mm_s_per_n, integral_gain(settings)
    at_design = sensitivity_ceiling(kf, ki, FeedLoopLags(arm_time_constant_s=0.02))
    late = FeedLoopLags(arm_time_constant_s=0.02, sensor_latency_s=0.030)
    assert feed_loop_phase_margin_deg(at_design, kf, ki, late) < 15.0  # the 30° are gone
    assert sensitivity_ceiling(kf, ki, late) < at_design
    early = FeedLoopLags(arm_time_constant_s=0.02, sensor_latency_s=SIM_STATED_LATENCY_S)
    assert sensitivity_ceiling(kf, ki, early) > 1.3 * at_design


def test_the_controller_designs_for_the_stated_latency() -> None:
    settings, setpoints = goat(0.1)
    s0 = settings.cutting_velocity_exponent * setpoints.feed_magnitude_n / setpoints.vref_mm_s
    kf, ki = settings.admittance_kf_mm_s_per_n, integral_gain(settings)
    controller = HybridController(settings, setpoints, TICK_S)
    # With the feed predictor (the default) the gains are scheduled PREDICTOR_HEADROOM × the ceiling.
    s0 /= PREDICTOR_HEADROOM if settings.feed_predictor else 1.0
    design = controller.gain_headroom
    assert design == pytest.approx(sensitivity_ceiling(kf, ki, FeedLoopLags(0.02)) / s0, rel=1e-9)
    for stated_s in (0.0, 0.005, 0.030):
        controller.use_sensor_latency(stated_s)
        lags = FeedLoopLags(0.02, sensor_latency_s=stated_s)
        assert controller.gain_headroom == pytest.approx(sensitivity_ceiling(kf, ki, lags) / s0, rel=1e-9)
    controller.use_sensor_latency(None)
    assert controller.gain_headroom == design
    with pytest.raises(ValueError, match="sensor latency"):
        controller.use_sensor_latency(-0.001)


def _headroom_with(tmp_path: Path, latency_line: str | None, scenario: str | None = None) -> float:
    """The run's headroom with the sim hardware profile's ft_latency_s line replaced (None: removed)."""
    sim = REPO / "profiles" / "hardware" / "sim.toml"
    text = sim.read_text()
    assert f"ft_latency_s = {SIM_STATED_LATENCY_S}" in text
    hardware = tmp_path / "hw.toml"
    hardware.write_text(
        text.replace(f"ft_latency_s = {SIM_STATED_LATENCY_S}\n", "" if latency_line is None else latency_line)
    )
    seen: list[float] = []

    def first_tick(inputs: object, procedure: object, hardware_: object) -> None:
        milling = procedure.controller  # type: ignore[attr-defined]
        while not isinstance(milling, HybridController):
            milling = milling.inner
        seen.append(milling.gain_headroom)

    scenario_path = None
    if scenario is not None:
        scenario_path = tmp_path / "scenario.toml"
        scenario_path.write_text(scenario)
    request = RunRequest(
        REPO / "profiles" / "goat.toml", 0.1, hardware_path=hardware, scenario_path=scenario_path
    )
    execute(prepare(request), options=LoopOptions(end_at_s=0.01), on_tick=first_tick)
    return seen[0]


def test_the_pipeline_gives_the_controller_the_stated_latency_or_none(tmp_path: Path) -> None:
    settings, setpoints = goat(0.1)
    design = HybridController(settings, setpoints, TICK_S).gain_headroom
    late = HybridController(settings, setpoints, TICK_S)
    late.use_sensor_latency(0.010)
    assert _headroom_with(tmp_path, None) == design  # nothing stated: the design latency
    assert _headroom_with(tmp_path, "ft_latency_s = 0.010\n") == late.gain_headroom
    # A scenario that sets the simulated sensor's latency (as every envelope world does) is not the
    # sensor the profile states: the design latency.
    assert _headroom_with(tmp_path, "ft_latency_s = 0.010\n", "[sensor]\nlatency_ticks = 2\n") == design
