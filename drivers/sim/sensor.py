"""The simulated 6-axis force/torque sensor: its own frame, sampling, latency, offsets, drift, noise,
quantisation.

It reports in its own axes, as a real sensor does: the world hands over the true path-frame forces (fx
feed, fy lateral, fz vertical) and the sensor's true orientation R_SP (``orient``: a path-frame vector v
reads R_SP · v in the sensor's axes; ``drivers.sim.sensor_pose`` from the world's own arm and the
hardware profile's mount), and the sensor turns them into its axes and adds the tool's weight as it
sees it at that orientation: W_S = R_SP · (0, 0, −m·g) for the mount's tool mass m, and the torques of
the weight about the sensor's origin (c × W_S, c the tool's centre of mass in the sensor frame) and of
the contact forces at the tool tip (r × f, r the tip from the sensor's origin, ``tip_m``).

It samples on the world's clock at ``rate_hz`` (sample k at t = k / rate_hz, from t = 0: the sensor has
been streaming since power-on), whatever the loop rate. Sample k reports the true wrench of
``latency_ticks`` sample periods earlier (the true wrenches between world steps are interpolated
linearly), plus what an untared sensor really adds, in its own axes:

- a seeded initial bias, uniform within ±``SENSOR_BIAS_MAX_N`` per force axis;
- a linear drift of ``drift_n_per_min`` per force axis, with a seeded sign per axis;
- Gaussian noise of ``noise_n`` per force axis (torques: scaled by ``TORQUE_PER_FORCE_M``);

and then quantised to ``resolution_n`` (0: none). ``overrange`` is set when a force exceeds
``SENSOR_RANGE_N``. Everything that does not depend on the world's state (noise, bias, drift) is
computed with numpy for blocks of ``SAMPLE_BLOCK_SIZE`` samples at once.

Injected sensor faults act per sample, at the sample's time: ``sensor_dropout`` (no sample),
``sensor_freeze`` (new sequence number, the last good sample's values), ``sensor_nan``,
``sensor_spike`` (+magnitude N on the feed axis; one sample when it has no duration), ``sensor_drift``
(+magnitude N/s from the onset) and ``sensor_bias`` (+magnitude N), each on the feed axis, the
vertical one or both as its ``axis`` says (default both), ``sensor_overrange`` (flag and status bit).
The fault forces are along the path's axes (the scenario's ``axis`` names them), turned into the
sensor's like every other force.

Without a mount (``orient`` never called) the sensor's axes are the path frame's: R_SP is the identity.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from drivers.mount import IDENTITY, STANDARD_GRAVITY_M_S2, Matrix, SensorMount, Vector
from drivers.sim.faults import TIME_EPSILON_S, FaultSchedule
from drivers.sim.records import make_wrench_sample
from drivers.types import WrenchSample
from drivers.world import SensorParams

SENSOR_RANGE_N = 150.0
"""Force range per axis (an ATI Mini45-class sensor: ±145 N in x and y); beyond it ``overrange``."""

DEFAULT_MOUNT = SensorMount()
"""The tool when the world is given no mount: ``drivers.mount``'s defaults (a 0.5 kg craniotome)."""
TOOL_WEIGHT_FZ_N = -DEFAULT_MOUNT.tool_weight_n
"""The default tool's weight on the vertical axis of a sensor aligned with the path frame."""

SENSOR_BIAS_MAX_N = 0.5
"""The seeded initial bias is uniform within ± this, per force axis: an untared sensor's zero offset,
which the tare at rest removes."""

TORQUE_PER_FORCE_M = 0.002
"""Torque noise and resolution per N of force noise and resolution: about the ratio of a Mini45's
torque to force resolution (1/752 N·m against 1/16 N)."""

SENSOR_STATUS_OVERRANGE = 0x0002
"""The simulated sensor's status bit for saturation (``WrenchSample.status``)."""

Wrench = tuple[float, float, float, float, float, float]

SECONDS_PER_MINUTE = 60.0
SAMPLE_AXES = 6
SAMPLE_BLOCK_SIZE = 2048
"""Samples whose state-independent part is computed at once (about 10 s at 200 Hz)."""


def quantise(value: float, resolution: float) -> float:
    """``value`` rounded to a multiple of ``resolution`` (unchanged when the resolution is 0)."""
    if resolution <= 0.0:
        return value
    return round(value / resolution) * resolution


