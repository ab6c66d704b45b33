"""The CiA 402 power state machine, both sides, as pure functions (no I/O, no clock).

Master side (the driver): ``decode_statusword`` turns a statusword (0x6041) into a ``State``;
``next_controlword`` gives the one controlword (0x6040) that moves the drive one transition toward a
``Target``. The driver sends one per tick, so no tick waits for the drive (canopen's ``BaseNode402``
state setter blocks up to 0.8 s; this never does).

Drive side (the emulator): ``drive_transition`` is the drive's reaction to a controlword, one
transition per drive cycle, and ``statusword_for`` the statusword it reports in a state.

Statusword bits (CiA 402 / IEC 61800-7-201 table "state coding"): 0 ready to switch on, 1 switched on,
2 operation enabled, 3 fault, 4 voltage enabled, 5 quick stop (active low), 6 switch on disabled.
Controlword bits: 0 switch on, 1 enable voltage, 2 quick stop (active low), 3 enable operation,
7 fault reset (a 0 → 1 edge).
"""

from __future__ import annotations

from enum import Enum


class State(Enum):
    """The CiA 402 power states, and ``UNKNOWN`` for a statusword that codes none of them."""

    NOT_READY_TO_SWITCH_ON = "NOT READY TO SWITCH ON"
    SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
    READY_TO_SWITCH_ON = "READY TO SWITCH ON"
    SWITCHED_ON = "SWITCHED ON"
    OPERATION_ENABLED = "OPERATION ENABLED"
    QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
    FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
    FAULT = "FAULT"
    UNKNOWN = "UNKNOWN"


class Target(Enum):
    """Where the driver wants the drive: running, stopped but powered, quick-stopped, or off."""

    OPERATION_ENABLED = "operation enabled"
    SWITCHED_ON = "switched on"
    QUICK_STOP = "quick stop"
    DISABLED = "disabled"


# (mask, value) per state, from the standard's state-coding table.
_STATE_CODING: tuple[tuple[int, int, State], ...] = (
    (0x4F, 0x00, State.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, State.SWITCH_ON_DISABLED),
    (0x6F, 0x21, State.READY_TO_SWITCH_ON),
    (0x6F, 0x23, State.SWITCHED_ON),
    (0x6F, 0x27, State.OPERATION_ENABLED),
    (0x6F, 0x07, State.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, State.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, State.FAULT),
)

SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10

# Controlword commands (the standard's "command coding" table; x bits are sent as 0).
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_DISABLE_OPERATION = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_FAULT_RESET = 0x0080
CW_FAULT_RESET_BIT = 1 << 7

STATE_COMMAND_MASK = 0x008F
"""Controlword bits the power state machine reads (0-3 and 7); the rest are mode-specific."""

FAULT_STATES = frozenset({State.FAULT, State.FAULT_REACTION_ACTIVE})


def decode_statusword(statusword: int) -> State:
    """The power state a statusword codes (``UNKNOWN`` if none: a drive error or a corrupt frame)."""
    for mask, value, state in _STATE_CODING:
        if statusword & mask == value:
            return state
    return State.UNKNOWN


def next_controlword(state: State, target: Target, previous_controlword: int, reset_fault: bool) -> int:
    """The controlword that moves a drive in ``state`` one transition toward ``target``.

    ``previous_controlword`` is the last one sent: a fault reset needs bit 7 low first, so from FAULT
    with ``reset_fault`` the answer is ``CW_FAULT_RESET`` only after a controlword with bit 7 low
    (transition 15 is the 0 → 1 edge), else a bit-7-low command that keeps the drive off. Without
    ``reset_fault`` a faulted drive stays faulted (no automatic restart, IEC 60204-1).

    QUICK STOP ACTIVE is left through SWITCH ON DISABLED (transition 12), never straight back to
    OPERATION ENABLED (16): a quick stop must not be undone by the next ordinary command.
    ``Target.QUICK_STOP`` is the quick-stop command in every state, so ``stop()`` needs no state.
    """
    if target is Target.QUICK_STOP:
        return CW_QUICK_STOP
    if state is State.FAULT:
        if reset_fault and not previous_controlword & CW_FAULT_RESET_BIT:
            return CW_FAULT_RESET
        return CW_DISABLE_VOLTAGE
    if target is Target.DISABLED or state in (
        State.FAULT_REACTION_ACTIVE,
        State.NOT_READY_TO_SWITCH_ON,
        State.QUICK_STOP_ACTIVE,
        State.UNKNOWN,
    ):
        return CW_DISABLE_VOLTAGE
    if state is State.SWITCH_ON_DISABLED:
        return CW_SHUTDOWN  # 2
    if state is State.READY_TO_SWITCH_ON:
        return CW_SWITCH_ON  # 3
    if state is State.SWITCHED_ON:
        return CW_ENABLE_OPERATION if target is Target.OPERATION_ENABLED else CW_SWITCH_ON  # 4 / stay
    # OPERATION ENABLED
    return CW_ENABLE_OPERATION if target is Target.OPERATION_ENABLED else CW_DISABLE_OPERATION  # stay / 5


