"""Resolved-rate control of the arm: the paper's eq. (17), q̇ = J†(q) · (ṗ_d + K_p · p_offset).

Conventions (all in the arm's base frame):

* a *twist* is a 6-vector ``(vx, vy, vz, wx, wy, wz)``: the tool tip's linear velocity (m/s) first, its
  angular velocity (rad/s) after;
* a *pose error* is a 6-vector: position error (m) first, orientation error as a rotation vector (rad)
  after, both "desired minus actual", so that feeding ``K_p · error`` back as a twist closes the loop;
* the Jacobian is the geometric one of the tool tip, rows in the same order as a twist.

J† is a damped least-squares inverse, J^T (J J^T + λ² I)^-1. The damping is zero away from singularities
(so J · J† v = v exactly there) and raised smoothly inside a singular region, Chiaverini style:
λ² = λ_max² (1 − (σ_min / ε)²) for σ_min < ε, else 0, where σ_min is J's smallest singular value. With
ε = λ_max (the defaults), the inverse's gain along any singular direction is σ/λ_max² inside the region
and 1/σ outside, so ‖J†‖ ≤ 1/ε in every configuration, singular or not, and it is continuous at the
region's edge. Outside the region (the normal case) the solve is a Cholesky test and one linear solve;
inside it, one SVD (see :func:`solve_damped_least_squares`).

Pure functions of their arguments: no I/O, no clock reads. Inputs are not validated per call (this runs
in the control tick); the controller validates its gains once, at construction.
"""

from __future__ import annotations

import math
from contextvars import ContextVar
from operator import mul
from typing import NamedTuple

import numpy as np
from numpy._core import _ufunc_config
from numpy.linalg import _umath_linalg

from drivers.dh import ArmModel, chain_links
from drivers.types import FloatArray

TWIST_SIZE = 6
"""Rows of the Jacobian, entries of a twist or a pose error: 3 linear then 3 angular."""

SINGULAR_REGION_SIGMA = 0.05
"""ε: below this smallest singular value of J the damping is switched on.

J mixes units (linear rows in m/rad, angular rows in rad/rad), so σ is in "m or 1"; for an arm of about
1 m reach the two are comparable. At the iiwa-like home pose σ_min ≈ 0.22; over uniformly random
configurations of that arm about a fifth have σ_min < 0.05. The bound ‖J†‖ ≤ 1/ε = 20 means a 1 mm/s
tool twist never asks for more than 0.02 rad/s, whatever the configuration."""

MAX_DAMPING = SINGULAR_REGION_SIGMA
"""λ_max: the damping factor at an exact singularity. Equal to ε so that ‖J†‖ ≤ 1/ε everywhere and the
damped gain σ/(σ² + λ²) rises monotonically through the singular region (see the module docstring)."""

_IDENTITY_6 = np.eye(TWIST_SIZE)

# The gufuncs ``np.linalg.cholesky`` and ``np.linalg.solve`` call after their argument checks: the same
# LAPACK kernels, so the same bits, without the wrappers' per-call work (type promotion, shape checks,
# result wrapping; measured on this machine, loaded: cholesky 27.5 -> 12.6 µs with its errstate,
# solve 14.7 -> 4.5 µs). The arguments here are always float64 arrays of the right shapes.
_SHIFTS: dict[tuple[int, float], FloatArray] = {}
"""ε² I per (size, ε), made once: the same array the test subtracted per call before, one numpy call less."""
_CHOLESKY_LOWER = _umath_linalg.cholesky_lo
_SOLVE_VECTOR = _umath_linalg.solve1

# ``np.errstate(invalid="ignore")`` builds numpy's error state anew on every ``with`` (measured here,
# loaded: 4.3–7.5 µs a use). numpy keeps that state in a context variable; setting it to a state built
# once, and resetting it, does the same in 0.13–0.35 µs.
_ERRSTATE: ContextVar[object] = _ufunc_config._extobj_contextvar  # type: ignore[attr-defined]
with np.errstate(invalid="ignore"):
    _IGNORE_INVALID = _ERRSTATE.get()

_SMALL_ANGLE_RAD = 1e-6
"""Below this rotation angle θ/(2 sin θ) is replaced by its series 1/2 + θ²/12 (error below 1e-24)."""

_NEAR_PI_SIN = 0.1
"""Past π − asin(this) (about 174°) the rotation axis is read from R's symmetric part: the antisymmetric
part, 2 sin θ · axis, loses relative precision as sin θ → 0 (about 1e-13 at sin θ = 1e-3), while the
symmetric part is accurate to rounding for any θ beyond 90°."""


