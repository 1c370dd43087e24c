"""How cost grows with the work: generation time against episodes, a drawer trial's time
against p. Measures generation itself (``darkdrawer generate`` at several sizes, one after
another, timed as whole processes) and reads drawer trials' times from ``retrieve --json``
files; draws both into one figure.

    python scripts/scaling.py --episodes 4 20 100 500 --retrieve runs/quiet/*.json \
        --out docs/img/scaling.png --json scaling.json
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def time_generation(episodes: list[int], object_set: str, workers: int) -> list[dict]:
    """Wall seconds of ``darkdrawer generate`` for each episodes-per-object count."""
    out = []
    for e in episodes:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "darkdrawer.cli", "generate", "--set",
                            object_set, "--episodes-per-object", str(e), "--workers",
                            str(workers), "--out", str(Path(tmp) / "s.zarr")], check=True,
                           capture_output=True)
            out.append({"episodes_per_object": e, "seconds": time.perf_counter() - start})
    return out


def main(argv=None) -> int:
    """Measure, read, draw; exit status."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, nargs="*", default=[])
    p.add_argument("--set", default="default")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--retrieve", nargs="*", default=[],
                   help="retrieve --json outputs, NAME-pP.json: one line per NAME")
    p.add_argument("--out", required=True, help="the figure (PNG)")
    p.add_argument("--json", default=None, help="write the figures here too")
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gen = time_generation(args.episodes, args.set, args.workers)
    trials = [(re.sub(r"-p\d+$", "", Path(f).stem), json.loads(Path(f).read_text()))
              for f in args.retrieve]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    if gen:
        objects = {"default": 25}.get(args.set)
        x = [g["episodes_per_object"] * (objects or 1) for g in gen]
        a.loglog(x, [g["seconds"] for g in gen], "o-")
        a.set_xlabel("episodes" if objects else "episodes per object")
        a.set_ylabel("generate, wall s (process)")
        a.set_title(f"generation, {args.set}, {args.workers} workers")
    series: dict = {}
    for key, r in trials:  # one line per file name less its "-pN"
        series.setdefault(key, []).append((r["p"], r["seconds_per_trial"]))
    for key, pts in sorted(series.items()):
        pts.sort()
        b.plot(*zip(*pts, strict=True), "o-", label=key)
    b.set_xlabel("p (objects in the drawer)")
    b.set_ylabel("s / trial")
    b.set_title("a drawer trial, 2 workers")
    if series:
        b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    if args.json:
        Path(args.json).write_text(json.dumps({"generate": gen, "trials": series}, indent=1))
    print(json.dumps({"generate": gen, "trials": series}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
