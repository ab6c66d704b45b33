"""Fuzzy PID: a PID whose gains a two-input fuzzy rule base adjusts every tick, paper eqs. (13)–(15).

Inputs (section III-B): the total force error E = F_total_e = F_feed_e + F_vertical_e (N) and its change
ΔE = ΔF_total_e. The paper takes ΔE between two adjacent samples, E(k) − E(k−1) (N per sampling
interval), which is what this class does by default (``change_window_s`` None). Given a period and a
change window (the hybrid passes ``cranifsm.control.discrete.CHANGE_WINDOW_S``, 5 ms), ΔE is the change
over the last n = round(window / T) ticks, rescaled to exactly the window: ΔE = (E(k) − E(k−n))·window /
(n·T), in N per window. At 200 Hz (n = 1, window = T) that is the paper's adjacent-sample change, bit
for bit; at 1 kHz it is the change over 5 samples, so the input range (N per 5 ms) and the share of it
one quantisation step takes mean the same at both rates (see ``cranifsm.control.discrete``). Output: the
gain increments (Δk_p, Δk_i, Δk_d) of Table I, added to the initial gains, eq. (15), of an inner PID
(:class:`cranifsm.control.pid.Pid`) on the vertical force whose output is the cutter's vertical
velocity (mm/s, up positive; integrated over a tick it is the vertical displacement increment
Δl_vertical).

1. Scaling, eq. (14): an input with range [e_L, e_H] is mapped onto the universe [−2, 2] of eq. (13) by
   the factor k = 4/(e_H − e_L): x = k·(e − (e_L + e_H)/2), then clamped to [−2, 2]. For a symmetric
   range (e_L = −e_H) this is x = k·e, the paper's form; the offset only matters for a lopsided range.
2. Fuzzification: five Gaussian membership functions centred on the labels NB, NS, ZO, PS, PB at
   −2, −1, 0, 1, 2 (the integers of eq. 13), all with the same width σ = 1/(2·√(2·ln 2)) ≈ 0.4247, the
   width whose full width at half maximum is the label spacing: neighbouring labels cross at membership
   ½, every point of the universe belongs to some label at ≥ ½, and μ(x) = 2^(−4·(x − c)²), which makes
   hand calculation easy (distance ½ → ½, distance 1 → 1/16, distance 2 → 2⁻¹⁶).
3. Inference: product, w_ij = μ_i(E)·μ_j(ΔE) for the 25 rules (i, j) of Table I.
4. Defuzzification: weighted average of singleton outputs at the label centres,
   Δk = s · Σ w_ij·c_ij / Σ w_ij, with c_ij ∈ {−2, …, 2} the centre of the rule's output label and s the
   gain's output scale (gain units per universe unit). So Δk ∈ [−2s, 2s]; at a label centre the rule
   there dominates but its neighbours still contribute (their weight is 1/16 each way).
5. Gains, eq. (15): k_dynamic = k_initial + Δk, floored at 0 (the PID's gains are non-negative).

Pure: time and inputs in, output out; no I/O, no clock reads.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from cranifsm.control.discrete import window_ticks
from cranifsm.control.pid import DEFAULT_INTEGRAL_LIMIT, DERIVATIVE_FILTER_TIME_CONSTANT_S, Pid, PidGains

LABELS: tuple[str, ...] = ("NB", "NS", "ZO", "PS", "PB")
"""The fuzzy labels in universe order."""

LABEL_CENTRES: dict[str, float] = {"NB": -2.0, "NS": -1.0, "ZO": 0.0, "PS": 1.0, "PB": 2.0}
"""Each label's centre in the universe [−2, 2] of eq. (13)."""

UNIVERSE_MIN = -2.0
UNIVERSE_MAX = 2.0
UNIVERSE_SPAN = UNIVERSE_MAX - UNIVERSE_MIN
"""4, the numerator of eq. (14)."""

MEMBERSHIP_SIGMA = 1.0 / (2.0 * math.sqrt(2.0 * math.log(2.0)))
"""Width of every Gaussian membership function (universe units): full width at half maximum = 1, the
spacing of the labels."""

