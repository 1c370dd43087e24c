"""The paper's published numbers: the reference every report and comparison prints beside."""

from __future__ import annotations

from typing import Any

# The paper's numbers (accuracies as fractions; Table 3 as [mean, std] over 20 trials).
PAPER: dict[str, Any] = {
    "table1": {"ground_truth_haptics": 0.99, "predicted_haptics": 0.54},
    "table2": {"1": 0.09, "10": 0.14, "100": 0.93, "500": 0.95},
    "table3": {
        "2": {"raw": [0.585, 0.007], "embedded": [0.659, 0.008]},
        "3": {"raw": [0.425, 0.008], "embedded": [0.500, 0.007]},
        "5": {"raw": [0.266, 0.005], "embedded": [0.342, 0.006]},
    },
    "n_train_objects": 11,
}