_Links = tuple[tuple[tuple[float, float, float, float, float], ...], tuple[float, float, float]]
"""Per joint (cos α, sin α, a, d, θ offset) and the tool offset, on Python floats."""
_LINKS: dict[int, tuple[ArmModel, _Links]] = {}
_LINKS_MAX = 64


def _links(model: ArmModel) -> _Links:
    """The model's DH constants on Python floats, computed once per model (cached by identity, the model
    kept in the entry so that a reused id never returns another model's constants)."""
    cached = _LINKS.get(id(model))
    if cached is not None and cached[0] is model:
        return cached[1]
    links = tuple(
        (math.cos(j.alpha_rad), math.sin(j.alpha_rad), j.a_m, j.d_m, j.theta_offset_rad) for j in model.joints
    )
    tx, ty, tz = (float(c) for c in model.tool_offset_m)
    if len(_LINKS) >= _LINKS_MAX:
        _LINKS.clear()
    _LINKS[id(model)] = (model, (links, (tx, ty, tz)))
    return links, (tx, ty, tz)


Rows3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
"""A 3×3 matrix as three rows of Python floats."""


def geometric_jacobian(model: ArmModel, q_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The tool tip's base-frame geometric Jacobian, shape (6, dof), and its pose, shape (4, 4)
    (``jacobian_and_pose``'s arrays)."""
    jacobian, pose, _, _, _ = jacobian_and_pose(model, q_rad)
    return jacobian, pose


def jacobian_and_pose(
    model: ArmModel, q_rad: FloatArray
) -> tuple[FloatArray, FloatArray, Rows3, tuple[float, float, float], list[float]]:
    """The tool tip's base-frame geometric Jacobian, shape (6, dof), its pose, shape (4, 4), and, as
    the Python floats the arrays were built from, the pose's rotation rows, its tip position (m) and
    the Jacobian's third row (the tip's base-frame z speed per rad/s of each joint, m): for a caller
    that would otherwise convert them back (the loop's read and gate, every tick).

    Column i is the twist of the tool tip per rad/s of joint i: revolute joint i turns about the z axis
    of frame i (``joint_frames(model, q)[i]``) through that frame's origin o_i, so the column is
    (z_i × (p − o_i), z_i) with p the tool tip.

    One pass on Python floats: the frames are chained by ``drivers.dh.chain_links`` (as
    ``forward_kinematics`` does, so the same bits), each joint's axis and origin kept as plain floats, and
    the columns formed from them and the tip. For 7 joints small-array numpy calls would cost more
    than the arithmetic; the two arrays are built once, at the end.
    """
    links, (tx, ty, tz) = _links(model)
    q_list = q_rad.tolist() if isinstance(q_rad, np.ndarray) else [float(q) for q in q_rad]
    frames, ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (px, py, pz) = chain_links(links, q_list)
    tip_x = px + r00 * tx + r01 * ty + r02 * tz
    tip_y = py + r10 * tx + r11 * ty + r12 * tz
    tip_z = pz + r20 * tx + r21 * ty + r22 * tz
    pose = np.array(
        (r00, r01, r02, tip_x, r10, r11, r12, tip_y, r20, r21, r22, tip_z, 0.0, 0.0, 0.0, 1.0)
    ).reshape(4, 4)
    # Row by row (linear x, y, z = z_i × (p − o_i), then z_i), one flat list made into one array.
    n = len(frames)
    rows = [zy * (tip_z - oz) - zz * (tip_y - oy) for _, zy, zz, _, oy, oz in frames]
    rows += [zz * (tip_x - ox) - zx * (tip_z - oz) for zx, _, zz, ox, _, oz in frames]
    z_row = [zx * (tip_y - oy) - zy * (tip_x - ox) for zx, zy, _, ox, oy, _ in frames]
    rows += z_row
    rows += [f[0] for f in frames]
    rows += [f[1] for f in frames]
    rows += [f[2] for f in frames]
    jacobian = np.fromiter(rows, float, TWIST_SIZE * n).reshape(TWIST_SIZE, n)
    rotation = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
    return jacobian, pose, rotation, (tip_x, tip_y, tip_z), z_row


def damping_sq(
    sigma_min: float, singular_region: float = SINGULAR_REGION_SIGMA, max_damping: float = MAX_DAMPING
) -> float:
    """λ² for a Jacobian whose smallest singular value is ``sigma_min``: 0 at or above ``singular_region``
    (ε), rising smoothly to ``max_damping``² (λ_max²) at σ_min = 0 as λ_max² (1 − (σ_min/ε)²)."""
    if sigma_min >= singular_region:
        return 0.0
    ratio = sigma_min / singular_region
    return max_damping * max_damping * (1.0 - ratio * ratio)


class DampedSolution(NamedTuple):
    """The result of :func:`solve_damped_least_squares`."""

    solution: FloatArray
    """x = J^T (J J^T + λ² I)^-1 v, shape (columns of J,)."""
    sigma_min: float | None
    """J's smallest singular value (a manipulability measure; 0 at a singularity) when it is inside the
    singular region (≤ ε); None outside it, where the solve proves σ_min > ε without computing it."""
    damping_sq: float
    """The λ² that was used (0 away from singularities)."""


def _outside_singular_region(gram: FloatArray, singular_region: float) -> bool:
    """σ_min > ε for the J of ``gram`` = J J^T: whether J J^T − ε² I has a Cholesky factor (its
    eigenvalues are σ² − ε²)."""
    shift = _SHIFTS.get((gram.shape[0], singular_region))
    if shift is None:
        identity = _IDENTITY_6 if gram.shape[0] == TWIST_SIZE else np.eye(gram.shape[0])
        shift = _SHIFTS[(gram.shape[0], singular_region)] = (singular_region * singular_region) * identity
    # The gufunc returns NaN (and raises the invalid flag, silenced here) where LAPACK's dpotrf finds
    # no factor; np.linalg.cholesky turns the same flag into LinAlgError.
    token = _ERRSTATE.set(_IGNORE_INVALID)
    try:
        factor = _CHOLESKY_LOWER(gram - shift, signature="d->d")
    finally:
        _ERRSTATE.reset(token)
    return not math.isnan(factor[-1, -1])


def solve_damped_least_squares(
    jacobian: FloatArray,
    v: FloatArray,
    singular_region: float = SINGULAR_REGION_SIGMA,
    max_damping: float = MAX_DAMPING,
) -> DampedSolution:
    """x = J^T (J J^T + λ² I)^-1 v for a wide J (rows ≤ columns), λ² from :func:`damping_sq`.

    Outside the singular region, λ² = 0 and x = J^T y with (J J^T) y = v. Whether J is outside is decided
    exactly, without σ_min: the eigenvalues of J J^T are the σ², so σ_min > ε if and only if J J^T − ε² I
    has a Cholesky factor. There J J^T's condition number is at most (σ_max / ε)² (1.8·10³ for the
    default arm), so forming it costs no accuracy that matters: over 1551 random configurations of that
    arm J x = v to 1.5e-13 of |v| (the SVD: 5.5e-14). The finiteness check, the test and one solve cost
    13–36 % less than an SVD, as measured (small-matrix LAPACK calls are dominated by numpy's per-call
    overhead).

    Inside the region (and on the boundary), one thin SVD J = U Σ V^T gives σ_min and
    x = V diag(σ / (σ² + λ²)) U^T v, never forming J J^T. Without damping and with J of full row rank,
    J x = v exactly (to rounding); x is then the minimum-norm solution. ``singular_region`` must be
    positive (it keeps 1/σ finite); not checked here, the controller checks it once. A J with a
    non-finite entry raises ``numpy.linalg.LinAlgError``.
    """
    # The sum is non-finite exactly when an entry is (NaN or ±inf; finite entries of a Jacobian, at
    # most the arm's reach, cannot overflow it), for half the cost of np.isfinite(...).all().
    if not math.isfinite(jacobian.sum()):
        # Refused by name: NaN passes a Cholesky test unnoticed, and the SVD returns NaN for ±inf, so
        # either would come out as NaN joint velocities instead of an error (the loop faults on it).
        raise np.linalg.LinAlgError("non-finite Jacobian")
    gram = jacobian @ jacobian.T
    if _outside_singular_region(gram, singular_region):
        return DampedSolution(jacobian.T @ _SOLVE_VECTOR(gram, v, signature="dd->d"), None, 0.0)
    u, sigma, vt = np.linalg.svd(jacobian, full_matrices=False)
    sigma_min = float(sigma[-1])
    lam_sq = damping_sq(sigma_min, singular_region, max_damping)
    gain = 1.0 / sigma if lam_sq == 0.0 else sigma / (sigma * sigma + lam_sq)
    return DampedSolution(vt.T @ (gain * (u.T @ v)), sigma_min, lam_sq)


def rotation_vector(rotation: FloatArray) -> FloatArray:
    """The rotation vector θ · axis (rad, |θ| ≤ π) of a 3×3 rotation matrix: the inverse of Rodrigues'
    formula. Accurate over the whole range, including θ → 0 and θ → π (where the sign of the axis is
    arbitrary, both signs giving the same rotation)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
    return np.array(_rotation_vector(r00, r01, r02, r10, r11, r12, r20, r21, r22))


def _rotation_vector(
    r00: float, r01: float, r02: float, r10: float, r11: float, r12: float, r20: float, r21: float, r22: float
) -> tuple[float, float, float]:
    """:func:`rotation_vector` of the matrix with these elements (row by row), on Python floats."""
    # 2 sin θ · axis, from the antisymmetric part.
    wx, wy, wz = r21 - r12, r02 - r20, r10 - r01
    cos_theta = 0.5 * (r00 + r11 + r22 - 1.0)
    sin_theta = 0.5 * math.sqrt(wx * wx + wy * wy + wz * wz)
    theta = math.atan2(sin_theta, cos_theta)
    if theta < _SMALL_ANGLE_RAD:
        k = 0.5 + theta * theta / 12.0
        return (k * wx, k * wy, k * wz)
    if sin_theta > _NEAR_PI_SIN or cos_theta > 0.0:
        k = 0.5 * theta / sin_theta
        return (k * wx, k * wy, k * wz)
    # θ near π: R = cos θ I + sin θ [a]× + (1 − cos θ) a aᵀ, so a aᵀ = (sym(R) − cos θ I) / (1 − cos θ).
    one_minus_cos = 1.0 - cos_theta
    diagonal = (r00, r11, r22)
    i = max(range(3), key=diagonal.__getitem__)
    sym = (
        (r00, 0.5 * (r01 + r10), 0.5 * (r02 + r20)),
        (0.5 * (r01 + r10), r11, 0.5 * (r12 + r21)),
        (0.5 * (r02 + r20), 0.5 * (r12 + r21), r22),
    )
    a_i = math.sqrt(max(0.0, (diagonal[i] - cos_theta) / one_minus_cos))
    axis = [sym[i][j] / (one_minus_cos * a_i) for j in range(3)]
    axis[i] = a_i
    if axis[0] * wx + axis[1] * wy + axis[2] * wz < 0.0:
        theta = -theta
    norm = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    k = theta / norm
    return (k * axis[0], k * axis[1], k * axis[2])


def pose_error(desired_pose: FloatArray, actual_pose: FloatArray) -> FloatArray:
    """Desired minus actual, base frame: (p_d − p (m), rotation vector of R_d R^T (rad)), shape (6,).

    The orientation part is the rotation that takes the actual orientation to the desired one, expressed
    in the base frame, so an angular velocity along it (times a positive gain) shrinks it.
    """
    # On Python floats (R_d R^T written out): for 3×3 blocks several times cheaper than numpy's calls.
    (d00, d01, d02, dx), (d10, d11, d12, dy), (d20, d21, d22, dz), _ = desired_pose.tolist()
    (a00, a01, a02, ax), (a10, a11, a12, ay), (a20, a21, a22, az), _ = actual_pose.tolist()
    rotation = _rotation_vector(
        d00 * a00 + d01 * a01 + d02 * a02,
        d00 * a10 + d01 * a11 + d02 * a12,
        d00 * a20 + d01 * a21 + d02 * a22,
        d10 * a00 + d11 * a01 + d12 * a02,
        d10 * a10 + d11 * a11 + d12 * a12,
        d10 * a20 + d11 * a21 + d12 * a22,
        d20 * a00 + d21 * a01 + d22 * a02,
        d20 * a10 + d21 * a11 + d22 * a12,
        d20 * a20 + d21 * a21 + d22 * a22,
    )
    return np.array((dx - ax, dy - ay, dz - az, *rotation))


def diagonal_gain_1_s(position_gain_1_s: float, orientation_gain_1_s: float) -> FloatArray:
    """The 6×6 diagonal K_p of eq. (17): ``position_gain_1_s`` on the three position rows,
    ``orientation_gain_1_s`` on the three orientation rows (1/s: an error decays as exp(−K t))."""
    return np.diag((position_gain_1_s,) * 3 + (orientation_gain_1_s,) * 3).astype(np.float64)


class ResolvedRateCommand(NamedTuple):
    """One resolved-rate step's output (a ``NamedTuple``: immutable, and built every tick for a
    fraction of a frozen dataclass's cost)."""

    joint_velocities_rad_s: FloatArray
    """The joint velocities to command, already within the velocity limits."""
    pose_error: FloatArray
    """Desired minus actual tool pose (see :func:`pose_error`), before this step."""
    velocity_scale: float
    """The factor (0, 1] the joint velocities were scaled down by to respect the limits; 1 when none."""
    sigma_min: float | None
    """The Jacobian's smallest singular value at this configuration inside the singular region; None
    outside it (σ_min > ε; see :class:`DampedSolution`)."""
    damping_sq: float
    """λ² used by the damped inverse (0 away from singularities)."""


class ResolvedRateController:
    """Eq. (17): q̇ = J†(q) (ṗ_d + K_p · (pose_d ⊖ pose(q))), then a uniform scale-down to the limits.

    ``gain_1_s`` is K_p, a symmetric positive-definite 6×6 matrix in 1/s (see :func:`diagonal_gain_1_s`).
    ``max_velocity_rad_s`` (per joint, default the model's) is the limit the output is scaled to: if any
    joint would exceed its limit, every joint is scaled by the same factor so that the direction in
    joint space, and so the direction of the tool's motion, is kept while its speed drops. Pass the
    tighter of the model's and the safety layer's caps so that the safety gate never has to clip single
    joints (which would bend the path).

    Stateless between calls; holds only the model and its constant parameters.
    """

    def __init__(
        self,
        model: ArmModel,
        gain_1_s: FloatArray,
        *,
        max_velocity_rad_s: FloatArray | None = None,
        singular_region: float = SINGULAR_REGION_SIGMA,
        max_damping: float = MAX_DAMPING,
    ) -> None:
        gain = np.array(gain_1_s, dtype=np.float64)
        if gain.shape != (TWIST_SIZE, TWIST_SIZE):
            raise ValueError(f"gain_1_s must be 6×6, got shape {gain.shape}")
        if not np.all(np.isfinite(gain)) or not np.allclose(gain, gain.T):
            raise ValueError("gain_1_s must be finite and symmetric")
        if np.linalg.eigvalsh(gain)[0] <= 0.0:
            raise ValueError("gain_1_s must be positive definite")
        limit = (
            model.max_velocity_rad_s if max_velocity_rad_s is None else np.array(max_velocity_rad_s, float)
        )
        if limit.shape != (model.dof,) or not np.all(limit > 0.0) or not np.all(np.isfinite(limit)):
            raise ValueError(f"max_velocity_rad_s must be {model.dof} positive finite values")
        if not singular_region > 0.0 or not max_damping >= 0.0:
            raise ValueError("singular_region must be > 0 and max_damping >= 0")
        self._model = model
        self._gain_1_s = gain
        diagonal = np.diag(gain).copy()
        self._gain_diagonal_1_s: FloatArray | None = (
            diagonal if np.array_equal(gain, np.diag(diagonal)) else None
        )
        """K_p's diagonal when K_p is diagonal (the usual case, :func:`diagonal_gain_1_s`), else None.
        K_p · e is then the elementwise product, bit for bit: each row of the matrix product adds only
        exact zeros (0 · e_j) to g_ii · e_i, for finite e (a NaN in e makes the twist NaN either way)."""
        self._inverse_limits: list[float] = (1.0 / limit).tolist()
        """1 / limit per joint (s/rad), as Python floats for the per-tick scale check."""
        self._singular_region = singular_region
        self._max_damping = max_damping

    @property
    def model(self) -> ArmModel:
        return self._model

    def update(
        self, q_rad: FloatArray, desired_twist: FloatArray, desired_pose: FloatArray
    ) -> ResolvedRateCommand:
        """Joint velocities (rad/s) that move the tool at ``desired_twist`` (6, m/s and rad/s, base frame)
        while pulling it onto ``desired_pose`` (4×4, base frame), from the joint positions ``q_rad``."""
        jacobian, tool = geometric_jacobian(self._model, q_rad)
        return self.update_from_jacobian(jacobian, tool, desired_twist, desired_pose)

    def update_from_jacobian(
        self, jacobian: FloatArray, tool_pose: FloatArray, desired_twist: FloatArray, desired_pose: FloatArray
    ) -> ResolvedRateCommand:
        """As :meth:`update`, from a Jacobian and tool pose already computed this tick (by
        :func:`geometric_jacobian` at the measured q), saving the forward kinematics a second pass."""
        error = pose_error(desired_pose, tool_pose)
        gain = self._gain_diagonal_1_s
        twist = desired_twist + (gain * error if gain is not None else self._gain_1_s @ error)
        solved = solve_damped_least_squares(jacobian, twist, self._singular_region, self._max_damping)
        q_dot = solved.solution
        # max_j |q̇_j| / limit_j, on Python floats (q̇ has one entry per joint, as the limits do).
        ratio = max(map(mul, map(abs, q_dot.tolist()), self._inverse_limits))
        scale = 1.0
        if ratio > 1.0:
            scale = 1.0 / ratio
            q_dot *= scale
        return ResolvedRateCommand(q_dot, error, scale, solved.sigma_min, solved.damping_sq)
