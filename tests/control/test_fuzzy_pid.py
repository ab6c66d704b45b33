"""The fuzzy PID (cranifsm.control.fuzzy_pid): Table I, eqs. (13)–(15), hand-worked.

Memberships are Gaussians of σ = 1/(2√(2 ln 2)) on the centres −2…2, so μ(x) = 2^(−4·d²) for the
distance d to a centre: d = ½ → ½, d = 1 → 1/16, d = 3/2 → 2⁻⁹, d = 2 → 2⁻¹⁶, d = 5/2 → 2⁻²⁵.
"""

from __future__ import annotations

import math

import pytest

from cranifsm.control.fuzzy_pid import (
    LABELS,
    MEMBERSHIP_SIGMA,
    RULES,
    TABLE_I,
    FuzzyPid,
    FuzzyPidParameters,
    GainIncrements,
    UniverseScaling,
    _parse_table,
    dynamic_gains,
    infer,
    membership,
    nearest_label,
    rule,
)
from cranifsm.control.pid import PidGains

HAND = 2e-4
"""The hand sums below keep every term above 2⁻²⁰ of the total; what they drop is below 1e−5."""


# --------------------------------------------------------------------------- Table I transcription
@pytest.mark.parametrize(
    ("error", "change", "expected"),
    [
        # Spot checks typed from the paper's Table I (row F_total_e, column ΔF_total_e).
        ("NB", "NB", ("PB", "NB", "NS")),
        ("NB", "ZO", ("PB", "NS", "NB")),
        ("NB", "PB", ("ZO", "ZO", "NS")),
        ("NS", "NB", ("PB", "ZO", "NS")),
        ("NS", "PS", ("ZO", "ZO", "NS")),
        ("NS", "PB", ("PS", "PS", "NS")),
        ("ZO", "NB", ("NB", "NS", "ZO")),
        ("ZO", "NS", ("PS", "NS", "NS")),
        ("ZO", "ZO", ("ZO", "ZO", "NS")),
        ("ZO", "PB", ("NS", "PB", "NS")),
        ("PS", "NS", ("ZO", "ZO", "ZO")),
        ("PS", "PS", ("NB", "PS", "ZO")),
        ("PB", "NB", ("ZO", "ZO", "PS")),
        ("PB", "ZO", ("NB", "NB", "PS")),
        ("PB", "PS", ("NB", "PS", "PB")),
        ("PB", "PB", ("NB", "PB", "PS")),
    ],
)
def test_table_i_cells(error: str, change: str, expected: tuple[str, str, str]) -> None:
    assert rule(error, change) == expected


def test_table_i_shape() -> None:
    assert LABELS == ("NB", "NS", "ZO", "PS", "PB")
    assert len(TABLE_I) == 5 and all(len(row) == 5 for row in TABLE_I)
    assert len(RULES) == 5 and all(len(row) == 5 for row in RULES)
    # The paper's Δk_d column is ZO for the whole PS row and PS/PB for the whole PB row.
    assert [cell[2] for cell in RULES[3]] == ["ZO"] * 5
    assert [cell[2] for cell in RULES[4]] == ["PS", "PS", "PS", "PB", "PS"]


# --------------------------------------------------------------------------- membership, eq. (14)
def test_membership_width() -> None:
    assert math.isclose(MEMBERSHIP_SIGMA, 0.42466, abs_tol=1e-5)
    assert membership(0.0, "ZO") == pytest.approx(1.0, abs=1e-15)
    assert membership(0.5, "ZO") == pytest.approx(0.5, abs=1e-15)  # neighbours cross at ½
    assert membership(0.5, "PS") == pytest.approx(0.5, abs=1e-15)
    assert membership(-1.0, "ZO") == pytest.approx(1 / 16, abs=1e-15)
    assert membership(2.0, "ZO") == pytest.approx(2.0**-16, abs=1e-18)


def test_eq14_scaling_factor() -> None:
    # k = 4/(e_H − e_L): [−4, 4] N → 0.5 per N; [−0.5, 0.5] N → 4 per N.
    assert UniverseScaling(-4.0, 4.0).factor == 0.5
    assert UniverseScaling(-0.5, 0.5).factor == 4.0
    s = UniverseScaling(-4.0, 4.0)
    assert s.to_universe(1.0) == 0.5
    assert s.to_universe(-3.0) == -1.5
    assert s.to_universe(4.0) == 2.0
    # Inputs beyond the range are clamped to the universe [−2, 2].
    assert s.to_universe(10.0) == 2.0
    assert s.to_universe(-100.0) == -2.0


def test_eq14_lopsided_range_maps_its_ends_onto_the_universe() -> None:
    s = UniverseScaling(0.0, 8.0)  # k = 0.5; x = 0.5·(e − 4)
    assert s.factor == 0.5
    assert s.to_universe(0.0) == -2.0
    assert s.to_universe(4.0) == 0.0
    assert s.to_universe(8.0) == 2.0


def test_empty_range_is_rejected() -> None:
    with pytest.raises(ValueError):
        UniverseScaling(1.0, 1.0)


