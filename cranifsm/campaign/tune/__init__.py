"""Reproducible controller tuning (``cranifsm tune``): a seeded search over a controller's few gains
that matter.

Each trial is one set of values for the search space's parameters, merged as overrides into every
profile's ``[controller.<name>]`` section (and validated by the controller's settings model), and run
through the campaign's matrix (species × V_ref, this controller) on K *tuning* seeds. Seeds from
``EVALUATION_FIRST_SEED`` (1000) on are the campaign's evaluation seeds and are refused here, so that a
tuned controller is never scored on the seeds it was tuned on.

Score of a trial (lower is better): the mean, over conditions and seeds, of

    max(vertical true_rmse_pct / 1.85, feed true_rmse_pct / 1.94)

(the paper's worst RMSE figures of the proposed method, Tables III and IV, so 1.0 means "as good as the
paper's worst condition"), plus ``PENALTY`` for every run that does not reach ``done``, breaches the
dura or the feed force limit, latches a fault, or raises. The mean, not the worst: the worst run's true
RMSE is often set by what no gain can change (the sensor's drift since the tare makes the true force
differ from the measured one the controller holds), which flattened the search's landscape; the worst
ratio is still reported beside it.

Two methods. ``random`` draws the candidates below. ``coordinate`` is a deterministic coordinate
search: from the current values, each parameter in turn is tried at ×2 and ÷2 (clipped to its bounds),
and the search moves to a neighbour that scores better; passes repeat until one moves nothing or the
trials run out. Random points move every gain at once and rarely beat a hand-set start in nine
dimensions; the coordinate search changes one gain at a time, so each trial says what that gain does.

Trial 0 is always the current values (the profiles' sections over the settings model's defaults), so
the best trial is never worse than what ships. The candidates are drawn with
``numpy.random.default_rng(search_seed)``, uniform or log-uniform within each parameter's bounds, and
rounded to ``SIGNIFICANT_DIGITS`` so that the printed block is exactly what was run: the same command
gives the same result whatever ``--jobs``.

Modules: ``space`` (the search spaces, sampling, neighbours), ``inputs`` (seeds, profiles, the current
values), ``score`` (a run's ratio and problems, a trial's score), ``trial`` (``Trial``, ``TuneResult``),
``search`` (the jobs of each trial, ``tune``, the coordinate search), ``output`` (command line, TOML
block, text). This package's namespace holds their public names.
"""

from cranifsm.campaign.tune.inputs import (
    TUNING_SPECIES,
    TUNING_VREFS_MM_S,
    check_tuning_seeds,
    current_values,
    tuning_profiles,
)
from cranifsm.campaign.tune.output import command_line, format_conditions, format_parameters, toml_block
from cranifsm.campaign.tune.score import PENALTY, condition_rows, run_problems, run_ratio, score_runs
from cranifsm.campaign.tune.search import METHODS, coordinate_search, tune, tuning_jobs
from cranifsm.campaign.tune.space import (
    COORDINATE_FACTOR,
    SEARCH_SPACES,
    SIGNIFICANT_DIGITS,
    Bound,
    Parameters,
    candidates,
    check_space,
    coordinate_neighbours,
    sample,
    search_space,
)
from cranifsm.campaign.tune.trial import Trial, TrialProgress, TuneResult

__all__ = [
    "COORDINATE_FACTOR",
    "METHODS",
    "PENALTY",
    "SEARCH_SPACES",
    "SIGNIFICANT_DIGITS",
    "TUNING_SPECIES",
    "TUNING_VREFS_MM_S",
    "Bound",
    "Parameters",
    "Trial",
    "TrialProgress",
    "TuneResult",
    "candidates",
    "check_space",
    "check_tuning_seeds",
    "command_line",
    "condition_rows",
    "coordinate_neighbours",
    "coordinate_search",
    "current_values",
    "format_conditions",
    "format_parameters",
    "run_problems",
    "run_ratio",
    "sample",
    "score_runs",
    "search_space",
    "toml_block",
    "tune",
    "tuning_jobs",
    "tuning_profiles",
]
