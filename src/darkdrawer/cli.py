"""The ``darkdrawer`` command line: each command parses its arguments and calls the library."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import darkdrawer  # noqa: F401  (chooses the GL backend before mujoco is imported)


def _set_name(args) -> str:
    """The object set a command names: ``--set``, with ``--count N`` for procedural sets."""
    if getattr(args, "count", None) is None:
        return args.set
    if not args.set.startswith("procedural"):
        raise ValueError("--count applies to the procedural set only (--set procedural)")
    return f"procedural:{args.count}" + (":all" if args.set.endswith(":all") else "")


def _add_set(p) -> None:
    """The --set and --count options."""
    p.add_argument("--set", default="default",
                   help="'default', 'procedural[:N][:all]' or 'folder:PATH'")
    p.add_argument("--count", type=int, default=None,
                   help="number of procedural train objects (with --set procedural)")


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=2))


def _table(rows: list[list], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def cmd_hand(args) -> int:
    from darkdrawer.hand import hand_facts

    facts = hand_facts()
    if args.json:
        _print_json(facts)
        return 0
    print(f"MPL-like hand ({facts['version']}): {len(facts['joints'])} hinge joints, "
          f"{len(facts['actuators'])} actuators, {len(facts['touch_sensors'])} touch sensors")
    print(_table([[j["name"], f"{j['range'][0]:+.3f} .. {j['range'][1]:+.3f}"]
                  for j in facts["joints"]], ["joint", "range (rad)"]))
    print()
    print(_table([[a["name"], f"{a['ctrlrange'][0]:+.3f} .. {a['ctrlrange'][1]:+.3f}"]
                  for a in facts["actuators"]], ["actuator", "ctrlrange (rad | m)"]))
    print()
    print(_table([[c["meaning"]] for c in facts["couplings"]], ["coupling"]))
    print()
    print("touch sensors:", ", ".join(facts["touch_sensors"]))
    return 0


def cmd_objects(args) -> int:
    from darkdrawer.objects import load_object_set

    objects = load_object_set(_set_name(args), on_error=args.on_error)
    rows = objects.describe()
    if args.json:
        _print_json({"set": objects.name, "content_hash": objects.content_hash(),
                     "objects": rows})
        return 0
    print(f"object set {objects.name!r}: {len(rows)} objects, hash {objects.content_hash()}")
    print(_table([[r["name"], r["split"], f"{100 * r['size_m']:.1f}", r["parts"]] for r in rows],
                 ["name", "split", "size (cm)", "parts"]))
    return 0


def cmd_show(args) -> int:
    from darkdrawer.objects import load_object_set
    from darkdrawer.show import show

    obj = load_object_set(_set_name(args))[args.object]
    paths = show(obj, Path(args.out), pose_deg=args.pose, steps=args.steps)
    for kind, path in paths.items():
        print(f"{kind:10s} {path}")
    return 0


def cmd_probe(args) -> int:
    from darkdrawer.objects import load_object_set
    from darkdrawer.probe import probe

    objects = load_object_set(_set_name(args))
    result = probe(objects, episodes=args.episodes, seed=args.seed, steps=args.steps,
                   rotation=args.rotation, nthread=args.workers, progress=not args.json)
    if args.json:
        _print_json(result)
        return 0
    rows = [[name, f"{acc:.2f}", result["touched_sensors"][name]]
            for name, acc in result["per_object"].items()]
    print(_table(rows, ["object", "accuracy", "sensors touched"]))
    print(f"\naccuracy on held-out poses: {result['accuracy']:.3f} "
          f"({len(rows)} objects x {args.episodes} episodes, {result['steps']} steps, "
          f"MLP 250-250 on averaged touch, {5}-fold CV; chance {result['chance']:.3f})")
    return 0


def cmd_generate(args) -> int:
    from darkdrawer.dataset import GenerateConfig, generate

    cfg = GenerateConfig(object_set=_set_name(args), episodes_per_object=args.episodes_per_object,
                         steps=args.steps, seed=args.seed, rotation=args.rotation,
                         unit_size=args.unit_size)
    out = generate(cfg, Path(args.out), workers=args.workers, overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


def cmd_inspect(args) -> int:
    from darkdrawer.validate import image_grid, inspect_store

    report = inspect_store(Path(args.store))
    if report["ok"] and args.grid:
        report["image_grid"] = str(image_grid(Path(args.store), Path(args.grid)))
    if args.json:
        _print_json(report)
    else:
        print(f"{report['path']}: {'OK' if report['ok'] else 'PROBLEMS FOUND'}")
        for key in ("complete", "episodes", "objects", "resimulated_episodes", "image_grid"):
            if key in report:
                print(f"  {key}: {report[key]}")
        for name, profile in report.get("mean_touch_profile", {}).items():
            print(f"  {name:16s} " + " ".join(f"{v:5.2f}" for v in profile))
        for problem in report["problems"]:
            print(f"  problem: {problem}")
    return 0 if report["ok"] else 1


def cmd_bench(args) -> int:
    from darkdrawer.bench import bench

    result = bench(_set_name(args), episodes=args.episodes, steps=args.steps, workers=args.workers)
    if args.json:
        _print_json(result)
    else:
        for key, value in result.items():
            print(f"{key:26s} {value}")
    return 0


def cmd_reproduce(args) -> int:
    from darkdrawer.report import format_tables
    from darkdrawer.reproduce import reproduce

    results = reproduce(Path(args.out), object_set=_set_name(args), quick=args.quick,
                        method=args.method, data_path=args.data, workers=args.workers,
                        seed=args.seed, novel_set=args.novel_set, novel_data=args.novel_data,
                        threads=args.threads)
    print(format_tables(results))
    print(f"\nreport: {Path(args.out) / 'report.md'}")
    return 0


def cmd_train(args) -> int:
    from darkdrawer.reproduce import train

    path = train(Path(args.data), Path(args.out), quick=args.quick, seed=args.seed,
                 method=args.method, threads=args.threads)
    print(f"checkpoint: {path}")
    return 0


def cmd_evaluate(args) -> int:
    from darkdrawer.models import dumps_json
    from darkdrawer.reproduce import evaluate

    results = evaluate(Path(args.data), Path(args.checkpoint), quick=args.quick, seed=args.seed,
                       method=args.method, novel_set=args.novel_set, novel_data=args.novel_data)
    text = dumps_json(results)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)
    return 0


def _novel_arguments(p: argparse.ArgumentParser) -> None:
    """--novel-set / --novel-data: Table 3's novel pool from another object set or store."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--novel-set", default=None,
                       help="novel pool from an object set, e.g. folder:PATH (its store is "
                            "generated when missing, every object novel)")
    group.add_argument("--novel-data", default=None,
                       help="novel pool from a dataset store, e.g. data/default.zarr")


