"""A run's wiring: the request and its validation (``request``), the hardware (``devices``), the one
pipeline (``pipeline.build_pipeline``) and the run with its recording and summary (``execute``)."""