TABLE_I: tuple[tuple[str, ...], ...] = (
    # ΔF_total_e:  NB          NS          ZO          PS          PB          # F_total_e
    ("PB/NB/NS", "PB/NB/ZO", "PB/NS/NB", "PB/NS/NB", "ZO/ZO/NS"),  # NB
    ("PB/ZO/NS", "PB/NS/NB", "PS/NS/NB", "ZO/ZO/NS", "PS/PS/NS"),  # NS
    ("NB/NS/ZO", "PS/NS/NS", "ZO/ZO/NS", "NS/PS/NS", "NS/PB/NS"),  # ZO
    ("PS/NS/ZO", "ZO/ZO/ZO", "NS/PS/ZO", "NB/PS/ZO", "NB/PB/ZO"),  # PS
    ("ZO/ZO/PS", "NS/PS/PS", "NB/NB/PS", "NB/PS/PB", "NB/PB/PS"),  # PB
)
"""Paper Table I, Δk_p/Δk_i/Δk_d, transcribed cell by cell: row = F_total_e, column = ΔF_total_e, both
in the order NB, NS, ZO, PS, PB."""


def _parse_table(table: Sequence[Sequence[str]]) -> tuple[tuple[tuple[str, str, str], ...], ...]:
    rows = []
    for row in table:
        cells = []
        for cell in row:
            kp, ki, kd = cell.split("/")
            for label in (kp, ki, kd):
                if label not in LABEL_CENTRES:
                    raise ValueError(f"unknown fuzzy label {label!r} in {cell!r}")
            cells.append((kp, ki, kd))
        if len(cells) != len(LABELS):
            raise ValueError("a Table I row needs five cells")
        rows.append(tuple(cells))
    if len(rows) != len(LABELS):
        raise ValueError("Table I needs five rows")
    return tuple(rows)


RULES: tuple[tuple[tuple[str, str, str], ...], ...] = _parse_table(TABLE_I)
"""Table I as label triples: ``RULES[i][j]`` = (Δk_p, Δk_i, Δk_d) labels for E = LABELS[i], ΔE = LABELS[j]."""


def rule(error_label: str, change_label: str) -> tuple[str, str, str]:
    """Table I's (Δk_p, Δk_i, Δk_d) labels for F_total_e = ``error_label``, ΔF_total_e = ``change_label``."""
    return RULES[LABELS.index(error_label)][LABELS.index(change_label)]


def membership(x: float, label: str) -> float:
    """Gaussian membership of universe value ``x`` in ``label``: exp(−(x − c)²/(2σ²)) = 2^(−4(x − c)²)."""
    d = x - LABEL_CENTRES[label]
    return math.exp(-(d * d) / (2.0 * MEMBERSHIP_SIGMA * MEMBERSHIP_SIGMA))


def nearest_label(x: float) -> str:
    """The label whose centre is nearest to ``x`` (ties toward ZO), for reading a crisp output back."""
    clamped = min(max(x, UNIVERSE_MIN), UNIVERSE_MAX)
    return min(LABELS, key=lambda lab: (abs(clamped - LABEL_CENTRES[lab]), abs(LABEL_CENTRES[lab])))


@dataclass(frozen=True, slots=True)
class UniverseScaling:
    """Eq. (14): maps an input with range [``low``, ``high``] onto the universe [−2, 2]."""

    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"a fuzzy input range needs finite low < high, got [{self.low}, {self.high}]")

    @property
    def factor(self) -> float:
        """k = 4 / (e_H − e_L), eq. (14) (universe units per input unit)."""
        return UNIVERSE_SPAN / (self.high - self.low)

    def to_universe(self, value: float) -> float:
        """k·(value − (e_L + e_H)/2), clamped to [−2, 2]."""
        x = self.factor * (value - 0.5 * (self.low + self.high))
        return min(max(x, UNIVERSE_MIN), UNIVERSE_MAX)


@dataclass(frozen=True, slots=True)
class GainIncrements:
    """Defuzzified Table I outputs. In universe units (each in [−2, 2]) from :func:`infer`; in gain
    units (kp dimensionless, ki in 1/s, kd in s) once scaled."""

    kp: float
    ki: float
    kd: float


_CENTRES: tuple[float, ...] = tuple(LABEL_CENTRES[label] for label in LABELS)
_MEMBERSHIP_EXPONENT = -1.0 / (2.0 * MEMBERSHIP_SIGMA * MEMBERSHIP_SIGMA)
_RULE_CENTRES: tuple[tuple[tuple[float, float, float], ...], ...] = tuple(
    tuple((LABEL_CENTRES[kp], LABEL_CENTRES[ki], LABEL_CENTRES[kd]) for kp, ki, kd in row) for row in RULES
)
"""Table I with each output label replaced by its centre: ``_RULE_CENTRES[i][j]`` = (c_kp, c_ki, c_kd)."""


