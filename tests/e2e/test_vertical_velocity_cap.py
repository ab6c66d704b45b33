"""``limits.vertical_velocity_limit_mm_s`` takes effect, measured in a recording: a dog profile that
tightens it to 0.3 mm/s (its insertion, raise and retraction speeds set to 0.3) never moves the cutter
faster than that along its axis from the start of the insertion to the end of the retraction.

0.3 mm/s again (it was 0.5 while milling's start ran away with such a tight cap: the feed ramped to
its cap in the air before the cut face and met it fast, ``feed_force_limit``); milling now approaches
the face at a bounded speed and starts its ramp at the bone contact (``procedure.phases.milling``).

The speed is read from the recording's tick messages alone: the arm's Jacobian at the recorded joint
positions, its path-frame z row times the joint velocities the gate wrote (``gate_qd_rad_s``) and the
joint velocities the arm reported (``qd_rad_s``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cranifsm.motion.kinematics import geometric_jacobian
from cranifsm.profiles import load_hardware_profile
from cranifsm.recording.reader import load
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import DEFAULT_HARDWARE, REPO_ROOT, RunRequest, prepare

LIMIT_MM_S = 0.3
CAPPED_STATES = ("insertion", "engagement", "milling", "retraction")
ROUNDING = 1e-9
"""Relative: the gate scales the joint velocities so that row · q̇ equals the cap; recomputing the
product from the recorded values may differ by a few float roundings."""
ARM_LAG = 1e-4
"""Relative, for the joint velocities the arm reports: they follow the written ones with the arm's lag
(20 ms), while the row is taken at the joints of the tick they are read in. Over one lag the joints
move by at most ~0.5 mm/s / 0.3 m lever × 20 ms ≈ 3.3e-5 rad, which changes the row's entries by about
that fraction of themselves (their derivatives are of the order of the entries per rad): 1e-4 is three
times that. It does not hide a cap that fails: without the cap the arm moves at 2.2 mm/s here."""


def tightened_dog(tmp_path: Path) -> Path:
    text = (REPO_ROOT / "profiles" / "dog.toml").read_text()
    text = text.replace(
        "[positioning]", f"[limits]\nvertical_velocity_limit_mm_s = {LIMIT_MM_S}\n\n[positioning]"
    )
    text = text.replace(
        "depth_mm = 12.3               # ends 0.3 mm below the lower surface, under the bone's "
        "edge\nspeed_mm_s = 2.0",
        f"depth_mm = 12.3\nspeed_mm_s = {LIMIT_MM_S}",
    )
    text = text.replace(
        "[controller.pid]",
        f"[engagement]\nraise_speed_mm_s = {LIMIT_MM_S}\n\n[retraction]\nspeed_mm_s = {LIMIT_MM_S}\n\n"
        "[controller.pid]",
    )
    assert text.count(f"_mm_s = {LIMIT_MM_S}") == 4, "dog.toml changed: the edits above no longer apply"
    path = tmp_path / "dog_slow.toml"
    path.write_text(text)
    return path


def test_a_tightened_vertical_velocity_limit_holds_along_the_cutters_axis(tmp_path: Path) -> None:
    profile = tightened_dog(tmp_path)
    recording = tmp_path / "run.mcap"
    result = execute(prepare(RunRequest(profile, 0.1)), record_path=recording)
    assert result.summary["final_state"] == "done"

    model = load_hardware_profile(DEFAULT_HARDWARE).arm.model()
    written: list[float] = []
    measured: list[float] = []
    intended: list[float] = []

    def on_tick(start: dict[str, Any], tick: dict[str, Any]) -> None:
        if tick["state"] not in CAPPED_STATES or tick["q_rad"] is None:
            return
        jacobian, _ = geometric_jacobian(model, np.asarray(tick["q_rad"]))
        row_mm_per_rad = jacobian[2] * 1000.0  # the path frame's z is the base frame's (PathFrame)
        if tick["gate_qd_rad_s"] is not None:
            written.append(abs(float(row_mm_per_rad @ np.asarray(tick["gate_qd_rad_s"]))))
        measured.append(abs(float(row_mm_per_rad @ np.asarray(tick["qd_rad_s"]))))
        intended.append(abs(tick["cmd_vertical_velocity_mm_s"]))

    load(recording, on_tick)
    assert written and measured
    # The cap binds: the engagement's force controller asks for more than the limit.
    assert max(intended) > 2 * LIMIT_MM_S
    # What the gate wrote, and what the arm did, stay within it.
    assert max(written) <= LIMIT_MM_S * (1 + ROUNDING)
    assert max(measured) <= LIMIT_MM_S * (1 + ARM_LAG)
