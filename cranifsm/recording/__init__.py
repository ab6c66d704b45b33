"""Recordings of runs: one MCAP file per run, JSON messages with JSON Schemas (Foxglove reads them).

Modules, one job each: ``schemas`` (topics, fields, schemas: the format's contract), ``tick_message``
(a tick as a message, and back as a tick-table row), ``chunk_builder`` (the open chunk's records),
``chunking`` (when a chunk is closed: the crash-safety bound), ``mcap_file`` (the file, its writer
thread, summary and footer), ``writer`` (``Recorder``, what the loop calls), ``run_info`` (start
message and metadata), ``reader`` (reading, cut files too), ``csv_export``, ``errors``. What is made
of a recording (summaries, tables, plots) is in ``cranifsm.reports``.

This package imports nothing heavy at its top level: ``cranifsm.recording.errors`` is cheap to import.
"""
