"""The CiA 402 power state machine, against the standard's tables.

The statusword decoding is checked for all 65,536 words against canopen's own state table (an
independent transcription of the same standard); the master's controlwords against the standard's
transition list, every (state, target) pair; the drive side against the transition table, every
(state, command) pair; and the two sides together: from every state the master reaches every target
through legal transitions only, one per tick.
"""

from __future__ import annotations

import itertools

import pytest
from canopen.profiles.p402 import State402
from hypothesis import given
from hypothesis import strategies as st

from drivers.cia402.statemachine import (
    CW_DISABLE_OPERATION,
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_QUICK_STOP,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    FAULT_STATES,
    Command,
    State,
    Target,
    decode_controlword,
    decode_statusword,
    drive_transition,
    next_controlword,
    statusword_for,
)

S = State
DRIVE_STATES = [s for s in State if s is not State.UNKNOWN]

# The standard's transitions (IEC 61800-7-201 / CiA 402 figure "state machine"), by number.
LEGAL_TRANSITIONS = {
    (S.NOT_READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED): 1,
    (S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON): 2,
    (S.READY_TO_SWITCH_ON, S.SWITCHED_ON): 3,
    (S.SWITCHED_ON, S.OPERATION_ENABLED): 4,
    (S.OPERATION_ENABLED, S.SWITCHED_ON): 5,
    (S.SWITCHED_ON, S.READY_TO_SWITCH_ON): 6,
    (S.READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED): 7,
    (S.OPERATION_ENABLED, S.READY_TO_SWITCH_ON): 8,
    (S.OPERATION_ENABLED, S.SWITCH_ON_DISABLED): 9,
    (S.SWITCHED_ON, S.SWITCH_ON_DISABLED): 10,
    (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE): 11,
    (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED): 12,
    (S.FAULT_REACTION_ACTIVE, S.FAULT): 14,
    (S.FAULT, S.SWITCH_ON_DISABLED): 15,
    (S.QUICK_STOP_ACTIVE, S.OPERATION_ENABLED): 16,
}

TARGET_STATE = {
    Target.OPERATION_ENABLED: S.OPERATION_ENABLED,
    Target.SWITCHED_ON: S.SWITCHED_ON,
    Target.DISABLED: S.SWITCH_ON_DISABLED,
}


def test_every_statusword_decodes_as_canopens_state_table_says() -> None:
    names = {s.value: s for s in State}
    for word in range(0x10000):
        expected = S.UNKNOWN
        for name, (mask, value) in State402.SW_MASK.items():
            if word & mask == value:
                expected = names[name]
                break
        assert decode_statusword(word) is expected, hex(word)


@pytest.mark.parametrize("state", DRIVE_STATES)
def test_the_drives_statusword_decodes_to_its_state(state: State) -> None:
    for reached in (False, True):
        assert decode_statusword(statusword_for(state, target_reached=reached)) is state


def test_unknown_is_never_reported_by_a_drive() -> None:
    with pytest.raises(ValueError):
        statusword_for(S.UNKNOWN)


# (state, target) -> the controlword the master sends, written out from the standard's command table.
MASTER_TABLE = {
    (S.SWITCH_ON_DISABLED, Target.OPERATION_ENABLED): CW_SHUTDOWN,
    (S.READY_TO_SWITCH_ON, Target.OPERATION_ENABLED): CW_SWITCH_ON,
    (S.SWITCHED_ON, Target.OPERATION_ENABLED): CW_ENABLE_OPERATION,
    (S.OPERATION_ENABLED, Target.OPERATION_ENABLED): CW_ENABLE_OPERATION,
    (S.QUICK_STOP_ACTIVE, Target.OPERATION_ENABLED): CW_DISABLE_VOLTAGE,
    (S.SWITCH_ON_DISABLED, Target.SWITCHED_ON): CW_SHUTDOWN,
    (S.READY_TO_SWITCH_ON, Target.SWITCHED_ON): CW_SWITCH_ON,
    (S.SWITCHED_ON, Target.SWITCHED_ON): CW_SWITCH_ON,
    (S.OPERATION_ENABLED, Target.SWITCHED_ON): CW_DISABLE_OPERATION,
    (S.QUICK_STOP_ACTIVE, Target.SWITCHED_ON): CW_DISABLE_VOLTAGE,
}


@pytest.mark.parametrize("state", list(State))
@pytest.mark.parametrize("target", list(Target))
def test_next_controlword_for_every_state_and_target(state: State, target: Target) -> None:
    got = next_controlword(state, target, previous_controlword=0, reset_fault=False)
    if target is Target.QUICK_STOP:
        assert got == CW_QUICK_STOP
    elif (state, target) in MASTER_TABLE:
        assert got == MASTER_TABLE[(state, target)]
    else:  # off, faulted, not ready, unknown: keep the power off, bit 7 low
        assert got == CW_DISABLE_VOLTAGE


