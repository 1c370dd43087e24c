"""Put a trained checkpoint into the package as a shipped model: its files, and a card saying
what it is, how it was made and what it measured (darkdrawer.shipped).

    python scripts/ship_models.py NAME --checkpoint RUN --mode free --store STORE \
        --trained-with "darkdrawer train ..." --generated-with "darkdrawer generate ..." \
        --evaluate EVAL.json --evaluated-with "darkdrawer evaluate ..." \
        --drawer RETRIEVE.json --drawer-with "darkdrawer retrieve ..." --band 0.02 [--best]
    python scripts/ship_models.py NAME --drawer RETRIEVE.json --drawer-with "..." --drawer-only

A float16 copy (scripts/half_checkpoint.py) ships as it is, its figures measured on it; the
card says which (``parameters``). EVAL.json is `evaluate --out`'s, RETRIEVE.json `retrieve
--json`'s (200 drawers at p = 3); the check figure (evaluation.retrieval.novel_map on
shipped.check_store) is computed here, and ``--band`` is how far another processor may move
it (measured under scripts/capped-kernels.sh). ``--drawer-only`` replaces a shipped model's
drawer figures alone, measured again after the agent changed (its networks unchanged).
"""

import argparse
import json
import shutil
import tempfile
from pathlib import Path

from safetensors.torch import load_file

import darkdrawer
from darkdrawer import shipped
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.dataset.store import load_episodes, open_store
from darkdrawer.evaluation.retrieval import novel_map
from darkdrawer.jsonio import dumps_json
from darkdrawer.methods.checkpoint import CONFIG_FILE, DIGEST_FILE, F1_FILE, F2_FILE
from darkdrawer.options import RunOptions


def check_value(checkpoint: Path, store: dict) -> float:
    """The check figure of the checkpoint, on a freshly generated check store ``store``
    (GenerateConfig fields)."""
    with tempfile.TemporaryDirectory() as tmp:
        store = generate(GenerateConfig(**store), Path(tmp) / "check.zarr",
                         RunOptions(workers=2), show_progress=False)
        return novel_map(darkdrawer.load_model(checkpoint), load_episodes(store))


def drawer_figures(drawer: dict) -> dict:
    """A card's drawer figures from `retrieve --json`'s result ``drawer``."""
    return {"p": drawer["p"], "trials": drawer["trials"],
            "overall_success": drawer["overall_success"],
            "interval": drawer["intervals"]["overall_success"],
            "identification_accuracy": drawer["identification_accuracy"],
            "grasp_success_given_identified": drawer["grasp_success_given_identified"],
            "failures": drawer["failures"]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("name")
    whole = ("--checkpoint", "--mode", "--store", "--trained-with", "--generated-with",
             "--evaluate", "--evaluated-with", "--band")
    for option in (*whole, "--drawer", "--drawer-with"):
        p.add_argument(option, type=float if option == "--band" else str)
    p.add_argument("--best", action="store_true")
    p.add_argument("--drawer-only", action="store_true")
    args = p.parse_args()
    needed = ("--drawer", "--drawer-with") + (() if args.drawer_only else whole)
    missing = [o for o in needed if getattr(args, o[2:].replace("-", "_")) is None]
    if missing:
        p.error(f"missing {', '.join(missing)}")
    drawer = json.loads(Path(args.drawer).read_text())
    if args.drawer_only:
        path = shipped.MODELS_DIR / args.name / shipped.CARD_FILE
        card = json.loads(path.read_text())
        card["figures"].update(drawer=drawer_figures(drawer), drawer_measured_with=args.drawer_with)
        path.write_text(dumps_json(card) + "\n")
        print(f"{args.name}: drawer figures from {args.drawer}")
        return
    model = darkdrawer.load_model(args.checkpoint)
    attrs = dict(open_store(args.store).attrs)
    results = json.loads(Path(args.evaluate).read_text())
    check = shipped.check_store(args.mode, model.checkpoint.get("aim", "centre"))
    out = shipped.MODELS_DIR / args.name
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for name in (F1_FILE, F2_FILE, CONFIG_FILE, DIGEST_FILE):
        shutil.copy2(Path(model.checkpoint["directory"]) / name, out / name)
    params = {k for k, _ in model.f1.named_parameters()}
    dtype = {str(v.dtype).removeprefix("torch.") for k, v in load_file(
        str(out / F1_FILE)).items() if k in params}
    card = {
        "name": args.name, "method": model.method.name, "mode": args.mode,
        "parameters": "/".join(sorted(dtype)),  # float16: scripts/half_checkpoint.py's copy
        "best_for": args.mode if args.best else None,
        "trained_with": args.trained_with,
        "store": {"path": args.store, "generated_with": args.generated_with,
                  "object_set": attrs["object_set"]["name"],
                  "episodes": int(open_store(args.store)["object"].shape[0]),
                  "attributes_digest": attrs["attributes_digest"]},
        "figures": {
            "table3": {p: row["embedded"][0] for p, row in results["table3"].items()},
            "table3_measured_with": args.evaluated_with,
            "drawer": drawer_figures(drawer),
            "drawer_measured_with": args.drawer_with,
            "check": {"value": check_value(out, check), "band": args.band,
                      "what": shipped.CHECK_FIGURE, "store": check},
        },
        "package_version": darkdrawer.__version__,
    }
    (out / shipped.CARD_FILE).write_text(dumps_json(card) + "\n")
    print(f"shipped {args.name}: {out} ({sum(f.stat().st_size for f in out.iterdir())} bytes)")


if __name__ == "__main__":
    main()