# ---------------------------------------------------------------------------------------------------
# Drive side


class Command(Enum):
    """A controlword's meaning to the drive's state machine."""

    DISABLE_VOLTAGE = "disable voltage"
    QUICK_STOP = "quick stop"
    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch on"
    ENABLE_OPERATION = "enable operation"
    FAULT_RESET = "fault reset"
    NONE = "none"


def decode_controlword(controlword: int, previous_controlword: int) -> Command:
    """What a controlword commands (bit 7 high without an edge commands nothing: the reset is held)."""
    if controlword & CW_FAULT_RESET_BIT:
        return Command.NONE if previous_controlword & CW_FAULT_RESET_BIT else Command.FAULT_RESET
    if not controlword & 0x02:
        return Command.DISABLE_VOLTAGE
    if not controlword & 0x04:
        return Command.QUICK_STOP
    if not controlword & 0x01:
        return Command.SHUTDOWN
    if not controlword & 0x08:
        return Command.SWITCH_ON
    return Command.ENABLE_OPERATION


_DRIVE_TABLE: dict[tuple[State, Command], State] = {
    (State.SWITCH_ON_DISABLED, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,  # 2
    (State.READY_TO_SWITCH_ON, Command.SWITCH_ON): State.SWITCHED_ON,  # 3
    (State.READY_TO_SWITCH_ON, Command.ENABLE_OPERATION): State.SWITCHED_ON,  # 3 (then 4)
    (State.SWITCHED_ON, Command.ENABLE_OPERATION): State.OPERATION_ENABLED,  # 4
    (State.OPERATION_ENABLED, Command.SWITCH_ON): State.SWITCHED_ON,  # 5
    (State.SWITCHED_ON, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,  # 6
    (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,  # 7
    (State.READY_TO_SWITCH_ON, Command.QUICK_STOP): State.SWITCH_ON_DISABLED,  # 7
    (State.OPERATION_ENABLED, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,  # 8
    (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,  # 9
    (State.SWITCHED_ON, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,  # 10
    (State.SWITCHED_ON, Command.QUICK_STOP): State.SWITCH_ON_DISABLED,  # 10
    (State.OPERATION_ENABLED, Command.QUICK_STOP): State.QUICK_STOP_ACTIVE,  # 11
    (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,  # 12
    (State.FAULT, Command.FAULT_RESET): State.SWITCH_ON_DISABLED,  # 15
}
"""Commanded transitions (numbers as in the standard). 0, 1, 13 and 14 are automatic (see
``drive_transition``); 16 (QUICK STOP ACTIVE → OPERATION ENABLED) exists only for quick-stop option
codes 5-8, and this drive uses 2 (``QUICK_STOP_RAMP_THEN_DISABLE``)."""


def drive_transition(
    state: State,
    controlword: int,
    previous_controlword: int,
    *,
    fault_active: bool,
    stopped: bool,
) -> State:
    """The drive's next state after one cycle.

    ``fault_active``: a fault condition is present (transition 13 from any state, then 14; a fault
    reset while it persists leaves the drive in FAULT). ``stopped``: the motor stands still, which ends
    a quick stop with option code 2 (QUICK STOP ACTIVE → SWITCH ON DISABLED) and a fault reaction.
    """
    if state is State.NOT_READY_TO_SWITCH_ON:
        return State.FAULT_REACTION_ACTIVE if fault_active else State.SWITCH_ON_DISABLED  # 1
    if fault_active and state not in FAULT_STATES:
        return State.FAULT_REACTION_ACTIVE  # 13
    if state is State.FAULT_REACTION_ACTIVE:
        return State.FAULT if stopped else state  # 14
    command = decode_controlword(controlword, previous_controlword)
    if state is State.FAULT and fault_active:
        return state
    nxt = _DRIVE_TABLE.get((state, command))
    if nxt is not None:
        return nxt
    if state is State.QUICK_STOP_ACTIVE and stopped:
        return State.SWITCH_ON_DISABLED  # 12, automatic at standstill (option code 2)
    return state


_STATUS_BITS = {
    State.NOT_READY_TO_SWITCH_ON: 0x00,
    State.SWITCH_ON_DISABLED: 0x40,
    State.READY_TO_SWITCH_ON: 0x21,
    State.SWITCHED_ON: 0x23,
    State.OPERATION_ENABLED: 0x27,
    State.QUICK_STOP_ACTIVE: 0x07,
    State.FAULT_REACTION_ACTIVE: 0x0F,
    State.FAULT: 0x08,
}


def statusword_for(state: State, *, voltage_enabled: bool = True, target_reached: bool = False) -> int:
    """The statusword a drive in ``state`` reports (remote bit set: it obeys the bus)."""
    if state is State.UNKNOWN:
        raise ValueError("a drive is never in the UNKNOWN state")
    word = _STATUS_BITS[state] | SW_REMOTE
    if voltage_enabled and state not in (State.NOT_READY_TO_SWITCH_ON, State.SWITCH_ON_DISABLED):
        word |= SW_VOLTAGE_ENABLED
    if target_reached:
        word |= SW_TARGET_REACHED
    return word