def cmd_retrieve(args) -> int:
    from darkdrawer.drawer import CheckpointIdentifier, retrieve
    from darkdrawer.objects import load_object_set

    objects = load_object_set(_set_name(args))
    identifier = CheckpointIdentifier(args.checkpoint, objects) if args.checkpoint else None
    query = None
    if args.query:
        from PIL import Image

        query = np.asarray(Image.open(args.query).convert("L"))
    result = retrieve(objects, identifier, p=args.p, split=args.split, target=args.target,
                      query=query, trials=args.trials, seed=args.seed, video=args.video,
                      progress=not args.json)
    if args.json:
        _print_json(result)
        return 0
    rows = [[k, " ".join(d["objects"]), d["target"] or "?", d["chosen"], d["identified"],
             d["grasped"]] for k, d in enumerate(result["decisions"][:args.show])]
    print(_table(rows, ["trial", "drawer", "target", "chosen", "identified", "grasped"]))
    who = f"checkpoint {args.checkpoint}" if args.checkpoint else "oracle identifier"
    print(f"\n{args.trials} trials, p={args.p}, {args.split} objects of {objects.name!r} "
          f"({who}; chance {1 / args.p:.3f}):")
    for key, label in (("identification_accuracy", "identification accuracy"),
                       ("grasp_success_given_identified",
                        "grasp success given correct identification"),
                       ("overall_success", "overall success")):
        value = result[key]
        print(f"  {label:44s} {'n/a' if value is None else f'{value:.3f}'}")
    print(f"  {result['seconds_per_trial']:.2f} s per trial")
    if result["video"]:
        print(f"video: {result['video']}")
    return 0