class SensorModel:
    """Takes the samples due as the world advances; ``latest`` is the newest (None before the first)."""

    __slots__ = (
        "_bias_n",
        "_block",
        "_block_start",
        "_com_m",
        "_drift_n_s",
        "_history",
        "_last_good",
        "_next_index",
        "_next_t_s",
        "_noise_n",
        "_prev",
        "_prev_t_s",
        "_resolution_n",
        "_rng",
        "_rotation",
        "_sequence",
        "_spiked",
        "_torque_resolution_nm",
        "_weight_n",
        "latest",
        "period_s",
        "rate_hz",
        "tip_m",
    )

    def __init__(
        self,
        params: SensorParams,
        setup_rng: np.random.Generator,
        noise_rng: np.random.Generator,
        mount: SensorMount = DEFAULT_MOUNT,
        tip_m: Vector = (0.0, 0.0, 0.0),
    ) -> None:
        """``setup_rng`` draws the bias and the drift signs, ``noise_rng`` the noise; ``mount`` gives the
        tool's mass and centre of mass, ``tip_m`` the tool tip from the sensor's origin in its axes (m;
        0: contact forces add no torque)."""
        self.rate_hz = float(params.rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self._noise_n = float(params.noise_n)
        self._resolution_n = float(params.resolution_n)
        self._torque_resolution_nm = self._resolution_n * TORQUE_PER_FORCE_M
        self._weight_n = mount.tool_mass_kg * STANDARD_GRAVITY_M_S2
        self._com_m = mount.tool_centre_of_mass_m
        self.tip_m = tip_m
        self._rotation: Matrix = IDENTITY
        self._bias_n = [float(b) for b in setup_rng.uniform(-SENSOR_BIAS_MAX_N, SENSOR_BIAS_MAX_N, 3)]
        signs = setup_rng.choice((-1.0, 1.0), 3)
        self._drift_n_s = [float(sign) * params.drift_n_per_min / SECONDS_PER_MINUTE for sign in signs]
        self._rng = noise_rng
        self._block: list[list[float]] = []
        self._block_start = 0
        # The true wrench in the sensor's axes (fx, fy, fz, tx, ty, tz) at the last latency_ticks + 1
        # sample instants; [0] is the one reported.
        self._history: deque[Wrench] = deque(maxlen=params.latency_ticks + 1)
        self._next_index = 0
        self._next_t_s = 0.0
        self._sequence = 0
        self._prev_t_s = 0.0
        self._prev: Wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._spiked: set[int] = set()
        self._last_good: WrenchSample | None = None
        self.latest: WrenchSample | None = None

    def orient(self, rotation: Matrix) -> None:
        """The sensor's true orientation now: R_SP as rows (a path-frame vector v reads R_SP · v)."""
        self._rotation = rotation

    def in_sensor_axes(self, fx_n: float, fy_n: float, fz_n: float) -> Wrench:
        """The true wrench the sensor feels for path-frame contact forces (N) at the current orientation:
        the forces and the tool's weight in its axes, and their torques about its origin (N·m)."""
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = self._rotation
        sx = a00 * fx_n + a01 * fy_n + a02 * fz_n
        sy = a10 * fx_n + a11 * fy_n + a12 * fz_n
        sz = a20 * fx_n + a21 * fy_n + a22 * fz_n
        w = -self._weight_n
        wx, wy, wz = w * a02, w * a12, w * a22  # R_SP · (0, 0, −m·g)
        cx, cy, cz = self._com_m
        rx, ry, rz = self.tip_m
        return (
            sx + wx,
            sy + wy,
            sz + wz,
            cy * wz - cz * wy + ry * sz - rz * sy,
            cz * wx - cx * wz + rz * sx - rx * sz,
            cx * wy - cy * wx + rx * sy - ry * sx,
        )

    def advance(self, t_s: float, fx_n: float, fz_n: float, faults: FaultSchedule, fy_n: float = 0.0) -> None:
        """The world reached ``t_s`` with true feed force ``fx_n``, vertical force ``fz_n`` and lateral
        force ``fy_n`` (path frame, on the tool): take every sample due at or before ``t_s``."""
        new = self.in_sensor_axes(fx_n, fy_n, fz_n)
        if self._next_t_s > t_s + TIME_EPSILON_S:
            # No sample due (the loop runs faster than the sensor): remember where the world was.
            self._prev_t_s, self._prev = t_s, new
            return
        if not self._history:
            # The first call: the world as it stood before time began.
            self._history.extend([new] * (self._history.maxlen or 1))
            self._prev_t_s, self._prev = t_s, new
        t_prev, prev = self._prev_t_s, self._prev
        span_s = t_s - t_prev
        while self._next_t_s <= t_s + TIME_EPSILON_S:
            t_k = self._next_t_s
            # A sample at the step's end (the usual case: the loop runs at a multiple of the sensor's
            # rate) takes the new wrench; one inside the step (a slower loop) interpolates.
            if t_k >= t_s - TIME_EPSILON_S:
                self._history.append(new)
            else:
                w = (t_k - t_prev) / span_s
                self._history.append(tuple(p + (n - p) * w for p, n in zip(prev, new, strict=True)))  # type: ignore[arg-type]
            self._take(self._next_index, t_k, faults)
            self._next_index += 1
            # From the index, not by adding periods up, so sample times do not drift with rounding.
            self._next_t_s = self._next_index * self.period_s
        self._prev_t_s, self._prev = t_s, new

    def _new_block(self, k0: int) -> list[list[float]]:
        """Rows for samples k0, k0 + 1, …: the state-independent part of each sample, what to add to
        each of (fx, fy, fz, tx, ty, tz)."""
        self._block_start = k0
        self._block = self._make_block(k0)
        return self._block

    def _make_block(self, k0: int) -> list[list[float]]:
        t_s = (k0 + np.arange(SAMPLE_BLOCK_SIZE)) * self.period_s
        normals = self._rng.standard_normal((SAMPLE_BLOCK_SIZE, SAMPLE_AXES))
        noise_n = self._noise_n
        bias, drift = self._bias_n, self._drift_n_s
        block = np.empty((SAMPLE_BLOCK_SIZE, SAMPLE_AXES))
        block[:, 0] = bias[0] + drift[0] * t_s + noise_n * normals[:, 0]
        block[:, 1] = bias[1] + drift[1] * t_s + noise_n * normals[:, 1]
        block[:, 2] = bias[2] + drift[2] * t_s + noise_n * normals[:, 2]
        torque_noise_nm = noise_n * TORQUE_PER_FORCE_M
        block[:, 3] = torque_noise_nm * normals[:, 3]
        block[:, 4] = torque_noise_nm * normals[:, 4]
        block[:, 5] = torque_noise_nm * normals[:, 5]
        rows: list[list[float]] = block.tolist()
        return rows

    def _take(self, k: int, t_k: float, faults: FaultSchedule) -> None:
        armed = faults.armed
        if armed and faults.is_active("sensor_dropout", t_k):
            return
        true_fx, true_fy, true_fz, true_tx, true_ty, true_tz = self._history[0]
        i = k - self._block_start
        block = self._block
        if not 0 <= i < len(block):
            block = self._new_block(k)
            i = 0
        row = block[i]
        fx = true_fx + row[0]
        fy = true_fy + row[1]
        fz = true_fz + row[2]
        tx, ty, tz = true_tx + row[3], true_ty + row[4], true_tz + row[5]
        overrange = nan = freeze = False
        if armed:
            feed_n, vertical_n = self._add_fault_forces(t_k, 0.0, 0.0, faults)
            if feed_n or vertical_n:
                # Along the path's feed and vertical axes, turned into the sensor's.
                (a00, _, a02), (a10, _, a12), (a20, _, a22) = self._rotation
                fx += a00 * feed_n + a02 * vertical_n
                fy += a10 * feed_n + a12 * vertical_n
                fz += a20 * feed_n + a22 * vertical_n
            overrange = faults.is_active("sensor_overrange", t_k)
            nan = faults.is_active("sensor_nan", t_k)
            freeze = faults.is_active("sensor_freeze", t_k)
        r = SENSOR_RANGE_N
        overrange = overrange or not (-r <= fx <= r and -r <= fy <= r and -r <= fz <= r)
        self._sequence += 1
        last = self._last_good
        if freeze and last is not None:
            self.latest = make_wrench_sample(
                t_k, self._sequence, last.fx_n, last.fy_n, last.fz_n, last.tx_nm, last.ty_nm, last.tz_nm,
                last.overrange, last.status,
            )  # fmt: skip
            return
        if nan:
            fx = fy = fz = tx = ty = tz = math.nan
        elif self._resolution_n > 0.0:
            res = self._resolution_n
            fx = round(fx / res) * res
            fy = round(fy / res) * res
            fz = round(fz / res) * res
            res = self._torque_resolution_nm
            tx = round(tx / res) * res
            ty = round(ty / res) * res
            tz = round(tz / res) * res
        status = SENSOR_STATUS_OVERRANGE if overrange else 0
        sample = make_wrench_sample(t_k, self._sequence, fx, fy, fz, tx, ty, tz, overrange, status)
        self._last_good = sample
        self.latest = sample

    def _add_fault_forces(
        self, t_k: float, fx: float, fz: float, faults: FaultSchedule
    ) -> tuple[float, float]:
        for w in faults.windows("sensor_spike"):
            if w.one_sample:
                if w.started(t_k) and w.index not in self._spiked:
                    self._spiked.add(w.index)
                    fx += w.magnitude
            elif w.active(t_k):
                fx += w.magnitude
        for w in faults.active("sensor_drift", t_k):
            ramp_n = w.magnitude * (t_k - w.start_s)
            fx += ramp_n if w.axis != "vertical" else 0.0
            fz += ramp_n if w.axis != "feed" else 0.0
        for w in faults.active("sensor_bias", t_k):
            fx += w.magnitude if w.axis != "vertical" else 0.0
            fz += w.magnitude if w.axis != "feed" else 0.0
        return fx, fz
