"""The paper's Tables III and IV (RMSE of the vertical and feed force), for side-by-side comparison."""

from __future__ import annotations

# (species, V_ref mm/s) → (RMSE N, RMSE %), per method.
VERTICAL = {
    "hybrid": {
        ("dog", 0.1): (0.037, 1.85),
        ("dog", 0.2): (0.022, 1.10),
        ("goat", 0.1): (0.011, 0.55),
        ("goat", 0.2): (0.021, 1.05),
    },
    "pid": {
        ("dog", 0.1): (0.402, 20.10),
        ("dog", 0.2): (0.207, 10.35),
        ("goat", 0.1): (0.226, 11.30),
        ("goat", 0.2): (0.196, 9.80),
    },
}
FEED = {
    "hybrid": {
        ("dog", 0.1): (0.097, 1.94),
        ("dog", 0.2): (0.147, 1.47),
        ("goat", 0.1): (0.099, 0.99),
        ("goat", 0.2): (0.133, 0.89),
    },
    "pid": {
        ("dog", 0.1): (0.476, 9.52),
        ("dog", 0.2): (0.833, 8.33),
        ("goat", 0.1): (1.033, 10.33),
        ("goat", 0.2): (1.153, 7.68),
    },
}
SAMPLE_NAMES = {
    "vertical": {("dog", 0.1): "dog1", ("dog", 0.2): "dog2", ("goat", 0.1): "goat1", ("goat", 0.2): "goat2"},
    "feed": {("dog", 0.1): "dog3", ("dog", 0.2): "dog4", ("goat", 0.1): "goat3", ("goat", 0.2): "goat4"},
}
WORST_VERTICAL_PCT = 1.85
WORST_FEED_PCT = 1.94
SETTLE_S = 3.0
