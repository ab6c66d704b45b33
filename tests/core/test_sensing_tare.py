"""The software tare: the mean of samples at rest, refused when they are not at rest."""

from __future__ import annotations

import math

import pytest

from cranifsm.loop.sensing import TARE_SPREAD_LIMIT_N, ForceTare


def add(tare: ForceTare, fx_n: float, fz_n: float) -> None:
    """One sample of a sensor whose axes are the path frame's (sensor x feed, z vertical)."""
    tare.add((fx_n, 0.0, fz_n), fx_n, fz_n)


def test_a_quiet_tare_takes_the_mean() -> None:
    tare = ForceTare()
    tare.begin(4)
    for fx, fz in ((0.1, 2.0), (0.2, 2.1), (0.1, 2.0), (0.2, 1.9)):
        assert not tare.done
        add(tare, fx, fz)
    assert tare.done and not tare.active and tare.rejected is None
    assert tare.offset_n == pytest.approx((0.15, 0.0, 2.0))


@pytest.mark.parametrize("axis", ["fx", "fz"])
def test_a_spike_during_the_tare_refuses_it(axis: str) -> None:
    tare = ForceTare()
    tare.begin(3)
    spike = TARE_SPREAD_LIMIT_N + 0.01
    add(tare, 0.0, 0.0)
    add(tare, spike, 0.0) if axis == "fx" else add(tare, 0.0, spike)
    add(tare, 0.0, 0.0)
    assert not tare.done and not tare.active
    assert tare.rejected is not None and "not at rest" in tare.rejected
    assert tare.offset_n == (0.0, 0.0, 0.0)  # nothing from the refused samples


def test_a_spread_at_the_limit_is_accepted_and_a_new_tare_clears_a_refusal() -> None:
    tare = ForceTare()
    tare.begin(2)
    add(tare, 0.0, 0.0)
    add(tare, 10.0, 0.0)
    assert tare.rejected is not None
    tare.begin(2)
    assert tare.rejected is None
    add(tare, 1.0, 0.0)
    add(tare, 1.0 + TARE_SPREAD_LIMIT_N, 0.0)
    assert tare.done and tare.offset_n[0] == pytest.approx(1.0 + TARE_SPREAD_LIMIT_N / 2)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("axis", ["fx", "fz"])
def test_a_non_finite_sample_is_skipped_not_averaged(axis: str, bad: float) -> None:
    """A NaN or infinite sample neither counts towards the tare nor reaches its mean."""
    tare = ForceTare()
    tare.begin(2)
    add(tare, 0.1, 2.0)
    add(tare, bad, 2.0) if axis == "fx" else add(tare, 0.1, bad)
    assert tare.active and not tare.done
    add(tare, 0.2, 2.2)
    assert tare.done and tare.rejected is None
    assert tare.offset_n == pytest.approx((0.15, 0.0, 2.1))


def test_the_tare_count_changes_exactly_when_the_offset_does() -> None:
    """``tares`` tells the sensing stage a new offset holds (it re-computes a sample read again and re-tares
    the drift observer on it); a refused tare leaves the offset and the count alone."""
    tare = ForceTare()
    assert tare.tares == 0
    tare.begin(2)
    add(tare, 0.1, 2.0)
    add(tare, 0.1, 2.0)
    assert tare.tares == 1
    tare.begin(2)
    add(tare, 0.0, 0.0)
    add(tare, 10.0, 0.0)  # refused
    assert tare.tares == 1 and tare.offset_n == pytest.approx((0.1, 0.0, 2.0))
    tare.begin(2)
    add(tare, 0.3, 1.0)
    add(tare, 0.3, 1.0)
    assert tare.tares == 2 and tare.offset_n == pytest.approx((0.3, 0.0, 1.0))
