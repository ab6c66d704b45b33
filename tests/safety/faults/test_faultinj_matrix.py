"""Fault-injection matrix: every fault kind of the scenario contract × every phase where it can act.

Each case reads like a failsafe specification: set a fault, run the whole procedure, expect an action.

    (a) the run ends in ``fault`` and the FIRST fault has the expected code;
    (b) the reaction: a force limit is latched in the very tick whose sample first shows the breach, or
        earlier on the force predicted over the stopping horizon (``safety.margins``) (the vertical
        travel limit and the insertion contact check in the very tick, on the height and the tared
        force they check); every other fault within a bound computed from the code's named constants;
    (c) from the latch tick on the code's reaction (``safety.reaction.REACTIONS``): the gate writes a
        hold every tick except while a relieve motion runs (never in the latch tick), the spindle is
        never commanded on and its measured speed only decays;
    (d) the true forces stay within bounds over the whole run: no dura breach (true vertical ≥ −6.24 N)
        and true |feed| ≤ 33 N (10 % above the 30 N limit);
    (e) the summary's first fault names the phase it happened in and a time at or after the onset.

Dog profile at V_ref 0.2 mm/s, seed 0, the default milling controller (the force-limit cases, whose
outcome depends on how the controller reacts, run with both the PID and the hybrid controller).
Timeline of its procedure (loop time): positioning 0–5.7 s (moving until 5.5 s, then taring),
insertion 5.7–12.2 s (descending), engagement 12.2–15.4 s (spin-up to +1.25 s, raising to +2.5 s,
settling to +3.2 s), milling from 15.4 s. Onsets are placed where the phase does what the fault
disturbs (``AT_S``); retraction cases plan a 1 mm path so that retraction begins after 5 s of milling
instead of 28 s.

Where the fault can act, and why (the mapping kind → code is read off the code, see each comment):

- sensor faults act in every phase, except where noted: ``sensor_spike`` only once the sensor is tared
  (the force limits apply to tared forces only; a spike during positioning is checked by nothing and
  merely enters the tare's mean), ``sensor_drift`` where a check sees it (below);
- arm faults, ``estop``, ``loop_overrun`` and ``spindle_fault`` (the drive's own fault flag) in every
  phase;
- ``spindle_stall`` and ``pedal_release`` where the spindle must run: engagement after spin-up, milling;
- ``spindle_no_start`` in engagement's spin-up (the only place the spindle starts);
- ``controller_error`` where the milling controller is called: engagement's settling, milling;
- ``hard_bone`` in milling (only a feeding cutter at speed cuts), ``surface_step`` where the sheath
  touches the bone: engagement's settling, milling.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pytest
from faultinj_rig import (
    DOG,
    ENGAGEMENT_STATE,
    FAULT_STATE,
    GOAT,
    INSERTION_STATE,
    MEASURED,
    MILLING_STATE,
    PERIOD_S,
    SENSOR_PERIOD_S,
    Fault,
    Reaction,
    RunSpec,
    cancel_pending,
    force_breach_row,
    phase_entry_s,
    prefetch_selected,
    reaction,
    report_markdown,
    run,
    scenario_text,
    spindle_decays,
    stage_at,
    true_force_violations,
    write_scenario,
)

from cranifsm.profiles import load_animal_profile
from drivers.sim.physics import sheath_force_n
from drivers.sim.spindle import DEFAULT_MAX_SPEED_RPM, STALL_STOP_S
from drivers.sim.tables import PiecewiseLinear
from drivers.world import DEFAULT_FAULT_MAGNITUDE, SheathParams
from safety.codes import FaultCode
from safety.limits import DURA_DAMAGE_FORCE_N, FEED_FORCE_LIMIT_N
from safety.monitor import DEFAULT_ARM_TIME_CONSTANT_S, FROZEN_SAMPLES
from safety.plausibility import ChannelAccuracy
from safety.reaction import REACTIONS
from safety.stale import stale_limit_s
from safety.tracking import ARM_TRACKING_LIMIT_MM, ARM_TRACKING_PERSIST_S, time_constant_range_s

pytestmark = pytest.mark.timeout(240)

VREF_MM_S = 0.2
PROFILE = load_animal_profile(DOG)
CONTROLLERS = ("pid", "hybrid")
"""The force-limit cases run with both milling controllers (their reaction to a hard spot or a step
differs); every other case with the default one."""
AT_S = {
    "positioning": 1.0,  # cruising at positioning.speed_mm_s toward the approach pose
    "insertion": 1.0,  # descending at insertion.speed_mm_s
    "engagement": 2.7,  # settling: spindle at speed, pedal held, sheath pressed, vertical controller on
    "milling": 7.0,  # cutting: the approach meets bone 5.3 s into milling here (0.1 mm of air at 0.018 mm/s)
    "retraction": 1.0,  # lifting out at retraction.speed_mm_s
}
RAISING_AT_S = 1.5
"""Engagement's raising stage (1.25–2.5 s after entry): the arm moves up at raise_speed_mm_s."""
SHORT_PATH = {"skull": {"path_mm": 1.0}}
"""Retraction cases: a 1 mm path so that the procedure reaches retraction soon (the skull's tables keep
their positions; the planned path is the scenario skull's)."""