def _threads_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads for training (default 2; 1 is faster on a busy machine; "
                        "weights are deterministic for a given seed and thread count)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = argparse.ArgumentParser(prog="darkdrawer", description=darkdrawer.__doc__)
    parser.add_argument("--version", action="version", version=darkdrawer.__version__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("hand", help="the hand's joints, actuators, couplings and sensors")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_hand)

    p = sub.add_parser("objects", help="list an object set")
    _add_set(p)
    p.add_argument("--on-error", choices=("raise", "skip"), default="raise",
                   help="a bad mesh in a folder: fail, or report and skip it")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_objects)

    p = sub.add_parser("show", help="pictures and a video of one exploration episode")
    p.add_argument("--object", required=True)
    _add_set(p)
    p.add_argument("--pose", type=float, default=30.0, help="z-rotation of the object (deg)")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("probe", help="how informative is touch: classify from averaged touch")
    _add_set(p)
    p.add_argument("--episodes", type=int, default=50, help="episodes per object")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--rotation", choices=("z", "full"), default="z")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="physics threads (all cores)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_probe)

    p = sub.add_parser("generate", help="generate an episode dataset into a Zarr store")
    _add_set(p)
    p.add_argument("--episodes-per-object", type=int, default=500)
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rotation", choices=("z", "full"), default="z")
    p.add_argument("--out", required=True, help="the store, e.g. data/default.zarr")
    p.add_argument("--workers", type=int, default=None, help="physics threads (all cores)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing store")
    p.add_argument("--unit-size", type=int, default=50,
                   help="episodes per chunk and per unit of resumable work")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("inspect", help="validate and summarise a dataset store")
    p.add_argument("store")
    p.add_argument("--grid", default=None, help="write a PNG grid of example images here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("bench", help="generation speed against mujoco.rollout, in one run")
    _add_set(p)
    p.add_argument("--episodes", type=int, default=20, help="episodes per object")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("reproduce", help="the paper's three experiments, end to end")
    p.add_argument("--out", required=True)
    _add_set(p)
    p.add_argument("--quick", action="store_true", help="small profile of a few minutes")
    p.add_argument("--method", default="paper",
                   help="paper, joint, contrastive, joint-sequence, contrastive-sequence; "
                        "a comma-separated list or 'all' compares them (one folder each)")
    p.add_argument("--data", default=None, help="dataset store (default data/<set>.zarr)")
    _novel_arguments(p)
    _threads_argument(p)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("train", help="train f1 and f2 on a dataset store")
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True, help="checkpoint directory")
    p.add_argument("--method", default="paper", help="the method to train (see reproduce)")
    _threads_argument(p)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="Tables 1 and 3 of a checkpoint on a dataset store")
    p.add_argument("--data", required=True)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--out", default=None, help="write the results JSON here")
    p.add_argument("--method", default=None, help="refuse a checkpoint of another method")
    _novel_arguments(p)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("retrieve", help="retrieve an object from the dark drawer by touch")
    p.add_argument("--checkpoint", default=None,
                   help="trained models (default: the oracle identifier, an upper bound)")
    _add_set(p)
    p.add_argument("--split", choices=("train", "novel", "all"), default="novel")
    p.add_argument("--p", type=int, default=3, help="objects in the drawer (2 to 6)")
    p.add_argument("--target", default=None, help="the wanted object in every trial")
    p.add_argument("--query", default=None, help="a 64x64 grayscale query image file")
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--video", default=None, help="MP4 of the first trial")
    p.add_argument("--show", type=int, default=10, help="trials listed in the table")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_retrieve)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``darkdrawer`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into e.g. `head`
        return 0
    except (ValueError, KeyError, FileNotFoundError, RuntimeError) as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"darkdrawer {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
