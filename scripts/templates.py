"""How much more exploration of each candidate object separates: Table 3 (embedded, and the
touch-query ceiling) of a trained checkpoint on a validation pool with 1, 3 (the paper's) and
10 touch templates per object, k = min(3, templates) nearest neighbours, the paper's draws
(new objects and templates for every query). Prints a Markdown table; ``--out`` keeps JSON.

    python scripts/templates.py runs/scale/shapes-1200x15 data/random-val40.zarr
"""

from __future__ import annotations

import argparse
import json

import darkdrawer  # noqa: F401 - chooses the GL backend before mujoco is imported
from darkdrawer.dataset.store import load_episodes
from darkdrawer.evaluation.tables import table3
from darkdrawer.methods.protocol import novel_episodes
from darkdrawer.methods.registry import load_model
from darkdrawer.methods.training import torch_settings

TEMPLATES = (1, 3, 10)
PS = ("2", "3", "5")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", help="a run folder or checkpoint directory")
    parser.add_argument("pool", help="a store whose objects are all novel (validation)")
    parser.add_argument("--out", help="write the figures here as JSON")
    args = parser.parse_args()
    model = load_model(args.checkpoint)
    pool = load_episodes(args.pool)
    # every count draws from the same episodes: those of objects with more than the most
    flat, counts = novel_episodes(pool, max(TEMPLATES))
    with torch_settings(threads=2):
        spaces = {k: v for k, v in model.table3_spaces(pool, flat).items()
                  if k in ("embedded", "touch_to_touch")}
    out = {}
    print("| templates per object | embedded, p = 2 / 3 / 5 | touch-query ceiling |")
    print("|---|---|---|")
    for n in TEMPLATES:
        t = table3(spaces, counts, ps=tuple(map(int, PS)), n_templates=n, k=min(3, n),
                   seed=0, progress=False)
        out[n] = {s: [t[p][s][0] for p in PS] for s in spaces}
        print(f"| {n} | " + " | ".join(" / ".join(f"{v:.3f}" for v in out[n][s])
                                        for s in spaces) + " |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