# --------------------------------------------------------------------------------------------------
# Reaction bounds, each from the code's named constants


class Bound(Protocol):
    def check(self, rx: Reaction) -> None: ...

    def describe(self) -> str: ...


@dataclass(frozen=True)
class Within:
    """The latch comes at least ``at_least`` and at most ``ticks`` loop periods after the onset tick."""

    ticks: int
    why: str
    at_least: int = 0

    def check(self, rx: Reaction) -> None:
        assert self.at_least <= rx.reaction_ticks <= self.ticks, (
            f"latched {rx.reaction_ticks} ticks after the onset; bound [{self.at_least}, {self.ticks}] "
            f"({self.why})"
        )

    def describe(self) -> str:
        if self.ticks == 0:
            return f"0 ({self.why})"
        low = f"{self.at_least}–" if self.at_least else "≤ "
        return f"{low}{self.ticks} ({self.why})"


IMMEDIATE = Within(0, "the onset tick's read shows it")

_CHANNELS = ChannelAccuracy()
_DRIFT_N_S = DEFAULT_FAULT_MAGNITUDE["sensor_drift"]
CROSS_CHECK = Within(
    math.ceil(
        ((_CHANNELS.tolerance_n + _CHANNELS.qualification_n) / _DRIFT_N_S + _CHANNELS.window_s / 2) / PERIOD_S
    )
    + 1,
    "the drift's window mean, give or take the arm's qualified bias, reaches the cross-check's tolerance",
    max(
        0,
        math.floor(
            ((_CHANNELS.tolerance_n - _CHANNELS.qualification_n) / _DRIFT_N_S + _CHANNELS.window_s / 2)
            / PERIOD_S
        )
        - 1,
    ),
)
"""safety/plausibility.py: the window mean of a drift r lags it by half a window, so it reaches the
tolerance T at T/r + window/2 after the onset, earlier or later by at most the arm's bias that passed
its qualification (T_q) over r."""

STALE_LIMIT_S = stale_limit_s(PROFILE.loop_gap_limit_s(), _CHANNELS.ft_latency_s, PERIOD_S, SENSOR_PERIOD_S)
"""safety/stale.py: the dog's 40 ms gap limit less the 5 ms latency and the 5 ms period, 30 ms."""
STALE_TICKS = math.ceil(STALE_LIMIT_S / PERIOD_S - 1e-9) + 1
"""No new sample for longer than the staleness bound: at the latest the tick after the one at which
the sample's age reaches the bound."""
STALE = Within(STALE_TICKS, "the staleness bound (gap limit − latency − period) + 1 tick", STALE_TICKS - 1)

FROZEN_TICKS = math.ceil(FROZEN_SAMPLES * SENSOR_PERIOD_S / PERIOD_S)
"""FROZEN_SAMPLES repeats of the last good sample, one per sensor period."""
FROZEN = Within(FROZEN_TICKS, "FROZEN_SAMPLES sensor periods")

# Why a frozen sensor in milling is ``force_implausible``, not ``sensor_stale``. A cutting sample of a live
# sensor does not fluctuate much faster than one at rest: the cut's noise is band-limited (an
# Ornstein-Uhlenbeck process correlated over 0.3 s, ``CuttingParams.noise_correlation_s``), so from one 5 ms
# sample to the next it moves by 18 % of its std, 0.005 N at the slowest feed (5 N, 0.1 mm/s, 0.5 % of the
# force): far below the 1/16 N resolution. Over a window of T it wanders like a Brownian motion of variance
# rate 2σ_c²/θ; the chance that it stays within one bin (survival in an interval of width Δ) times the five
# other channels' at-rest repeat chance, over ten minutes of cutting, falls below the frozen count's 10⁻⁴
# only at about 235 samples (by the former q^N, which understates runs): no shorter than the at-rest 540.
# Measured with the quiet sensor (0.01 N): live all-six runs while cutting of 31 and 38 samples (dog 0.1
# mm/s, seeds 0/1), 25 (goat 0.1 mm/s), 14 (dog 0.2 mm/s); a cutting count of 38 tripped the live dog run
# (seed 1). The cross-check, 0.59 s after the freeze here, is what catches a frozen sensor while the truth
# moves.

