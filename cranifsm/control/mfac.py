"""Model-free adaptive control by partial form dynamic linearisation (PFDL-MFAC), paper eqs. (1)–(7).

The plant is described only by its data model (1), Δy(k+1) = φ_Lᵀ(k)·ΔU_L(k), with the pseudo-gradient
φ_L(k) = [φ_1(k), …, φ_L(k)]ᵀ unknown and time-varying and ΔU_L(k) = [Δu(k), …, Δu(k−L+1)]ᵀ. Each step
of :class:`Pfdl` does, in this order (k is the step being computed):

1. pseudo-gradient estimate, eq. (5)::

       φ̂(k) = φ̂(k−1) + η·ΔU_L(k−1) / (μ + ‖ΔU_L(k−1)‖²) · [Δy(k) − φ̂ᵀ(k−1)·ΔU_L(k−1)]

2. reset rule, eq. (6): φ̂(k) = φ̂(1) if ‖φ̂(k)‖ ≤ ε, or ‖ΔU_L(k−1)‖ ≤ ε, or
   sign(φ̂_1(k)) ≠ sign(φ̂_1(1)) (sign(0) = 0, so φ̂_1(k) = 0 also resets);
3. control law, eq. (7)::

       u(k) = u(k−1) + ρ_1·φ̂_1(k)·(y*(k+1) − y(k)) / (λ + φ̂_1(k)²)
                     − φ̂_1(k)·Σ_{i=2..L} ρ_i·φ̂_i(k)·Δu(k−i+1) / (λ + φ̂_1(k)²)

Inputs, as the paper's section III-A names them: the feed-force error F_feed_e(k) = y*(k) − y(k), its
change ΔF_feed_e(k) = F_feed_e(k) − F_feed_e(k−1), and the feed-displacement change
Δl_feed(k−1) = u(k−1) − u(k−2) that was actually applied. Output: the feed displacement l_feed = u(k).

Conventions that make the equations computable from those inputs:

* The set-point is constant between two steps (y*(k+1) = y*(k) = y*(k−1)), so y*(k+1) − y(k) = F_feed_e(k)
  and Δy(k) = y(k) − y(k−1) = −ΔF_feed_e(k).
* The newest element of ΔU_L(k−1) is the *applied* change Δl_feed(k−1) passed in, not the change this
  class last computed: a caller that clamps u (or holds the feed) tells the estimator what really
  happened, and u(k−1) in (7) is the applied value u(k−2) + Δl_feed(k−1). The older L−1 elements are kept
  from earlier steps. Before the first step they are zero (so the first step always resets by the
  ‖ΔU_L‖ ≤ ε trigger, which is harmless: φ̂ is φ̂(1) then anyway).
* Signs: y is the feed force with the sensor's sign (negative while the bone resists the feed) and u a
  displacement along the feed, so feeding more makes y more negative and φ̂_1(1) is negative; the sign
  test of (6) keeps the estimate on that side.

Units: y and the errors in N, u and Δu in mm, so φ̂ is in N/mm, λ in N²/mm² and μ in mm². The paper uses
one ε for both norms of (6); so does this class, compared with ‖φ̂‖ in N/mm and with ‖ΔU_L‖ in mm.

Pure: no I/O, no clock; a step is a few dozen float operations for small L.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum
from operator import mul

ETA_MAX = 2.0
"""η ∈ (0, 2] (eq. 5)."""

RHO_MAX = 1.0
"""ρ_i ∈ (0, 1] (eq. 3, 7; the paper writes the open interval, ρ_i = 1 is the usual upper choice)."""


class ResetTrigger(Enum):
    """Which condition of the reset rule (6) fired."""

    PSEUDO_GRADIENT_SMALL = "pseudo_gradient_small"
    """‖φ̂_L(k)‖ ≤ ε."""
    INPUT_CHANGE_SMALL = "input_change_small"
    """‖ΔU_L(k−1)‖ ≤ ε."""
    SIGN_FLIP = "sign_flip"
    """sign(φ̂_1(k)) ≠ sign(φ̂_1(1))."""


@dataclass(frozen=True, slots=True)
class PfdlParameters:
    """The PFDL-MFAC parameters of eqs. (5)–(7), validated on construction (``ValueError``).

    ``linearisation_length`` L ≥ 1; ``lambda_n2_per_mm2`` λ > 0 (eq. 2, 7); ``mu_mm2`` μ > 0 (eq. 4, 5);
    ``eta`` η ∈ (0, 2]; ``rho`` (ρ_1, …, ρ_L), each in (0, 1]; ``epsilon`` ε > 0 (eq. 6);
    ``initial_pseudo_gradient_n_per_mm`` φ̂_L(1), L values with φ̂_1(1) ≠ 0.
    """

    linearisation_length: int
    lambda_n2_per_mm2: float
    mu_mm2: float
    eta: float
    rho: tuple[float, ...]
    epsilon: float
    initial_pseudo_gradient_n_per_mm: tuple[float, ...]

    def __post_init__(self) -> None:
        big_l = self.linearisation_length
        if isinstance(big_l, bool) or not isinstance(big_l, int) or big_l < 1:
            raise ValueError(f"linearisation_length L must be an integer ≥ 1, got {big_l!r}")
        for name in ("lambda_n2_per_mm2", "mu_mm2", "epsilon"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not (math.isfinite(self.eta) and 0.0 < self.eta <= ETA_MAX):
            raise ValueError(f"eta must be in (0, {ETA_MAX}], got {self.eta!r}")
        if len(self.rho) != big_l:
            raise ValueError(f"rho needs L = {big_l} values, got {len(self.rho)}")
        for i, rho_i in enumerate(self.rho, start=1):
            if not (math.isfinite(rho_i) and 0.0 < rho_i <= RHO_MAX):
                raise ValueError(f"rho_{i} must be in (0, {RHO_MAX}], got {rho_i!r}")
        phi = self.initial_pseudo_gradient_n_per_mm
        if len(phi) != big_l:
            raise ValueError(f"initial_pseudo_gradient_n_per_mm needs L = {big_l} values, got {len(phi)}")
        if not all(math.isfinite(p) for p in phi):
            raise ValueError("initial_pseudo_gradient_n_per_mm must be finite")
        if phi[0] == 0.0:
            raise ValueError("phi_1(1) must be non-zero: the reset rule (6) keeps its sign")


@dataclass(frozen=True, slots=True)
class PfdlStep:
    """Everything one step computed, for checking a step by hand."""

    u_mm: float
    """u(k) = l_feed(k), eq. (7)."""
    delta_u_mm: float
    """u(k) − u(k−1), with u(k−1) the applied value."""
    previous_u_mm: float
    """u(k−1) = u(k−2) + Δl_feed(k−1), the applied previous output."""
    pseudo_gradient_n_per_mm: tuple[float, ...]
    """φ̂_L(k) after (5) and (6): the estimate (7) used."""
    estimated_pseudo_gradient_n_per_mm: tuple[float, ...]
    """φ̂_L(k) from (5) alone, before the reset rule."""
    delta_u_history_mm: tuple[float, ...]
    """ΔU_L(k−1) = [Δu(k−1), …, Δu(k−L)] as (5) and (6) used it (Δu(k−1) = the Δl_feed passed in)."""
    reset_triggers: tuple[ResetTrigger, ...]
    """The conditions of (6) that held, in the order of the paper's sentence; empty if none."""

    @property
    def reset(self) -> bool:
        """Whether the reset rule (6) fired at this step."""
        return bool(self.reset_triggers)


