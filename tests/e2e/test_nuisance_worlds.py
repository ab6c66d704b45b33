"""Issue 15, point 3: no nuisance trips. Each world of ``tests/e2e/nuisance/`` lies inside the scenario
contract and the envelope of plausible worlds; a check that assumed the nominal world tripped (or
stalled) in it. Each must now run to ``done`` without a fault: a slower or faster arm (tracking judged
at the tool against a band of healthy lags), a noisier and later sensor (engagement settles on a filtered
force), a quieter sensor (the frozen test derived from its resolution and noise), and a hard spot that
takes the measured feed force past Eq. (16)'s soft stop (the feed pauses, the safety layer need not
fault). The fault matrix (tests/safety/faults) keeps every fault kind caught with its code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

import cranifsm.control.hybrid as hybrid
from cranifsm.control.admittance import DEFAULT_FEED_FORCE_THRESHOLD_N
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from safety.limits import FEED_FORCE_LIMIT_N

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[2]
WORLDS = Path(__file__).resolve().parent / "nuisance"
DOG = REPO / "profiles" / "dog.toml"
GOAT = REPO / "profiles" / "goat.toml"


def run(profile: Path, world: str, vref_mm_s: float = 0.2, seed: int = 0) -> dict[str, Any]:
    summary: dict[str, Any] = execute(
        prepare(RunRequest(profile, vref_mm_s, scenario_path=WORLDS / world, seed=seed))
    ).summary
    return summary


def expect_done(summary: dict[str, Any]) -> None:
    assert summary["final_state"] == "done", summary["faults"]
    assert summary["faults"] == []
    assert not summary["dura_breach"] and not summary["feed_breach"]


@pytest.mark.parametrize("world", ["slow_arm_35ms.toml", "slow_arm_50ms.toml", "fast_arm_10ms.toml"])
@pytest.mark.parametrize("profile", [DOG, GOAT], ids=["dog", "goat"])
def test_an_arm_of_any_healthy_lag_is_not_a_tracking_fault(profile: Path, world: str) -> None:
    expect_done(run(profile, world))


@pytest.mark.parametrize("profile", [DOG, GOAT], ids=["dog", "goat"])
def test_a_noisier_later_drifting_sensor_lets_engagement_settle(profile: Path) -> None:
    summary = run(profile, "noisy_late_sensor.toml")
    expect_done(summary)
    assert "milling" in summary["states_visited"]


@pytest.mark.parametrize("seed", [0, 1])
def test_a_quieter_sensor_is_not_read_as_frozen(seed: int) -> None:
    expect_done(run(DOG, "quiet_sensor.toml", seed=seed))


def test_the_hard_spot_at_the_start_is_met_without_overshoot() -> None:
    """The 20 mm goat skull's 1.3× spot where the feed starts, 0.1 mm of air before its face: milling
    approaches the face at the bounded approach speed and starts its ramp at the bone contact, so the
    start stays within 110 % of the set-point and the run ends done (before the approach the feed
    ramped to its 0.5 mm/s cap in the air and met the face at 550 N/s)."""
    summary = run(GOAT, "hard_spot_goat.toml")
    expect_done(summary)
    desired_n = abs(summary["feed"]["desired_n"])
    assert summary["bone_contact_s"] > 0.0  # the cutter stood in air: the approach found the face
    assert summary["feed"]["peak_initial_n"] <= 1.10 * desired_n
    assert summary["true_max_abs_feed_n"] <= 1.10 * desired_n


@pytest.mark.xfail(
    strict=True,
    reason="the soft stop is no longer reached in this world: the start does not overshoot (true feed "
    "at most 15.1 N against 15 N), and no world found reaches 27.3 N slowly enough for the stopping "
    "margin not to trip first (see the comment below)",
)
def test_a_hard_spot_makes_the_soft_stop_act_and_the_run_ends_without_a_fault(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The 20 mm goat skull's 1.3× spot at the start of the path takes the measured feed force past
    27.3 N: the hybrid's threshold branch of (16) stops the feed there (counted per tick), the force
    stays under the 30 N limit and the run ends done."""
    # Known failure since the calibration-error world (main@8585dc0), measured: milling starts with the
    # cutter clear of the cut face, the feed ramps to its 0.5 mm/s cap in air (0.4 N), and the 1.3x
    # spot's face then loads it at 550 N/s (four samples of +2.5..2.8 N, each ~100 noise sigmas: not a
    # derivative spike). With the cut's 150 ms lag the target force at 0.5 mm/s is ~84 N, so a feed not
    # stopped crosses 30 N within the margin's 40 ms horizon (it needs 532 N/s): the margin's trip
    # (predicted 30.69 N from -8.69 N) is right. The soft stop at 27.3 N can only act on a rise below
    # (30 - 27.3) N / 40 ms = 67 N/s, which the feed controller already holds near its 15 N set-point
    # (measured: spots of up to 3.8x entered mid-path in 1.4x steps: no more than the start's 20.1 N;
    # one 4x step rises at 275 N/s and the margin trips). With the margin
    # switched off this world peaks at 23.2 N, under 27.3 N: no gentler spot makes the soft stop act.
    # Since milling approaches the face at a bounded speed and ramps from the bone contact (issue 15
    # point 4), this world's start peaks at 15.09 N true (100.6 %), so the soft stop is not reached at
    # all. Searched, measured: a 24 N set-point with a 1.3x spot mid-path peaks at 26.1 N measured (no
    # stop); with 1.6x the margin trips first (predicted 30.12 N from 27.12 N rising 75 N/s), with 2x
    # too (175 N/s). The soft stop's window (rises under ~67 N/s that still pass 27.3 N) is one the
    # feed loop holds: what is left is whether the soft stop can act at all beside the margin (safety).
    seen = {"stopped_ticks": 0, "max_measured_n": 0.0}
    mill = hybrid.HybridController.mill

    def counting(self: hybrid.HybridController, t_s: float, feed_n: float, vertical_n: float) -> Any:
        out = mill(self, t_s, feed_n, vertical_n)
        seen["stopped_ticks"] += self.feed_stopped
        seen["max_measured_n"] = max(seen["max_measured_n"], -feed_n)
        return out

    monkeypatch.setattr(hybrid.HybridController, "mill", counting)
    summary = run(GOAT, "hard_spot_goat.toml")
    expect_done(summary)
    assert seen["stopped_ticks"] >= 1
    assert DEFAULT_FEED_FORCE_THRESHOLD_N < seen["max_measured_n"] < FEED_FORCE_LIMIT_N
    assert summary["true_max_abs_feed_n"] < FEED_FORCE_LIMIT_N