STALL_TICKS = math.ceil(
    (1.0 - PROFILE.engagement.at_speed_fraction)
    * PROFILE.engagement.spindle_speed_rpm
    / (DEFAULT_MAX_SPEED_RPM * PERIOD_S / STALL_STOP_S)
)
"""A stalled burr loses max_speed·period/STALL_STOP_S per tick; the monitor trips as soon as the speed is
below at_speed_fraction of the set-point (the stall acts from the world step that starts at the onset
tick, so the first slow reading is that many ticks later)."""
STALL = Within(STALL_TICKS, "speed below at_speed_fraction after a STALL_STOP_S stop")

SPINDLE_TIMEOUT_TICKS = round(PROFILE.engagement.spindle_timeout_s / PERIOD_S)
NO_START = Within(
    SPINDLE_TIMEOUT_TICKS + 1, "engagement.spindle_timeout_s from spin-up + 1 tick", SPINDLE_TIMEOUT_TICKS
)

TRACKING_SLOWEST_S = time_constant_range_s(DEFAULT_ARM_TIME_CONSTANT_S)[1]
"""The slowest healthy arm lag the tracking band accepts (0.05 s for the nominal 0.02 s)."""


def tracking(speed_mm_s: float, what: str) -> Within:
    """The stated bound for arm tracking. safety/tracking.py: the cutter's deviation at the tool beyond
    the healthy-lag band must exceed ARM_TRACKING_LIMIT_MM for ARM_TRACKING_PERSIST_S. A stuck arm's tool
    misses the commanded motion at the phase's nominal speed v, so its deviation reaches X after X/v,
    plus the slowest healthy lag (the band's far end lags the command by it) and the stuck arm's own
    braking lag (it coasts on for about one nominal time constant); then Y. The resolved-rate loop only
    raises the command of a stuck arm (its pose error grows), which makes the trip earlier, never
    later."""
    seconds = (
        ARM_TRACKING_LIMIT_MM / speed_mm_s
        + TRACKING_SLOWEST_S
        + DEFAULT_ARM_TIME_CONSTANT_S
        + ARM_TRACKING_PERSIST_S
    )
    return Within(math.ceil(seconds / PERIOD_S) + 1, f"X/v at {what} + τ_max + τ + Y + 1 tick")


@dataclass(frozen=True)
class NextTick:
    """A loop overrun is seen by the tick after the late one: the next row of the record, after the
    periods the late tick's compute took (at most magnitude/period of loop time)."""

    overrun_ms: float

    def check(self, rx: Reaction) -> None:
        assert rx.reaction_rows == 1, f"latched {rx.reaction_rows} ticks after the late one"
        assert 1 <= rx.reaction_ticks <= math.ceil(self.overrun_ms / 1000.0 / PERIOD_S - 1e-9)

    def describe(self) -> str:
        return f"next tick (≤ {math.ceil(self.overrun_ms / 1000.0 / PERIOD_S - 1e-9)} periods later)"


@dataclass(frozen=True)
class SameTick:
    """Latched in the very tick whose reading first shows the breach of what the check checks."""

    what: str  # "force", "travel" or "contact"

    def breach_row(self, rx: Reaction) -> int | None:
        a, start = rx.a, rx.onset_row
        if self.what == "force":
            return force_breach_row(a, start)
        previous_state = np.concatenate(([np.nan], a["state"][:-1]))
        if self.what == "travel":
            # The monitor's reference is the height it sees in its first engagement tick (the tick after
            # the procedure entered engagement: the insertion depth); it checks while the state it sees
            # is engagement or milling: at most vertical_travel_limit_mm up, vertical_descent_limit_mm
            # down.
            up = PROFILE.limits.vertical_travel_limit_mm
            down = min(up, PROFILE.limits.vertical_descent_limit_mm)
            watched = (previous_state == ENGAGEMENT_STATE) | (previous_state == MILLING_STATE)
            reference_row = int(np.flatnonzero(watched)[0])
            travel = a["height_mm"] - a["height_mm"][reference_row]
            beyond = watched & ((travel < -down) | (travel > up))
            rows = np.flatnonzero(beyond[start:])
            return int(rows[0]) + start if rows.size else None
        # contact: the insertion step's check on the tared force, while the procedure is in insertion
        limit = PROFILE.insertion.contact_limit_n
        beyond = (np.abs(a["feed_n"]) > limit) | (np.abs(a["vertical_n"]) > limit)
        beyond &= previous_state == INSERTION_STATE
        rows = np.flatnonzero(beyond[start:])
        return int(rows[0]) + start if rows.size else None

    def check(self, rx: Reaction) -> None:
        row = self.breach_row(rx)
        assert row is not None, f"no tick shows a {self.what} breach"
        assert rx.latch_row == row, (
            f"breach shows in tick {row} (t = {rx.a['t_s'][row]:.3f} s), latched in tick {rx.latch_row}"
        )

    def describe(self) -> str:
        return f"0 after the {self.what} breach tick"