def infer(error_universe: float, change_universe: float) -> GainIncrements:
    """Product inference over Table I and weighted-average defuzzification of the singleton outputs, for
    universe inputs (clamped to [−2, 2] first). Returns the increments in universe units.

    Σ_ij w_ij = (Σ_i μ_i(E))·(Σ_j μ_j(ΔE)) because the weights are products, so the denominator needs no
    sum over the 25 rules; the numerators are Σ_i μ_i(E) · Σ_j μ_j(ΔE)·c_ij (the same sum, grouped by row).
    """
    e = min(max(error_universe, UNIVERSE_MIN), UNIVERSE_MAX)
    de = min(max(change_universe, UNIVERSE_MIN), UNIVERSE_MAX)
    exp, k = math.exp, _MEMBERSHIP_EXPONENT
    mu_e = [exp(k * (e - c) * (e - c)) for c in _CENTRES]
    mu_de = [exp(k * (de - c) * (de - c)) for c in _CENTRES]
    kp = ki = kd = 0.0
    for w_e, row in zip(mu_e, _RULE_CENTRES, strict=True):
        row_kp = row_ki = row_kd = 0.0
        for w_de, (c_kp, c_ki, c_kd) in zip(mu_de, row, strict=True):
            row_kp += w_de * c_kp
            row_ki += w_de * c_ki
            row_kd += w_de * c_kd
        kp += w_e * row_kp
        ki += w_e * row_ki
        kd += w_e * row_kd
    total = sum(mu_e) * sum(mu_de)
    return GainIncrements(kp=kp / total, ki=ki / total, kd=kd / total)


