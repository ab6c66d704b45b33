"""The range of every numeric key of an animal profile and a hardware profile, and why.

Ranges span what a real craniotomy set-up can have (the animals' skulls, the surgeon's practice, the arms
and sensors on the market), and keep every run finite and bounded in time: the slowest accepted motions
still bring the cutter to the skull and out again within minutes of simulated time. Skull ranges are the
scenario's (``drivers.scenario_ranges``). The safety limits' ranges end at the hard limit of
``safety.limits``: a profile may tighten a limit, never loosen it.
"""

from __future__ import annotations

from drivers.bounds import Range
from safety import limits as hard

TIGHTEN_ONLY = "profiles may only tighten the safety layer's hard limits"


def _tighten(hard_limit: float, unit: str, *, upper: bool) -> str:
    side = "larger" if upper else "lower"
    return f"a {side} value loosens the hard limit of {hard_limit} {unit}; {TIGHTEN_ONLY}"


# ---- [forces] ------------------------------------------------------------------------------------
VERTICAL_DESIRED_N = Range(
    0.1, 5.0, "N",
    "the sheath's press on the lower surface: 2 N in practice; above 5 N presses far harder than "
    "clinical practice, below 0.1 N is within a sensor's noise",
)  # fmt: skip
VREF_MM_S = Range(
    0.01, hard.FEED_VELOCITY_LIMIT_MM_S, "mm/s",
    "reference feed velocity: the paper mills at 0.1-0.2 mm/s; never above the feed-velocity limit",
)  # fmt: skip
FEED_DESIRED_N = Range(
    0.5, hard.FEED_FORCE_LIMIT_N, "N",
    "desired feed force: 5-15 N for dog and goat; below the feed-force limit (30 N)",
    high_open=True,
)  # fmt: skip

# ---- [limits] ------------------------------------------------------------------------------------
FEED_FORCE_LIMIT_N = Range(
    1.0, hard.FEED_FORCE_LIMIT_N, "N", "below 1 N no bone can be milled",
    note=_tighten(hard.FEED_FORCE_LIMIT_N, "N", upper=True),
)  # fmt: skip
VERTICAL_FORCE_LIMIT_N = Range(
    hard.VERTICAL_FORCE_LIMIT_N, -0.5, "N",
    "the dura-side limit; closer to zero than -0.5 N trips on the sensor's noise",
    note=_tighten(hard.VERTICAL_FORCE_LIMIT_N, "N", upper=False),
)  # fmt: skip
FEED_VELOCITY_LIMIT_MM_S = Range(
    0.01, hard.FEED_VELOCITY_LIMIT_MM_S, "mm/s", "the slowest reference feed is 0.01 mm/s",
    note=_tighten(hard.FEED_VELOCITY_LIMIT_MM_S, "mm/s", upper=True),
)  # fmt: skip
VERTICAL_VELOCITY_LIMIT_MM_S = Range(
    0.1, hard.VERTICAL_VELOCITY_LIMIT_MM_S, "mm/s",
    "the force loop needs room to follow a 1 mm uneven surface",
    note=_tighten(hard.VERTICAL_VELOCITY_LIMIT_MM_S, "mm/s", upper=True),
)  # fmt: skip
VERTICAL_TRAVEL_LIMIT_MM = Range(
    0.1, hard.VERTICAL_TRAVEL_LIMIT_MM, "mm", "a skull's lower surface is uneven by about 1 mm",
    note=_tighten(hard.VERTICAL_TRAVEL_LIMIT_MM, "mm", upper=True),
)  # fmt: skip
VERTICAL_DESCENT_LIMIT_MM = Range(
    0.1, hard.VERTICAL_DESCENT_LIMIT_MM, "mm", "below 0.1 mm the sheath cannot follow the surface",
    note=_tighten(hard.VERTICAL_DESCENT_LIMIT_MM, "mm", upper=True),
)  # fmt: skip
JOINT_VELOCITY_LIMIT_RAD_S = Range(
    0.01, hard.JOINT_VELOCITY_LIMIT_RAD_S, "rad/s", "the slowest joint motion that still positions the arm",
    note=_tighten(hard.JOINT_VELOCITY_LIMIT_RAD_S, "rad/s", upper=True),
)  # fmt: skip
LOOP_GAP_LIMIT_MS = Range(
    1.0, 1000.0, "ms",
    "the longest gap between two commands that is not loop_overrun; at most the gap derived from the "
    "profile's feed set-points and limits (safety.overrun), which a larger value would loosen",
)  # fmt: skip

