"""The control loop (``loop.ControlLoop``) and its parts: the tick's data (``tick``), the read stage
(``sensing``), the clocks (``clock``) and the software-fault glue of simulated runs (``injection``)."""