def test_our_commands_are_canopens_for_the_same_transitions() -> None:
    names = {s.value: s for s in State}
    for (start, end), controlword in State402.TRANSITIONTABLE.items():
        if start not in names or end not in names:
            continue
        ours = {
            (S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON): CW_SHUTDOWN,
            (S.READY_TO_SWITCH_ON, S.SWITCHED_ON): CW_SWITCH_ON,
            (S.SWITCHED_ON, S.OPERATION_ENABLED): CW_ENABLE_OPERATION,
            (S.OPERATION_ENABLED, S.SWITCHED_ON): CW_DISABLE_OPERATION,
            (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE): CW_QUICK_STOP,
            (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED): CW_DISABLE_VOLTAGE,
            (S.FAULT, S.SWITCH_ON_DISABLED): CW_FAULT_RESET,
        }.get((names[start], names[end]))
        if ours is not None:
            assert ours == controlword, (start, end)


def test_fault_reset_is_an_edge_of_bit_7() -> None:
    assert (
        next_controlword(S.FAULT, Target.SWITCHED_ON, CW_DISABLE_VOLTAGE, reset_fault=True) == CW_FAULT_RESET
    )
    # bit 7 still high from the last reset: first low, then the next call makes the edge
    low = next_controlword(S.FAULT, Target.SWITCHED_ON, CW_FAULT_RESET, reset_fault=True)
    assert not low & 0x80
    assert next_controlword(S.FAULT, Target.SWITCHED_ON, low, reset_fault=True) == CW_FAULT_RESET
    # without the request a faulted drive stays faulted (no automatic restart)
    assert next_controlword(S.FAULT, Target.OPERATION_ENABLED, 0, reset_fault=False) == CW_DISABLE_VOLTAGE


# ---- drive side -------------------------------------------------------------------------------------

# A controlword per command, as the standard codes them (x bits 0).
COMMAND_WORDS = {
    Command.DISABLE_VOLTAGE: CW_DISABLE_VOLTAGE,
    Command.QUICK_STOP: CW_QUICK_STOP,
    Command.SHUTDOWN: CW_SHUTDOWN,
    Command.SWITCH_ON: CW_SWITCH_ON,
    Command.ENABLE_OPERATION: CW_ENABLE_OPERATION,
    Command.FAULT_RESET: CW_FAULT_RESET,
}