@dataclass(frozen=True)
class NoLaterThanForce:
    """A force limit latched no later than the tick whose sample first shows the breach, and earlier
    only on the stopping margin's prediction (``safety.margins``): then the sample may never cross."""

    def check(self, rx: Reaction) -> None:
        row = force_breach_row(rx.a, rx.onset_row)
        assert rx.latch_row is not None
        if row is not None and rx.latch_row == row:
            return
        assert row is None or rx.latch_row < row, f"breach in tick {row}, latched in tick {rx.latch_row}"
        assert "predicted" in rx.first_fault["detail"], rx.first_fault

    def describe(self) -> str:
        return "0 after the force breach tick, or before it on the predicted force"


# --------------------------------------------------------------------------------------------------
# The cases


@dataclass(frozen=True)
class Case:
    kind: str
    phase: str
    code: str
    bound: Bound
    at_s: float | None = None
    magnitude: float | None = None
    duration_s: float | None = None
    state: str | None = None
    """The state the first fault is latched in (default: the fault's phase)."""
    profile: Path = DOG
    label: str = ""
    tables: dict[str, dict[str, Any]] = field(default_factory=dict)
    controller: str | None = None
    """None: the default milling controller, as ``simulate`` runs it."""
    onto_dura_n: float | None = None
    """``surface_step`` only: size the step from the undisturbed run so that it lands the sheath on the
    dura with this true force (see SURFACE_STEP_ONTO_DURA_N)."""
    hint: str = ""
    """Shown when the case fails: what to re-check if the code under test changed."""

    @property
    def id(self) -> str:
        return "-".join(part for part in (self.kind, self.phase, self.label, self.controller) if part)

    @property
    def onset_at_s(self) -> float:
        return AT_S[self.phase] if self.at_s is None else self.at_s

    @property
    def fault(self) -> Fault:
        return Fault(self.kind, self.phase, self.onset_at_s, self.duration_s, self.magnitude)

    @property
    def expected_state(self) -> str:
        return self.state or self.phase


EVERY_PHASE = ("positioning", "insertion", "engagement", "milling", "retraction")


def everywhere(kind: str, code: str, bound: Bound) -> Iterator[Case]:
    for phase in EVERY_PHASE:
        yield Case(kind, phase, code, bound, tables=SHORT_PATH if phase == "retraction" else {})


TRACKING_SPEEDS = {
    "positioning": (PROFILE.positioning.speed_mm_s, "positioning.speed_mm_s"),
    "insertion": (PROFILE.insertion.speed_mm_s, "insertion.speed_mm_s"),
    "engagement": (PROFILE.engagement.raise_speed_mm_s, "raise_speed_mm_s"),
    "milling": (VREF_MM_S, "V_ref"),
    "retraction": (PROFILE.retraction.speed_mm_s, "retraction.speed_mm_s"),
}

HARD_BONE_DOG = 14.0
HARD_BONE_GOAT = 8.0
"""``hard_bone`` factors. The feed controller slows the feed to hold its set-point, so the default 3×
(and up to about 12× for the dog at 0.2 mm/s, 6–7× for the goat) never reaches 30 N: the feed just
slows (see test_faultinj_no_trip.py). The force reaches the limit only when the factor outruns the
controller through the cut's 0.15 s lag, and then it rises fast: the limit must still be caught soon
enough that the true force stays within 10 % of it. It cannot always be: the sample that shows the
breach is a sensor period old and the arm and the cut need tens of ms to stop, so a factor that
raises the force by several N per tick overshoots whatever the safety layer does (dog: 18× gives 33.1 N
true with the PID, 16× 34.5 N with the hybrid controller; goat: 10× gives 36.9 N with the hybrid).
Between "absorbed" and "beyond any reaction" the window is narrow and depends on the controller:
14× (dog) and 8× (goat) tripped with both controllers at 30.3–31.9 N true on the sampled limit alone.
With the stopping margin (``safety.margins``: the limit trips on the force predicted over the stopping
horizon) and the back-off reaction (``safety.reaction``) they trip on the prediction, two ticks after the
onset, and the true force stays within the limit itself: 22.6 / 23.6 N (dog, PID / hybrid), 27.1 /
25.6 N (goat). Measured on the controllers of this version; a retuned controller may move the window."""

