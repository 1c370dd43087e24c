"""The drawer's result JSONs (`retrieve --json`) as one markdown table, a row each:
identification, grasp given identification and overall success with their Wilson intervals,
the failures by cause, simulation steps and seconds a trial.

    python scripts/drawer_rows.py runs/levers/evidence-n1.json ...
"""

import json
import sys
from pathlib import Path

COLUMNS = ("run", "identification [95 %]", "grasp given id [95 %]", "overall [95 %]",
           "wrong / missed / dropped / other / time / unstable", "sim steps / trial",
           "s / trial")


def rate(result: dict, key: str) -> str:
    """A rate with its interval, to three places."""
    lo, hi = result["intervals"][key]
    return f"{result[key]:.3f} [{lo:.2f}, {hi:.2f}]"


def row(path: Path) -> list[str]:
    """One table row of the result JSON at ``path``."""
    r = json.loads(path.read_text())
    failures = " / ".join(str(n) for n in r["failures"].values())
    return [path.stem, rate(r, "identification_accuracy"),
            rate(r, "grasp_success_given_identified"), rate(r, "overall_success"), failures,
            f"{r['sim_steps_per_trial']:.0f}", f"{r['seconds_per_trial']:.2f}"]


def main(paths: list[str]) -> None:
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for path in paths:
        print("| " + " | ".join(row(Path(path))) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