# --------------------------------------------------------------------------- inference
def test_label_centre_nb_pb_gives_zo_zo_ns() -> None:
    """E = NB (−2), ΔE = PB (+2). Memberships: E: NB 1, NS 1/16, ZO 2⁻¹⁶; ΔE: PB 1, PS 1/16, ZO 2⁻¹⁶.

    Total weight W = (1 + 1/16 + 2⁻¹⁶ + …)² = 1.0625153² = 1.128939.
    Rules with weight ≥ 2⁻¹⁶ (w: cell): 1: (NB,PB) ZO/ZO/NS; 1/16: (NB,PS) PB/NS/NB; 1/16: (NS,PB)
    PS/PS/NS; 1/256: (NS,PS) ZO/ZO/NS; 2⁻¹⁶: (NB,ZO) PB/NS/NB; 2⁻¹⁶: (ZO,PB) NS/PB/NS.
      Δk_p = (2/16 + 1/16 + 2·2⁻¹⁶ − 2⁻¹⁶)/W = 0.1875153/1.128939 = 0.16610   → ZO
      Δk_i = (−1/16 + 1/16 − 2⁻¹⁶ + 2·2⁻¹⁶)/W = 1.53e−5/1.128939 = 1.35e−5   → ZO
      Δk_d = (−1 − 2/16 − 1/16 − 1/256 − 2·2⁻¹⁶ − 2⁻¹⁶)/W = −1.191452/1.128939 = −1.05537 → NS
    """
    out = infer(-2.0, 2.0)
    assert out.kp == pytest.approx(0.16610, abs=HAND)
    assert out.ki == pytest.approx(0.0000135, abs=HAND)
    assert out.kd == pytest.approx(-1.05537, abs=HAND)
    assert (nearest_label(out.kp), nearest_label(out.ki), nearest_label(out.kd)) == ("ZO", "ZO", "NS")


def test_between_labels() -> None:
    """E = 0.5 (half-way ZO–PS), ΔE = 0 (ZO).

    E: ZO ½, PS ½, NS 2⁻⁹, PB 2⁻⁹, NB 2⁻²⁵; ΔE: ZO 1, NS 1/16, PS 1/16, NB 2⁻¹⁶, PB 2⁻¹⁶.
    W = (1 + 2·2⁻⁹)·(1 + 2/16 + 2·2⁻¹⁶) = 1.0039063·1.1250305 = 1.129425.
    Row sums Σ_j μ(ΔE_j)·c (ZO column weight 1, NS/PS columns 1/16, NB/PB columns 2⁻¹⁶):
      Δk_p: ZO row 0 + (1 − 1)/16 + (−2 − 1)·2⁻¹⁶ = −3·2⁻¹⁶;   PS row −1 + (0 − 2)/16 + (1 − 2)·2⁻¹⁶;
            NS row 1 + (2 + 0)/16;   PB row −2 + (−1 − 2)/16
            Σ = ½(−3·2⁻¹⁶) + ½(−1.125 − 2⁻¹⁶) + 2⁻⁹(1.125) + 2⁻⁹(−2.1875) = −0.564606
            Δk_p = −0.564606/1.129425 = −0.49991
      Δk_i: ZO row 0 + (−1 + 1)/16 + (−1 + 2)·2⁻¹⁶;   PS row 1 + (0 + 1)/16 + (−1 + 2)·2⁻¹⁶;
            NS row −1 + (−1 + 0)/16;   PB row −2 + (1 + 1)/16
            Σ = ½·2⁻¹⁶ + ½(1.0625 + 2⁻¹⁶) + 2⁻⁹(−1.0625) + 2⁻⁹(−1.875) = 0.525528
            Δk_i = 0.525528/1.129425 = 0.46531
      Δk_d: ZO row −1 + (−1 − 1)/16 + (0 − 1)·2⁻¹⁶;   PS row 0;
            NS row −2 + (−2 − 1)/16;   PB row 1 + (1 + 2)/16
            Σ = ½(−1.125 − 2⁻¹⁶) + 2⁻⁹(−2.1875) + 2⁻⁹(1.1875) = −0.564461
            Δk_d = −0.564461/1.129425 = −0.49978
    """
    out = infer(0.5, 0.0)
    assert out.kp == pytest.approx(-0.49991, abs=HAND)
    assert out.ki == pytest.approx(0.46531, abs=HAND)
    assert out.kd == pytest.approx(-0.49978, abs=HAND)


def test_inputs_are_clamped_to_the_universe() -> None:
    assert infer(-7.0, 9.0) == infer(-2.0, 2.0)


def test_nearest_label() -> None:
    assert nearest_label(-1.05) == "NS"
    assert nearest_label(0.3) == "ZO"
    assert nearest_label(1.7) == "PB"
    assert nearest_label(-5.0) == "NB"


# --------------------------------------------------------------------------- eq. (15) and the inner PID
def test_dynamic_gains_eq15_floor_at_zero() -> None:
    initial = PidGains(kp=0.8, ki_per_s=0.3, kd_s=0.2)
    g = dynamic_gains(initial, GainIncrements(kp=0.1, ki=-0.05, kd=-0.5))
    assert (g.kp, g.ki_per_s, g.kd_s) == pytest.approx((0.9, 0.25, 0.0), abs=1e-15)