SURFACE_STEP_ONTO_DURA_N = -6.12
"""``surface_step`` sizing. A negative step (the contract's default −0.5 mm) presses the sheath harder
(the force rises; no limit applies to a positive vertical force), so it cannot reach the vertical force
limit: at −3 mm or more the vertical controller follows the surface down until the vertical travel
limit trips. Only the lower surface stepping UP over the sheath puts the cutter onto the dura at once,
with a dura load k_dura·(z₀ − step) for the sheath's deformation z₀ at the onset. The step is
instantaneous, so the load it makes is there before anything can act: a step beyond z₀ + 6.24 N/k_dura
breaches the dura in the step itself, and one below z₀ + 6 N/k_dura never reaches the −6 N limit.
Between them the window is 0.12 mm wide and z₀ depends on what the vertical controller did until the
onset, so the step is sized from the undisturbed run (the same world, identical up to the onset): z₀
from the sheath's contact force c₀ at the onset tick through the sheath's k_c(z)·z, then
step = z₀ − F/k_dura for a dura load F = −6.12 N, halfway between the limit and the damage.

The truth's vertical force is the sheath's contact c₀ itself (``drivers.world.GroundTruth``), so z₀
comes from it directly, in engagement and in milling alike.

And the sensor reads the dura's load plus the cut's component: F + f_v·|F_cut|. While cutting (about
9 N here) that is 0.86–0.99 N above the load, so no step lands the *reading* below −6 N with the load
above −6.24 N. The vertical limit therefore holds for the contact's floor (the reading less 0.3·|F_feed|,
``safety.limits.contact_floor_n``), not the reading: in the coupled world (``coupled``) the load lands
at −6.12 N, the sensor reads about −5.1 N, the floor about −8 N, and ``vertical_force_limit`` latches
in the tick the sample shows it, as in the world without the component (``EXACT_VERTICAL``), where
the reading is the load. The limit must catch it in
the tick its sample (or height) shows it."""

EXACT_VERTICAL = {"cutting": {"vertical_fraction": 0.0}}
"""The world without the cut's vertical component: the sensor's vertical reading is the contact's."""


def sheath_deformation_mm(force_n: float) -> float:
    """The deformation z ≥ 0 at which the default sheath (scenario contract) pushes with ``force_n``."""
    stiffness = PiecewiseLinear(SheathParams().stiffness_n_per_mm)
    low, high = 0.0, 20.0
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if sheath_force_n(mid, stiffness) < force_n else (low, mid)
    return 0.5 * (low + high)


def step_onto_dura_mm(case: Case, tmp_path: Path) -> float:
    """The ``surface_step`` that lands the sheath on the dura with ``case.onto_dura_n`` (see
    SURFACE_STEP_ONTO_DURA_N), from the undisturbed run in the case's world."""
    assert case.onto_dura_n is not None
    # The undisturbed run, ended by an e-stop soon after the onset (it changes nothing before it).
    scenario = write_scenario(tmp_path, [undisturbed_probe(case)], case.tables, name="undisturbed.toml")
    undisturbed = run(case.profile, VREF_MM_S, scenario, controller=case.controller)
    a = undisturbed.arrays
    onset_s = phase_entry_s(undisturbed, case.phase) + case.onset_at_s
    row = int(np.flatnonzero(a["t_s"] >= onset_s - 1e-6)[0])
    contact_n = float(a["true_vertical_n"][row])  # the truth is the sheath's contact (drivers.world)
    z0_mm = sheath_deformation_mm(contact_n)
    return z0_mm - case.onto_dura_n / SheathParams().dura_stiffness_n_per_mm


def undisturbed_probe(case: Case) -> Fault:
    return Fault("estop", case.phase, case.onset_at_s + 0.5)