def _sign(x: float) -> int:
    return (x > 0.0) - (x < 0.0)


def _dot(a: Iterable[float], b: Iterable[float]) -> float:
    """Σ a_i·b_i (``map`` keeps the loop in C: a step runs several of these)."""
    return sum(map(mul, a, b), 0.0)


class Pfdl:
    """PFDL-MFAC, eqs. (5)–(7), with the reset rule (6). See the module docstring for the contract.

    ``step(error_n, error_change_n, applied_change_mm)`` returns a :class:`PfdlStep`; non-finite inputs
    raise ``ValueError`` and leave the state as it was.
    """

    __slots__ = ("_history_mm", "_initial_u_mm", "_params", "_phi", "_u_applied_mm")

    def __init__(self, params: PfdlParameters, initial_u_mm: float = 0.0) -> None:
        if not math.isfinite(initial_u_mm):
            raise ValueError(f"initial_u_mm must be finite, got {initial_u_mm!r}")
        self._params = params
        self._initial_u_mm = float(initial_u_mm)
        self._phi: tuple[float, ...] = params.initial_pseudo_gradient_n_per_mm
        self._history_mm: tuple[float, ...] = (0.0,) * (params.linearisation_length - 1)
        self._u_applied_mm = self._initial_u_mm

    @property
    def params(self) -> PfdlParameters:
        return self._params

    @property
    def pseudo_gradient_n_per_mm(self) -> tuple[float, ...]:
        """φ̂_L of the last step (φ̂_L(1) before the first)."""
        return self._phi

    @property
    def u_mm(self) -> float:
        """u(k−1) of the last step, the newest applied output known here: the next step adds its
        Δl_feed to this value (before the first step, the initial u)."""
        return self._u_applied_mm

    def reset(self, initial_u_mm: float | None = None) -> None:
        """Back to φ̂_L(1), zero input history and u = ``initial_u_mm`` (default: the constructor's)."""
        if initial_u_mm is not None:
            if not math.isfinite(initial_u_mm):
                raise ValueError(f"initial_u_mm must be finite, got {initial_u_mm!r}")
            self._initial_u_mm = float(initial_u_mm)
        self._phi = self._params.initial_pseudo_gradient_n_per_mm
        self._history_mm = (0.0,) * (self._params.linearisation_length - 1)
        self._u_applied_mm = self._initial_u_mm

    def step(self, error_n: float, error_change_n: float, applied_change_mm: float) -> PfdlStep:
        """One step k: F_feed_e(k) = ``error_n``, ΔF_feed_e(k) = ``error_change_n``, and
        Δl_feed(k−1) = ``applied_change_mm`` (the change of u that was applied since the last step; 0 at
        the first step). Returns u(k) and the intermediate quantities."""
        if not (
            math.isfinite(error_n) and math.isfinite(error_change_n) and math.isfinite(applied_change_mm)
        ):
            raise ValueError(
                f"non-finite MFAC input: error_n={error_n!r}, error_change_n={error_change_n!r}, "
                f"applied_change_mm={applied_change_mm!r}"
            )
        p = self._params
        phi_prev = self._phi
        delta_u = (float(applied_change_mm), *self._history_mm)  # ΔU_L(k−1)
        u_prev = self._u_applied_mm + float(applied_change_mm)  # u(k−1)
        delta_y = -float(error_change_n)  # Δy(k) = −ΔF_feed_e(k) at a constant set-point

        # (5)
        norm2 = _dot(delta_u, delta_u)
        innovation = delta_y - _dot(phi_prev, delta_u)
        gain = p.eta * innovation / (p.mu_mm2 + norm2)
        estimated = tuple(f + gain * d for f, d in zip(phi_prev, delta_u, strict=True))

        # (6)
        initial = p.initial_pseudo_gradient_n_per_mm
        triggers: list[ResetTrigger] = []
        if math.hypot(*estimated) <= p.epsilon:
            triggers.append(ResetTrigger.PSEUDO_GRADIENT_SMALL)
        if math.sqrt(norm2) <= p.epsilon:
            triggers.append(ResetTrigger.INPUT_CHANGE_SMALL)
        if _sign(estimated[0]) != _sign(initial[0]):
            triggers.append(ResetTrigger.SIGN_FLIP)
        phi = initial if triggers else estimated

        # (7): Δu(k−i+1) for i = 2..L are the first L−1 elements of ΔU_L(k−1).
        phi_1 = phi[0]
        denominator = p.lambda_n2_per_mm2 + phi_1 * phi_1
        coupling = _dot(map(mul, p.rho[1:], phi[1:]), delta_u[: p.linearisation_length - 1])
        u = u_prev + (p.rho[0] * phi_1 * float(error_n) - phi_1 * coupling) / denominator

        self._phi = phi
        self._history_mm = delta_u[: p.linearisation_length - 1]
        self._u_applied_mm = u_prev
        return PfdlStep(
            u_mm=u,
            delta_u_mm=u - u_prev,
            previous_u_mm=u_prev,
            pseudo_gradient_n_per_mm=phi,
            estimated_pseudo_gradient_n_per_mm=estimated,
            delta_u_history_mm=delta_u,
            reset_triggers=tuple(triggers),
        )
