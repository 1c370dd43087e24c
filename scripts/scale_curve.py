"""How far shape variety and scale carry: joint-sequence trained on N random shapes, its
validation score (random-val40, on which the training budget was chosen), Table 3 at p = 3 on
the default novel objects and on the 40 third-party test meshes, with the touch-query ceiling
there, against N. Reads each run's ``results.json`` (reproduce) and ``third-party.json``
(evaluate --novel-data data/random40.zarr --out), prints a Markdown table and draws the figure.

    python scripts/scale_curve.py runs/scale/shapes-*x* --out docs/img/scale.png
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path


def point(run: Path) -> dict:
    """One run's figures: shapes, episodes per shape, chosen steps, scores."""
    n, e = map(int, re.search(r"(\d+)x(\d+)$", run.name).groups())
    r = json.loads((run / "results.json").read_text())
    tp = json.loads((run / "third-party.json").read_text())
    emb = lambda t, p: t["table3"][p]["embedded"][0]  # noqa: E731
    return {"shapes": n, "episodes_per_shape": e, "steps": r["selection"]["chosen"].get("steps"),
            "validation": r["selection"]["score"],
            "candidates": {str(c["settings"].get("steps")): c["score"]
                           for c in r["selection"]["candidates"]},
            "default": [emb(r, p) for p in ("2", "3", "5")],
            "third_party": [emb(tp, p) for p in ("2", "3", "5")],
            "ceiling": [tp["table3"][p]["touch_to_touch"][0] for p in ("2", "3", "5")],
            "train_seconds": r["timing_seconds"]["train"]}


def main(argv=None) -> int:
    """Read, print, draw; exit status."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    points = sorted((point(r) for r in args.runs), key=lambda x: (x["shapes"],
                                                                   x["episodes_per_shape"]))
    f = lambda v: " / ".join(f"{x:.3f}" for x in v)  # noqa: E731
    print("| shapes x episodes | steps chosen (val 420 / 1680) | validation | default novel, "
          "p = 2 / 3 / 5 | third-party, p = 2 / 3 / 5 | third-party ceiling |")
    print("|---|---|---|---|---|---|")
    for x in points:
        c = x["candidates"]
        print(f"| {x['shapes']:,} x {x['episodes_per_shape']} | {x['steps']} ({c.get('420', 0):.3f}"
              f" / {c.get('1680', 0):.3f}) | {x['validation']:.3f} | {f(x['default'])} | "
              f"{f(x['third_party'])} | {f(x['ceiling'])} |")
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(10, 4.2))
    for e in sorted({x["episodes_per_shape"] for x in points}):
        sub = [x for x in points if x["episodes_per_shape"] == e]
        n = [x["shapes"] for x in sub]
        style = "-o" if e == max(x["episodes_per_shape"] for x in points) else "--s"
        ax.plot(n, [x["validation"] for x in sub], style, color="C0",
                label=f"validation, random-val40 ({e} episodes a shape)")
        ax.plot(n, [x["default"][1] for x in sub], style, color="C1",
                label=f"default novel objects, p = 3 ({e})")
        ax.plot(n, [x["third_party"][1] for x in sub], style, color="C2",
                label=f"third-party test meshes, p = 3 ({e})")
        ax.plot(n, [x["ceiling"][1] for x in sub], ":", color="C2", marker=style[-1],
                label=f"third-party touch-query ceiling, p = 3 ({e})")
    ax.axhline(0.90, color="grey", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xlabel("training shapes (shapes:N)")
    ax.set_ylabel("accuracy (k-NN, embedded)")
    ax.set_title("joint-sequence against the number of training shapes")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    (args.out.with_suffix(".json")).write_text(json.dumps(points, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