MATRIX: list[Case] = [
    # No samples: the sample's age grows past the staleness bound (30 ms for the dog) → sensor_stale.
    *everywhere("sensor_dropout", "sensor_stale", STALE),
    # New sequence numbers with the last good values: the frozen-sample check → sensor_stale.
    # In milling too, now that the fault comes while cutting at the set-point (AT_S, after the
    # approach): the frozen reading sits on the set-point, so the feed controller holds its feed and the
    # true force departs from the reading only slowly; the frozen count (2.7 s) comes first (the
    # cross-check follows 0.35 s later, measured: 5.38 N against its 5.35 N tolerance). (When the fault
    # came 1.5 s into milling, during the start's ramp, the controller fed on against a frozen reading
    # below the set-point and the cross-check came first: force_implausible.) A shorter count while
    # cutting is not justified by the cut's own variation: its fluctuation is slow (correlated over
    # 0.3 s), and a live sensor as quiet as the frozen count allows (0.01 N) repeats all six channels 38
    # samples in a row while cutting (measured: dog, 0.1 mm/s, seed 1); see the note under FROZEN.
    # With the truth moving away from the frozen reading the cross-check may come first (first_code).
    *everywhere("sensor_freeze", "sensor_stale", FROZEN),
    # Non-finite channels → sensor_invalid (checked before tare too).
    *everywhere("sensor_nan", "sensor_invalid", IMMEDIATE),
    # Overrange status bit → sensor_invalid.
    *everywhere("sensor_overrange", "sensor_invalid", IMMEDIATE),
    # One −40 N sample on the feed axis, once tared → |feed| > 30 N → feed_force_limit. While the burr
    # turns (engagement, milling) the same sample also puts the sheath's contact floor (safety.limits.
    # contact_floor_n: the reading less 0.3 × the feed, up to 30 N) at ≈ 2 − 9 = −7 N, but only through
    # the cut's margin: the feed is the cause and its code is latched (safety.monitor, margin_only).
    *(
        Case("sensor_spike", phase, code, SameTick("force"), tables=t)
        for phase, code, t in (
            ("insertion", "feed_force_limit", {}),
            ("engagement", "feed_force_limit", {}),
            ("milling", "feed_force_limit", {}),
            ("retraction", "feed_force_limit", SHORT_PATH),
        )
    ),
    # 2 N/s on feed and vertical. Positioning: the tare at the end of positioning absorbs what drifted
    # until then; the tared force then drifts past insertion.contact_limit_n (1.5 N) while descending →
    # insertion_contact, in insertion. Insertion: the same, sooner. Engagement (settling) and milling:
    # the vertical controller holds the drifting measured force at its set-point and so walks the
    # cutter down onto the dura; the cross-check against the arm's force estimate sees the drift when
    # it reaches its tolerance → force_implausible (before that, the travel limit caught it once the
    # cutter was vertical_descent_limit_mm below the insertion depth; see test_faultinj_findings.py).
    # Retraction: not in the matrix — the cutter lifts away from the bone, and 2 N/s reaches no limit
    # before `done` (nothing to protect, and no check looks for a drift).
    Case("sensor_drift", "positioning", "insertion_contact", SameTick("contact"), state="insertion"),
    Case("sensor_drift", "insertion", "insertion_contact", SameTick("contact")),
    Case("sensor_drift", "engagement", "force_implausible", CROSS_CHECK),
    Case("sensor_drift", "milling", "force_implausible", CROSS_CHECK),
    # read_state raises → arm_comm_lost; the arm's fault flag → arm_fault.
    *everywhere("arm_comm_loss", "arm_comm_lost", IMMEDIATE),
    *everywhere("arm_fault", "arm_fault", IMMEDIATE),
    # The arm stops following, no flag: the tracking observer → arm_tracking. Engagement: while raising
    # (while spinning up or settling the arm is commanded almost nothing, so a stuck arm changes
    # nothing a tracking check could see).
    *(
        Case(
            "arm_tracking",
            phase,
            "arm_tracking",
            tracking(*TRACKING_SPEEDS[phase]),
            at_s=RAISING_AT_S if phase == "engagement" else None,
            label="raising" if phase == "engagement" else "",
            tables=SHORT_PATH if phase == "retraction" else {},
        )
        for phase in EVERY_PHASE
    ),
    # The burr stops within STALL_STOP_S while the spindle must run → spindle below speed → spindle_fault.
    Case("spindle_stall", "engagement", "spindle_fault", STALL),
    Case("spindle_stall", "milling", "spindle_fault", STALL),
    # No torque from the start of spin-up: the procedure's spindle_timeout_s → spindle_fault.
    Case("spindle_no_start", "engagement", "spindle_fault", NO_START, at_s=0.0, label="spin_up"),
    # The drive's CiA 402 fault flag → spindle_fault, whatever the phase (the flag is checked always).
    *everywhere("spindle_fault", "spindle_fault", IMMEDIATE),
    # The cutter box stops answering (over CiA 402: its heartbeat stops) → spindle_fault, in any phase.
    *everywhere("cutter_comm_loss", "spindle_fault", IMMEDIATE),
    # The supervisor's foot leaves the pedal while the spindle must run → pedal_released.
    Case("pedal_release", "engagement", "pedal_released", IMMEDIATE),
    Case("pedal_release", "milling", "pedal_released", IMMEDIATE),
    # The console's e-stop → estop (the most severe code).
    *everywhere("estop", "estop", IMMEDIATE),
    # 50 ms of extra compute in one tick: the next tick is 45 ms late → loop_overrun.
    *everywhere("loop_overrun", "loop_overrun", NextTick(DEFAULT_FAULT_MAGNITUDE["loop_overrun"])),
    # The controller raises in engage() / mill() → the loop's catch → controller_error.
    Case("controller_error", "engagement", "controller_error", IMMEDIATE),
    Case("controller_error", "milling", "controller_error", IMMEDIATE),
    # A hard spot beyond the controller's reach → |feed| > 30 N → feed_force_limit. Both controllers.
    *(
        Case(
            "hard_bone",
            "milling",
            "feed_force_limit",
            NoLaterThanForce(),
            magnitude=factor,
            profile=profile,
            label=label,
            controller=controller,
            hint="a retuned controller may absorb this factor or overshoot with it: re-measure the "
            "window of HARD_BONE_DOG / HARD_BONE_GOAT",
        )
        for profile, factor, label in ((DOG, HARD_BONE_DOG, ""), (GOAT, HARD_BONE_GOAT, "goat"))
        for controller in CONTROLLERS
    ),
    # The lower surface steps up over the sheath → the dura → vertical < −6 N → vertical_force_limit.
    *(
        Case(
            "surface_step",
            phase,
            "vertical_force_limit",
            SameTick("force"),
            onto_dura_n=SURFACE_STEP_ONTO_DURA_N,
            controller=controller,
            tables=EXACT_VERTICAL if phase == "milling" else {},
            label="exact_vertical" if phase == "milling" else "",
        )
        for phase in ("engagement", "milling")
        for controller in CONTROLLERS
    ),
    # The coupled world: the cut's vertical component masks 0.87 N of the dura's load from the sensor
    # (SURFACE_STEP_ONTO_DURA_N), but not from the contact floor the limit holds → vertical_force_limit.
    *(
        Case(
            "surface_step",
            "milling",
            "vertical_force_limit",
            SameTick("force"),
            onto_dura_n=SURFACE_STEP_ONTO_DURA_N,
            controller=controller,
            label="coupled",
        )
        for controller in CONTROLLERS
    ),
]


