"""The paper's experiment matrix on the simulated world: campaigns of procedures, the paper's tables and
figures, and parameter tuning on seeds disjoint from the evaluation seeds."""
