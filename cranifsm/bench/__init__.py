"""The benchmark (``cranifsm bench``): what the control tick costs, measured on the whole pipeline.

- ``measure``: the figures of one run of the benchmark (tick and part times, speed-up, real-time
  pacing, safety reaction) and of one timed short procedure (``--procedure SEED``);
- ``compare``: this run against an earlier ``--json`` report, as ratios (``--compare``);
- ``ab``: this source tree against another one, in interleaved pairs (``--ab DIR``);
- ``timer``: ``PipelineTimer``, the per-part clock the loop marks when the benchmark attaches it.

Importing the package imports none of its modules, so that the loop can import ``timer`` alone.
"""
