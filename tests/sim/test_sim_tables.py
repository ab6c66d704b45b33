"""Piecewise tables: interpolation between rows, exact rows, clamped ends, step functions."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.sim.tables import PiecewiseConstant, PiecewiseLinear

SHEATH = PiecewiseLinear([(0.0, 2.0), (1.5, 5.0)])
THREE_ROWS = PiecewiseLinear([(0.0, 2.0), (1.0, 4.0), (2.0, 5.0)])


def test_linear_between_rows() -> None:
    # Halfway between (0, 2) and (1.5, 5): 3.5; a third of the way: 3.0.
    assert SHEATH(0.75) == pytest.approx(3.5)
    assert SHEATH(0.5) == pytest.approx(3.0)
    # Second segment of a three-row table: halfway between (1, 4) and (2, 5).
    assert THREE_ROWS(1.5) == pytest.approx(4.5)


def test_linear_at_rows() -> None:
    assert SHEATH(0.0) == 2.0
    assert SHEATH(1.5) == 5.0
    assert THREE_ROWS(1.0) == 4.0


def test_linear_clamped_ends() -> None:
    assert SHEATH(-3.0) == 2.0
    assert SHEATH(10.0) == 5.0


def test_single_point_is_constant() -> None:
    table = PiecewiseLinear([(2.0, 7.0)])
    assert table(-1.0) == table(2.0) == table(9.0) == 7.0


def test_bad_tables_are_refused() -> None:
    with pytest.raises(ValueError):
        PiecewiseLinear([])
    with pytest.raises(ValueError):
        PiecewiseLinear([(1.0, 0.0), (1.0, 2.0)])
    with pytest.raises(ValueError, match=r"interval \[2.0, 1.0\) must end after it starts"):
        PiecewiseConstant([(2.0, 1.0, 3.0)])
    with pytest.raises(ValueError, match="must end after it starts"):
        PiecewiseConstant([(2.0, 2.0, 3.0)])  # empty: a hard spot of no length is a typo, not a spot


def test_step_function_half_open_and_overlapping() -> None:
    hard = PiecewiseConstant([(2.0, 2.6, 1.5), (2.4, 3.0, 2.0)])
    assert hard(1.99) == 1.0
    assert hard(2.0) == 1.5  # start included
    assert hard(2.5) == pytest.approx(3.0)  # overlap: 1.5 × 2.0
    assert hard(2.6) == 2.0  # end of the first excluded
    assert hard(3.0) == 1.0
    assert PiecewiseConstant([])(5.0) == 1.0


@given(st.floats(min_value=-100.0, max_value=100.0, allow_nan=False))
def test_linear_stays_within_its_values(x: float) -> None:
    assert 2.0 <= THREE_ROWS(x) <= 5.0
