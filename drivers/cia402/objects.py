"""The cutter drive's object dictionary: the indices the driver and the emulator address, and our EDS.

The EDS (``cutter.eds`` beside this file) is the contract with the drive: a real drive is set up to
match it (its PDO mapping is read back and checked at set-up). Velocities on the bus are in the drive's
velocity units; ``cutter.eds`` uses 1 unit = 1 rpm, another drive states its factor in the hardware
profile (``velocity_units_per_rpm``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

EDS_PATH = Path(__file__).with_name("cutter.eds")

DEVICE_TYPE = 0x1000
PRODUCER_HEARTBEAT_TIME = 0x1017
RPDO1_COMMUNICATION = 0x1400
RPDO1_MAPPING = 0x1600
TPDO1_COMMUNICATION = 0x1800
TPDO2_COMMUNICATION = 0x1801
TPDO1_MAPPING = 0x1A00
TPDO2_MAPPING = 0x1A01
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION_CODE = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
VELOCITY_ACTUAL = 0x606C
PROFILE_ACCELERATION = 0x6083
PROFILE_DECELERATION = 0x6084
QUICK_STOP_DECELERATION = 0x6085
DIGITAL_INPUTS = 0x60FD
TARGET_VELOCITY = 0x60FF
SUPPORTED_DRIVE_MODES = 0x6502

CIA402_PROFILE = 402
"""The low word of the device type (0x1000) of every CiA 402 drive."""
PROFILE_VELOCITY_MODE = 3
"""0x6060/0x6061 value of the profile velocity mode."""
SUPPORTS_PROFILE_VELOCITY = 1 << 2
"""0x6502 bit of the profile velocity mode."""
QUICK_STOP_RAMP_THEN_DISABLE = 2
"""0x605A: brake on the quick-stop deceleration (0x6085), then SWITCH ON DISABLED."""
DEFAULT_PEDAL_BIT = 16
"""0x60FD bit of the foot pedal: the first manufacturer-specific input (bits 0-15 are CiA 402's)."""

COB_TPDO1 = 0x180
COB_TPDO2 = 0x280
COB_RPDO1 = 0x200
COB_HEARTBEAT = 0x700
COB_EMCY = 0x080
COB_SDO_TX = 0x580
COB_SDO_RX = 0x600

NMT_OPERATIONAL = 0x05
NMT_PRE_OPERATIONAL = 0x7F
NMT_BOOT_UP = 0x00
NMT_STATE_NAMES = {0x00: "BOOT-UP", 0x04: "STOPPED", 0x05: "OPERATIONAL", 0x7F: "PRE-OPERATIONAL"}

TPDO1_OBJECTS = (STATUSWORD, MODES_OF_OPERATION_DISPLAY, DIGITAL_INPUTS)
TPDO2_OBJECTS = (VELOCITY_ACTUAL, ERROR_CODE)
RPDO1_OBJECTS = (CONTROLWORD, TARGET_VELOCITY)

NOTIFIER_CYCLE_S = 0.1
"""How long python-can's receive thread blocks per wait (canopen's default is 1 s, which is also how long
closing a network can take)."""

NODE_ID_MIN = 1
NODE_ID_MAX = 127


def load_object_dictionary(node_id: int, eds: Path = EDS_PATH) -> Any:
    """Our EDS as a ``canopen.ObjectDictionary`` for ``node_id`` (COB-IDs resolved)."""
    import canopen

    return canopen.import_od(str(eds), node_id)