def fuzzy_pid(kd_initial: float = 0.0) -> FuzzyPid:
    params = FuzzyPidParameters(
        initial_gains=PidGains(kp=1.0, ki_per_s=0.5, kd_s=kd_initial),
        error_range_n=(-2.0, 2.0),  # k = 1 per N
        error_change_range_n=(-0.5, 0.5),  # k = 4 per N per tick
        delta_kp_per_unit=0.1,
        delta_ki_per_s_per_unit=0.2,
        delta_kd_s_per_unit=0.05,
    )
    return FuzzyPid(params, output_scale_mm_s=1.0, output_min_mm_s=-2.0, output_max_mm_s=2.0)


def test_fuzzy_pid_schedules_its_gains_from_the_total_error() -> None:
    pid = fuzzy_pid()
    # Update 1: F_total_e = −3 N → clamped to NB; ΔF_total_e = 0 (first update) → ZO.
    pid.update(0.0, 2.0, 2.5, -3.0)
    # Update 2: F_total_e = −2 N → −2 = NB; ΔF_total_e = −2 − (−3) = +1 N → 4 → clamped to PB.
    # Increments (universe, from the test above): (0.16610, 1.35e−5, −1.05537), scaled by
    # (0.1, 0.2, 0.05): Δk_p = 0.016610, Δk_i = 2.7e−6 /s, Δk_d = −0.052769 s → k_d floored at 0.
    out = pid.update(0.005, 2.0, 2.5, -2.0)
    assert pid.increments.kp == pytest.approx(0.016610, abs=HAND * 0.1)
    assert pid.increments.kd == pytest.approx(-0.052769, abs=HAND * 0.05)
    assert pid.gains.kp == pytest.approx(1.016610, abs=HAND * 0.1)
    assert pid.gains.kd_s == 0.0
    # Inner PID (relative error ê = (2 − 2.5)/2 = −0.25, scale 1 mm/s; measurement constant → no D):
    #   P = 1.016610·(−0.25) = −0.254153; I = (0.5 + Δk_i)·(−0.25)·0.005 = −0.000625.
    assert out == pytest.approx(-0.254153 - 0.000625, abs=1e-4 * 0.25)


def test_restart_change_makes_the_next_change_zero() -> None:
    a, b = fuzzy_pid(), fuzzy_pid()
    a.update(0.0, 2.0, 2.0, -3.0)
    a.restart_change()
    a.update(0.005, 2.0, 2.0, -2.0)
    b.update(0.0, 2.0, 2.0, -3.0)
    b.update(0.005, 2.0, 2.0, -2.0)
    # a: ΔE = 0 → ZO column; b: ΔE = PB column: (NB, ZO) is PB for Δk_p, (NB, PB) is ZO.
    assert a.increments.kp > 0.1
    assert b.increments.kp < 0.02
    assert a.increments.kp == pytest.approx(0.1 * infer(-2.0, 0.0).kp, abs=1e-12)


def test_non_finite_total_error_is_rejected() -> None:
    pid = fuzzy_pid()
    with pytest.raises(ValueError):
        pid.update(0.0, 2.0, 2.0, math.nan)


@pytest.mark.parametrize(
    ("table", "says"),
    [
        ([row[:4] for row in TABLE_I], "a Table I row needs five cells"),
        (TABLE_I[:4], "Table I needs five rows"),
        ([("PB/NB/NS", "PB/XX/NS", *TABLE_I[0][2:]), *TABLE_I[1:]], "unknown fuzzy label 'XX'"),
    ],
)
def test_a_mistyped_table_i_is_refused_when_parsed(table: list[tuple[str, ...]], says: str) -> None:
    # Table I is a constant parsed at import: an edit that breaks its shape or labels must not load.
    with pytest.raises(ValueError, match=says):
        _parse_table(table)


@pytest.mark.parametrize("name", ["delta_kp_per_unit", "delta_ki_per_s_per_unit", "delta_kd_s_per_unit"])
@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_gain_increments_per_unit_must_be_finite_and_non_negative(name: str, value: float) -> None:
    fields = {"delta_kp_per_unit": 0.1, "delta_ki_per_s_per_unit": 0.2, "delta_kd_s_per_unit": 0.05}
    fields[name] = value
    with pytest.raises(ValueError, match=name):
        FuzzyPidParameters(
            initial_gains=PidGains(kp=1.0, ki_per_s=0.5, kd_s=0.0),
            error_range_n=(-2.0, 2.0),
            error_change_range_n=(-0.5, 0.5),
            **fields,
        )
    fields[name] = 0.0  # zero switches that gain's scheduling off: allowed
    FuzzyPidParameters(
        initial_gains=PidGains(kp=1.0, ki_per_s=0.5, kd_s=0.0),
        error_range_n=(-2.0, 2.0),
        error_change_range_n=(-0.5, 0.5),
        **fields,
    )
