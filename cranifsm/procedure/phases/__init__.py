"""Each active state's logic, one module per phase: ``enter(p)`` (its entry action) and ``step(p)``
(its per-tick command). ``p`` is the ``machine.ProcedureModel``; a phase raises ``ProcedureError`` with
its fault code when the procedure cannot go on."""