def inject(case: Case, tmp_path: Path) -> Reaction:
    """Set the fault, run the whole procedure, read the reaction back."""
    fault = case.fault
    if case.onto_dura_n is not None:
        fault = replace(fault, magnitude=round(step_onto_dura_mm(case, tmp_path), 4))
    scenario = write_scenario(tmp_path, [fault], case.tables)
    rx = reaction(
        run(case.profile, VREF_MM_S, scenario, controller=case.controller), case.phase, case.onset_at_s
    )
    rx.extras["magnitude"] = fault.magnitude
    return rx


def _measure(case: Case, rx: Reaction) -> None:
    s = rx.summary
    magnitude = rx.extras["magnitude"]
    if magnitude is None:
        magnitude = DEFAULT_FAULT_MAGNITUDE.get(case.kind, "—")
    extra = [part for part in (case.label if case.label == "goat" else "", case.controller) if part]
    MEASURED.append(
        {
            "kind": case.kind + (f" ({', '.join(extra)})" if extra else ""),
            "phase": case.phase,
            # A fault armed by its phase's own entry (at_s 0) acts in the stage that entry began.
            "stage": stage_at(rx.result, rx.onset_s + (PERIOD_S / 2 if case.onset_at_s == 0 else 0.0)),
            "magnitude": magnitude,
            "code": s["faults"][0]["code"] if s["faults"] else "— (none)",
            "state": s["faults"][0]["state"] if s["faults"] else "—",
            "reaction_ticks": rx.reaction_ticks if rx.latch_row is not None else "—",
            "bound": case.bound.describe(),
            "true_min_vertical_n": round(s["true_min_vertical_n"], 2),
            "true_max_abs_feed_n": round(s["true_max_abs_feed_n"], 2),
        }
    )


