"""The operator scripts, run as files (``scripts/tare_check.py ...``); a package only so that import-linter
can check that they import the public API (``cranifsm.api``) alone."""