# ---- [positioning] -------------------------------------------------------------------------------
APPROACH_HEIGHT_MM = Range(
    0.5, 100.0, "mm", "above the entry point; must clear the skull (at most 40 mm thick)"
)
POSITIONING_SPEED_MM_S = Range(
    5.0, 100.0, "mm/s",
    "a free-space move near an animal: arms do 50-250 mm/s; 5 mm/s crosses a 1 m reach in 200 s",
)  # fmt: skip
POSITIONING_ACCELERATION_MM_S2 = Range(5.0, 500.0, "mm/s²", "gentle (5) to brisk (500) arm moves")
SETTLE_S = Range(0.0, 10.0, "s", "waiting for the arm to come to rest: 0.1-1 s real")
TARE_SAMPLES = Range(
    1, 2000, "samples", "force samples averaged for the tare: 2000 is 10 s at 200 Hz", integer=True
)
ARRIVAL_TOLERANCE_MM = Range(0.01, 5.0, "mm", "the arm's repeatability (0.03-0.1 mm) to a coarse 5 mm")

# ---- [insertion] ---------------------------------------------------------------------------------
INSERTION_DEPTH_MM = Range(0.5, 101.0, "mm", "the approach height plus at most 1 mm below the lower surface")
AXIAL_SPEED_MM_S = Range(
    0.1, hard.VERTICAL_VELOCITY_LIMIT_MM_S, "mm/s",
    "speed along the cutter's axis in bone: up to the vertical-velocity limit; 0.1 mm/s descends "
    "100 mm in 1000 s at worst",
)  # fmt: skip
SLOWDOWN_S = Range(0.01, 5.0, "s", "the exponential approach to a target height: tens of ms to s")
CONTACT_LIMIT_N = Range(0.1, 10.0, "N", "unexpected contact while descending: above the sensor's noise")

# ---- [engagement] --------------------------------------------------------------------------------
SPINDLE_SPEED_RPM = Range(
    1000.0, 100_000.0, "rpm", "craniotomes turn 40,000-90,000 rpm (Midas Rex, Anspach); 100,000 margin"
)
AT_SPEED_FRACTION = Range(0.5, 1.0, "", "share of the set speed that counts as at speed", low_open=True)
SPINDLE_TIMEOUT_S = Range(0.1, 60.0, "s", "spin-up of a craniotome: 0.2-3 s")
PEDAL_TIMEOUT_S = Range(0.1, 600.0, "s", "time the supervisor has to press the pedal")
RAISE_SPEED_MM_S = AXIAL_SPEED_MM_S
CONTACT_FRACTION = Range(
    0.0, 1.0, "", "share of the vertical set-point at which force control takes over", low_open=True,
    high_open=True,
)  # fmt: skip
MAX_RAISE_MM = Range(0.1, 5.0, "mm", "rise to find the lower surface: the sheath's reach under the bone")
SETTLE_BAND_PCT = Range(0.1, 50.0, "%", "settling band around the vertical set-point")
ENGAGEMENT_TIMEOUT_S = Range(0.1, 120.0, "s", "time allowed to engage")

# ---- [retraction] --------------------------------------------------------------------------------
UNLOAD_FORCE_N = Range(0.0, 2.0, "N", "vertical force to unload the sheath to before leaving")
MAX_UNLOAD_MM = Range(0.01, 2.0, "mm", "the unload's travel")
BACKTRACK_TO_MM = Range(-5.0, 0.0, "mm", "path position to go back to after a fault: in the burr hole")
EXIT_BEYOND_PATH_MM = Range(0.0, 5.0, "mm", "how far into the end hole after a completed path")

