"""The split of seeds between tuning and evaluation, so that a controller is never scored on the seeds
it was tuned on (``cranifsm tune`` refuses seeds from here on; ``cranifsm campaign`` starts here)."""

from __future__ import annotations

EVALUATION_FIRST_SEED = 1000
"""Campaign seeds from here on are evaluation seeds; tuning uses seeds below it."""