@dataclass(frozen=True, slots=True)
class FuzzyPidParameters:
    """The fuzzy PID's parameters: initial gains (eq. 15), input ranges (eq. 14) and output scales.

    ``error_range_n`` is [e_L, e_H] of F_total_e in N; ``error_change_range_n`` that of ΔF_total_e in N
    per change window (per sampling interval without one, see the module docstring).
    ``delta_kp_per_unit`` etc. scale a defuzzified increment (universe units) into gain units, so
    |Δk_p| ≤ 2·``delta_kp_per_unit``.
    """

    initial_gains: PidGains
    error_range_n: tuple[float, float]
    error_change_range_n: tuple[float, float]
    delta_kp_per_unit: float
    delta_ki_per_s_per_unit: float
    delta_kd_s_per_unit: float

    def __post_init__(self) -> None:
        UniverseScaling(*self.error_range_n)
        UniverseScaling(*self.error_change_range_n)
        for name in ("delta_kp_per_unit", "delta_ki_per_s_per_unit", "delta_kd_s_per_unit"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and non-negative, got {value!r}")


def dynamic_gains(initial: PidGains, increments: GainIncrements) -> PidGains:
    """Eq. (15): k_dynamic = k_initial + Δk (increments in gain units), each floored at 0."""
    return PidGains(
        kp=max(0.0, initial.kp + increments.kp),
        ki_per_s=max(0.0, initial.ki_per_s + increments.ki),
        kd_s=max(0.0, initial.kd_s + increments.kd),
    )


class FuzzyPid:
    """The fuzzy PID of section III-B: Table I schedules the gains of an inner relative-error PID.

    ``update(t_s, desired_n, measured_n, total_error_n)`` runs the inner PID on the vertical force
    (``desired_n``, ``measured_n``) with gains scheduled from ``total_error_n`` = F_total_e and its change
    (ΔF_total_e; 0 at the first update and after :meth:`restart_change`), and returns the vertical
    velocity in mm/s within [``output_min_mm_s``, ``output_max_mm_s``].

    ``period_s`` and ``change_window_s`` (both or neither) take ΔF_total_e over a time window instead of
    one update (module docstring); until the window has filled after a restart the change over the
    m < n ticks there are is rescaled to the window the same way.
    """

    __slots__ = (
        "_change_factors",
        "_change_scaling",
        "_error_scaling",
        "_last_gains",
        "_last_increments",
        "_params",
        "_pid",
        "_previous_errors_n",
    )

    def __init__(
        self,
        params: FuzzyPidParameters,
        *,
        output_scale_mm_s: float,
        output_min_mm_s: float,
        output_max_mm_s: float,
        integral_limit: float = DEFAULT_INTEGRAL_LIMIT,
        derivative_filter_time_constant_s: float = DERIVATIVE_FILTER_TIME_CONSTANT_S,
        period_s: float | None = None,
        change_window_s: float | None = None,
    ) -> None:
        if (period_s is None) != (change_window_s is None):
            raise ValueError("period_s and change_window_s go together")
        if period_s is None or change_window_s is None:
            factors: tuple[float, ...] = (1.0,)
        else:
            ticks = window_ticks(change_window_s, period_s)
            # ΔE over m ticks, in N per window: × window / (m·T). At 200 Hz with the 5 ms window this is
            # (1.0,): the adjacent-sample change, unscaled.
            factors = tuple(change_window_s / (m * period_s) for m in range(1, ticks + 1))
        self._change_factors = factors
        self._params = params
        self._error_scaling = UniverseScaling(*params.error_range_n)
        self._change_scaling = UniverseScaling(*params.error_change_range_n)
        self._pid = Pid(
            output_scale_mm_s=output_scale_mm_s,
            output_min_mm_s=output_min_mm_s,
            output_max_mm_s=output_max_mm_s,
            gains=params.initial_gains,
            integral_limit=integral_limit,
            derivative_filter_time_constant_s=derivative_filter_time_constant_s,
        )
        self._previous_errors_n: deque[float] = deque(maxlen=len(factors))
        self._last_increments = GainIncrements(0.0, 0.0, 0.0)
        self._last_gains = params.initial_gains

    @property
    def change_window_ticks(self) -> int:
        """n: the ticks ΔF_total_e spans once the window has filled (1 without a window)."""
        return len(self._change_factors)

    @property
    def gains(self) -> PidGains:
        """The dynamic gains of the last update (the initial gains before the first)."""
        return self._last_gains

    @property
    def increments(self) -> GainIncrements:
        """The last update's increments, in gain units."""
        return self._last_increments

    def reset(self) -> None:
        """Forget the inner PID's state and the previous total error."""
        self._pid.reset()
        self._pid.gains = self._params.initial_gains
        self._previous_errors_n.clear()
        self._last_increments = GainIncrements(0.0, 0.0, 0.0)
        self._last_gains = self._params.initial_gains

    def restart_change(self) -> None:
        """Make the next update's ΔF_total_e zero (for when the total error's make-up changes)."""
        self._previous_errors_n.clear()

    def track(self, t_s: float, measured_n: float) -> None:
        """Hold the output (the caller commands 0) while following ``measured_n`` (``Pid.track``); the
        next update's ΔF_total_e restarts."""
        self._pid.track(t_s, measured_n)
        self._previous_errors_n.clear()

    def scaled_increments(self, total_error_n: float, total_error_change_n: float) -> GainIncrements:
        """Eqs. (13)–(14) and Table I: the gain increments (gain units) for these inputs."""
        p = self._params
        raw = infer(
            self._error_scaling.to_universe(total_error_n),
            self._change_scaling.to_universe(total_error_change_n),
        )
        return GainIncrements(
            kp=raw.kp * p.delta_kp_per_unit,
            ki=raw.ki * p.delta_ki_per_s_per_unit,
            kd=raw.kd * p.delta_kd_s_per_unit,
        )

    def update(self, t_s: float, desired_n: float, measured_n: float, total_error_n: float) -> float:
        """The vertical velocity (mm/s) for this tick; see the class docstring."""
        if not math.isfinite(total_error_n):
            raise ValueError(f"non-finite total force error: {total_error_n!r}")
        previous = self._previous_errors_n
        spanned = len(previous)
        change_n = 0.0 if spanned == 0 else (total_error_n - previous[0]) * self._change_factors[spanned - 1]
        increments = self.scaled_increments(total_error_n, change_n)
        gains = dynamic_gains(self._params.initial_gains, increments)
        self._pid.gains = gains
        try:
            out = self._pid.update(t_s, desired_n, measured_n)
        except ValueError:
            self._pid.gains = self._last_gains  # the PID left its state as it was; so do the gains
            raise
        previous.append(total_error_n)
        self._last_increments = increments
        self._last_gains = gains
        return out
