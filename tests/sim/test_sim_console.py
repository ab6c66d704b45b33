"""The simulated operator console: latched button presses and the e-stop level."""

from __future__ import annotations

import threading

from simrig import make_rig, scenario


def test_presses_are_latched_until_read_then_cleared() -> None:
    rig = make_rig()
    state = rig.console.read()
    assert not (state.confirm_requested or state.abort_requested or state.estop_pressed)
    rig.console.press_confirm()
    rig.step()
    rig.step()  # a press survives ticks until it is read
    state = rig.console.read()
    assert state.confirm_requested and not state.abort_requested
    assert state.t_s == rig.world.t_s
    assert not rig.console.read().confirm_requested  # read once, then cleared


def test_presses_from_another_thread() -> None:
    rig = make_rig()
    presser = threading.Thread(target=lambda: (rig.console.press_abort(), rig.console.press_confirm()))
    presser.start()
    presser.join()
    state = rig.console.read()
    assert state.abort_requested and state.confirm_requested


def test_estop_level_follows_its_fault() -> None:
    rig = make_rig(
        scenario=scenario(faults=[{"kind": "estop", "phase": "insertion", "at_s": 0.1, "duration_s": 0.2}])
    )
    rig.world.enter_phase("insertion", 0.0)
    levels = []
    for _ in range(80):
        levels.append(rig.console.read().estop_pressed)
        rig.step()
    # Pressed for ticks at 0.1 s … 0.295 s (20, 21, … 59), released from 0.3 s on.
    assert levels == [False] * 20 + [True] * 40 + [False] * 20
