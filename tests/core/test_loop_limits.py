"""The loop's own limit: a procedure that outlasts ``max_duration_s`` of loop time is an error, named."""

from __future__ import annotations

from pathlib import Path

import pytest

from cranifsm.loop.loop import LoopOptions, RunTimeoutError
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare


def test_a_run_past_its_maximum_duration_raises_and_names_the_state(dog_profile: Path) -> None:
    with pytest.raises(RunTimeoutError, match=r"procedure still in 'positioning' after 1 s"):
        execute(prepare(RunRequest(dog_profile, 0.1)), options=LoopOptions(max_duration_s=1.0))