# ---- [controller.resolved_rate] ------------------------------------------------------------------
RESOLVED_RATE_GAIN_PER_S = Range(
    0.1, 200.0, "1/s", "pose-error gain: well below the 1 kHz sample rate of the fastest arms"
)

# ---- hardware profile ------------------------------------------------------------------------------
LOOP_RATE_HZ = Range(
    50.0, 1000.0, "Hz",
    "the control loop: arms take commands at 125 Hz (UR CB3) to 1 kHz (Franka, KUKA FRI); below 50 Hz "
    "the force loop cannot follow the arm's 0.02 s lag",
)  # fmt: skip
LINK_M = Range(-2.0, 2.0, "m", "DH link lengths and offsets: the largest arms reach 1.3-1.8 m")
ANGLE_DEG = Range(-720.0, 720.0, "°", "DH angles and joint limits: continuous joints turn ±2 turns")
JOINT_MAX_VELOCITY_DEG_S = Range(
    1.0, 720.0, "°/s", "joint speed: 80-180 °/s (KUKA, Franka), UR wrists 360 °/s"
)
TOOL_OFFSET_M = Range(-0.5, 0.5, "m", "the sheath tip from the flange: a craniotome is 0.1-0.3 m long")
ARM_TIME_CONSTANT_S = Range(
    0.001, 1.0, "s", "the arm's joint-velocity lag: 0.01-0.05 s for UR, Franka and KUKA arms"
)
ENTRY_POINT_M = Range(-2.0, 2.0, "m", "the burr hole in the arm's base frame: within the arm's reach")
FEED_DIRECTION = Range(-1000.0, 1000.0, "", "a direction: any length, normalised on loading")

# ---- hardware profile [channels]: the force channels' stated accuracy ------------------------------
FT_NOISE_N = Range(0.0, 5.0, "N", "F/T sensor noise (std per axis): 0.01-0.1 N for ATI, Bota and the like")
FT_RESOLUTION_N = Range(0.0, 2.0, "N", "F/T sensor resolution: 1/160-1/8 N; 0 for a float output")
FT_DRIFT_N_PER_MIN = Range(0.0, 5.0, "N/min", "F/T sensor drift: 0.01-0.1 N/min once warm")
FT_LATENCY_S = Range(
    0.0, 0.1, "s", "F/T sample age at the loop: 0.5-5 ms over EtherCAT/Ethernet, tens of ms is a slow link"
)
ARM_NOISE_N = Range(
    0.0, 20.0, "N", "the arm's force estimate noise: 0.2-1 N (flange sensor), 1-5 N (joint torques)"
)
ARM_BIAS_N = Range(0.0, 20.0, "N", "the arm's force estimate bias (std over runs): 0.5-5 N")
ARM_LATENCY_S = Range(0.0, 0.1, "s", "the arm estimate's age: 1-8 ms (RTDE at 500 Hz, FCI at 1 kHz)")

# ---- hardware profile [mount]: the F/T sensor on the flange and the tool below it -------------------
MOUNT_ANGLE_DEG = Range(
    -180.0, 180.0, "°",
    "roll, pitch, yaw of the sensor's axes about the flange's x, y, z: every rotation has angles "
    "within ±180°",
)  # fmt: skip
MOUNT_OFFSET_MM = Range(
    -200.0, 200.0, "mm",
    "the sensor's origin in the flange frame: a sensor with its adapters is 10-60 mm thick (ATI Mini45 "
    "16 mm, Bota SensONE 40 mm); 200 mm is a long extension",
)  # fmt: skip
TOOL_MASS_KG = Range(
    0.1, 5.0, "kg",
    "the tool below the sensor: a craniotome with its holder weighs 0.2-2 kg; 5 kg (49 N) already "
    "takes a third of a Mini45's range before any contact force",
)  # fmt: skip
TOOL_CENTRE_OF_MASS_MM = Range(
    -300.0, 300.0, "mm", "the tool's centre of mass in the sensor frame: within a 0.1-0.3 m craniotome"
)