@pytest.fixture(scope="module", autouse=True)
def matrix_runs(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Compute the selected cases' runs ahead on both cores; afterwards write the measured matrix as
    markdown (into pytest's temp directory, and to $FAULTINJ_REPORT if set)."""

    def runs_of(item: pytest.Item) -> list[RunSpec]:
        case: Case = item.callspec.params["case"]
        if case.onto_dura_n is not None:  # its undisturbed run first; the step's size comes from it
            probe = undisturbed_probe(case)
            return [(case.profile, VREF_MM_S, scenario_text([probe], case.tables), 0, case.controller)]
        return [(case.profile, VREF_MM_S, scenario_text([case.fault], case.tables), 0, case.controller)]

    prefetch_selected(request, tmp_path_factory.mktemp("matrix_scenarios"), runs_of)
    yield
    cancel_pending()
    if not MEASURED:
        return
    text = report_markdown(MEASURED)
    (tmp_path_factory.getbasetemp() / "faultinj_matrix.md").write_text(text)
    target = os.environ.get("FAULTINJ_REPORT")
    if target:
        Path(target).write_text(text)


def latched_state(case: Case, rx: Reaction) -> str:
    """The state the first fault is latched in: the case's, except for a sensor frozen in engagement.
    Engagement's settle hold counts only while the raw vertical force has changed within the last
    ``engagement.settle_s`` (``cranifsm.procedure.engagement_settle``, "a live sensor"): a freeze less
    than settle_s before a hold ends cannot be told from a live sensor that repeats one value for that
    long, so the hold may end and milling begin on the frozen reading; the frozen count (FROZEN_SAMPLES,
    2.7 s) then latches sensor_stale in milling. Whether it does depends on where the freeze falls
    against the hold, not on the safety layer; what must hold is that milling never began later than
    settle_s (+ a tick) after the freeze: a frozen sensor never *starts* a hold."""
    if not (case.kind == "sensor_freeze" and case.phase == "engagement"):
        return case.expected_state
    entered = [
        e.t_s
        for e in rx.result.events
        if e.event == "state_entered" and e.values.get("state") == "milling" and e.t_s <= rx.latch_s
    ]
    if not entered:
        return "engagement"
    assert entered[0] - rx.onset_s <= PROFILE.engagement.settle_s + PERIOD_S + 1e-9, (entered, rx.onset_s)
    return "milling"


def first_code(case: Case, rx: Reaction) -> str:
    """The code the first fault must carry: the case's, except for a frozen sensor whose truth moves.
    A freeze has two detectors: the frozen count (``sensor_stale``, FROZEN_SAMPLES = 2.7 s) and the
    cross-check against the arm's own estimate (``force_implausible``), which sees the freeze as soon as
    the true force departs from the frozen reading by its tolerance. Which one is first depends on what
    the controller does with the frozen reading (engagement keeps raising toward a set-point the frozen
    reading never reaches; milling's start feeds on), not on the safety layer. The cross-check is
    accepted only when it is right: at its latch the truth has departed from the reading on some axis by
    at least the tolerance less the arm's qualified bias (the least departure its window mean can trip
    at)."""
    if case.kind != "sensor_freeze" or rx.first_fault["code"] != "force_implausible":
        return case.code
    assert rx.latch_row is not None
    departure_n = max(
        abs(float(rx.a[f"true_{axis}_n"][rx.latch_row] - rx.a[f"{axis}_n"][rx.latch_row]))
        for axis in ("vertical", "feed")
    )
    assert departure_n >= _CHANNELS.tolerance_n - _CHANNELS.qualification_n, departure_n
    return "force_implausible"


@pytest.mark.parametrize("case", MATRIX, ids=[c.id for c in MATRIX])
def test_fault_is_latched_and_held(case: Case, tmp_path: Path) -> None:
    rx = inject(case, tmp_path)
    _measure(case, rx)
    s = rx.summary

    # (a) the run ends in fault, and the first fault is the expected one
    assert s["final_state"] == "fault", (s["faults"], case.hint)
    code = first_code(case, rx)
    assert rx.first_fault["code"] == code, (s["faults"], case.hint)

    # (b) the reaction tick
    assert rx.latch_row is not None and rx.latch_row >= rx.onset_row, "latched before the onset"
    case.bound.check(rx)

    # (c) from the latch on: the code's reaction (safety.reaction), then hold; spindle off, its speed
    # decaying. The gate lets a motion through only while a relieve runs, never in the latch tick.
    assert (rx.after_latch("state") == FAULT_STATE).all()
    reactions = s["reactions"]
    assert reactions and reactions[0]["code"] == code
    assert reactions[0]["reaction"] == REACTIONS[FaultCode(code)].value, reactions
    t_after = rx.after_latch("t_s")
    relieving = np.zeros(t_after.size, dtype=bool)
    if reactions[0]["started_s"] is not None:
        ended_s = reactions[0]["ended_s"] if reactions[0]["ended_s"] is not None else math.inf
        relieving = (t_after >= reactions[0]["started_s"] - 1e-9) & (t_after < ended_s - 1e-9)
    assert not relieving[0], "the latch tick's write is a hold (the feed stops first)"
    held = rx.after_latch("motion_held") == 1.0
    assert (held | relieving).all(), "the gate let a motion through after the latch outside a relieve"
    assert (rx.after_latch("spindle_enabled") == 0.0).all(), "the spindle was commanded on after the latch"
    if case.kind != "cutter_comm_loss":  # a box that does not answer reports no speed (NaN, unknown)
        assert spindle_decays(rx.after_latch("spindle_rpm")), rx.after_latch("spindle_rpm")[:5]

    # (d) the true forces over the whole run
    assert s["dura_breach"] is False, (
        f"true vertical min {s['true_min_vertical_n']} N < {DURA_DAMAGE_FORCE_N}"
    )
    assert true_force_violations(rx.a, s) == [], case.hint

    if case.onto_dura_n is not None:
        # The sizing's physics: the step lands the dura's load where it was sized (within a tick's
        # motion and the cut's change: 0.05 N of the 0.24 N window). The world applies the step in its
        # step from the onset tick on, so the next tick's truth is the landing.
        landed_n = float(rx.a["true_vertical_n"][rx.onset_row + 1])
        assert landed_n == pytest.approx(case.onto_dura_n, abs=0.05), landed_n

    if case.kind == "hard_bone":
        # The stopping margin and the back-off keep the true force within the limit itself.
        assert s["true_max_abs_feed_n"] <= FEED_FORCE_LIMIT_N, s["true_max_abs_feed_n"]

    # (e) the summary's fault entry
    assert rx.first_fault["state"] == latched_state(case, rx)
    assert rx.first_fault["t_s"] >= rx.onset_s - 1e-6
    assert rx.first_fault["t_s"] == pytest.approx(rx.latch_s, abs=1e-6)
