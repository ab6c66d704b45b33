"""The hybrid controller through the real simulated world: one whole dog procedure at 0.1 mm/s."""

from __future__ import annotations

from pathlib import Path

from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

REPO = Path(__file__).resolve().parents[2]


def test_hybrid_dog_procedure_reaches_done() -> None:
    summary = execute(prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.1, controller="hybrid"))).summary
    assert summary["final_state"] == "done"
    assert summary["faults"] == []
    assert summary["milled_mm"] >= 6.0
    assert not summary["dura_breach"] and not summary["feed_breach"]
    # Loose bounds (the paper's targets are 1.85 % and 1.94 %); the point is a working closed loop.
    assert summary["vertical"]["true_rmse_pct"] < 5.0
    assert summary["feed"]["true_rmse_pct"] < 5.0