DRIVE_TABLE = {
    (S.SWITCH_ON_DISABLED, Command.SHUTDOWN): S.READY_TO_SWITCH_ON,
    (S.READY_TO_SWITCH_ON, Command.SWITCH_ON): S.SWITCHED_ON,
    (S.READY_TO_SWITCH_ON, Command.ENABLE_OPERATION): S.SWITCHED_ON,
    (S.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,
    (S.READY_TO_SWITCH_ON, Command.QUICK_STOP): S.SWITCH_ON_DISABLED,
    (S.SWITCHED_ON, Command.ENABLE_OPERATION): S.OPERATION_ENABLED,
    (S.SWITCHED_ON, Command.SHUTDOWN): S.READY_TO_SWITCH_ON,
    (S.SWITCHED_ON, Command.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,
    (S.SWITCHED_ON, Command.QUICK_STOP): S.SWITCH_ON_DISABLED,
    (S.OPERATION_ENABLED, Command.SWITCH_ON): S.SWITCHED_ON,
    (S.OPERATION_ENABLED, Command.SHUTDOWN): S.READY_TO_SWITCH_ON,
    (S.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,
    (S.OPERATION_ENABLED, Command.QUICK_STOP): S.QUICK_STOP_ACTIVE,
    (S.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,
    (S.FAULT, Command.FAULT_RESET): S.SWITCH_ON_DISABLED,
}


@pytest.mark.parametrize("word", range(0x100))
def test_every_controlword_low_byte_decodes_per_the_command_table(word: int) -> None:
    got = decode_controlword(word, previous_controlword=0)
    if word & 0x80:
        expected = Command.FAULT_RESET
    elif not word & 0x02:
        expected = Command.DISABLE_VOLTAGE
    elif not word & 0x04:
        expected = Command.QUICK_STOP
    elif not word & 0x01:
        expected = Command.SHUTDOWN
    elif not word & 0x08:
        expected = Command.SWITCH_ON
    else:
        expected = Command.ENABLE_OPERATION
    assert got is expected
    if word & 0x80:  # bit 7 held high is no new reset
        assert decode_controlword(word, previous_controlword=0x80) is Command.NONE


@pytest.mark.parametrize("state", DRIVE_STATES)
@pytest.mark.parametrize("command", list(COMMAND_WORDS))
def test_drive_transition_for_every_state_and_command(state: State, command: Command) -> None:
    got = drive_transition(state, COMMAND_WORDS[command], 0, fault_active=False, stopped=False)
    if state is S.NOT_READY_TO_SWITCH_ON:
        assert got is S.SWITCH_ON_DISABLED  # 1, automatic
    else:
        assert got is DRIVE_TABLE.get((state, command), state)
    if got is not state:
        assert (state, got) in LEGAL_TRANSITIONS


@pytest.mark.parametrize("state", DRIVE_STATES)
def test_a_fault_enters_fault_reaction_from_every_state_and_persists_through_a_reset(state: State) -> None:
    got = drive_transition(state, CW_ENABLE_OPERATION, 0, fault_active=True, stopped=False)
    assert got is (state if state in FAULT_STATES else S.FAULT_REACTION_ACTIVE)  # 13
    reaction = drive_transition(S.FAULT_REACTION_ACTIVE, 0, 0, fault_active=True, stopped=True)
    assert reaction is S.FAULT  # 14 once the motor stands
    assert drive_transition(S.FAULT, CW_FAULT_RESET, 0, fault_active=True, stopped=True) is S.FAULT


def test_quick_stop_ends_in_switch_on_disabled_at_standstill() -> None:
    assert drive_transition(
        S.QUICK_STOP_ACTIVE, CW_QUICK_STOP, CW_QUICK_STOP, fault_active=False, stopped=False
    ) is (S.QUICK_STOP_ACTIVE)
    assert drive_transition(
        S.QUICK_STOP_ACTIVE, CW_QUICK_STOP, CW_QUICK_STOP, fault_active=False, stopped=True
    ) is (S.SWITCH_ON_DISABLED)


# ---- both sides together ----------------------------------------------------------------------------


def _run(state: State, target: Target, ticks: int, reset_fault: bool) -> list[State]:
    """Master and drive, one controlword and one drive cycle per tick (motor at rest)."""
    path = [state]
    previous = 0
    for _ in range(ticks):
        controlword = next_controlword(state, target, previous, reset_fault)
        state = drive_transition(state, controlword, previous, fault_active=False, stopped=True)
        previous = controlword
        path.append(state)
    return path


@pytest.mark.parametrize("start", DRIVE_STATES)
@pytest.mark.parametrize("target", [Target.OPERATION_ENABLED, Target.SWITCHED_ON, Target.DISABLED])
def test_every_target_is_reached_from_every_state_by_legal_steps(start: State, target: Target) -> None:
    path = _run(start, target, ticks=8, reset_fault=True)
    assert path[-1] is TARGET_STATE[target], path
    assert path.index(TARGET_STATE[target]) <= 5, path  # at most 5 transitions (fault → … → enabled)
    for a, b in itertools.pairwise(path):
        assert a is b or (a, b) in LEGAL_TRANSITIONS, (a, b)


def test_a_faulted_drive_is_not_restarted_without_a_reset_request() -> None:
    assert set(_run(S.FAULT, Target.OPERATION_ENABLED, ticks=10, reset_fault=False)) == {S.FAULT}


@given(
    statusword=st.integers(0, 0xFFFF),
    target=st.sampled_from(list(Target)),
    previous=st.integers(0, 0xFFFF),
    reset=st.booleans(),
)
def test_fuzz_master_never_sends_an_undefined_command(
    statusword: int, target: Target, previous: int, reset: bool
) -> None:
    state = decode_statusword(statusword)
    word = next_controlword(state, target, previous, reset)
    assert word in {
        CW_DISABLE_VOLTAGE,
        CW_QUICK_STOP,
        CW_SHUTDOWN,
        CW_SWITCH_ON,
        CW_ENABLE_OPERATION,
        CW_FAULT_RESET,
    }
    if word == CW_FAULT_RESET:  # only as an edge, only when asked, only from FAULT
        assert state is S.FAULT and reset and not previous & 0x80
    if state is not S.OPERATION_ENABLED and state is not S.SWITCHED_ON:
        assert word != CW_ENABLE_OPERATION  # never skips a state toward running


@given(
    state=st.sampled_from(DRIVE_STATES),
    controlword=st.integers(0, 0xFFFF),
    previous=st.integers(0, 0xFFFF),
    fault=st.booleans(),
    stopped=st.booleans(),
)
def test_fuzz_drive_only_takes_legal_transitions(
    state: State, controlword: int, previous: int, fault: bool, stopped: bool
) -> None:
    got = drive_transition(state, controlword, previous, fault_active=fault, stopped=stopped)
    assert got is state or (state, got) in LEGAL_TRANSITIONS or got is S.FAULT_REACTION_ACTIVE
