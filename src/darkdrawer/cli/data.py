"""The data commands: ``hand``, ``objects``, ``show``, ``probe``, ``generate``, ``inspect``."""

from __future__ import annotations

import argparse
from pathlib import Path

from darkdrawer import artefacts
from darkdrawer.cli.common import (
    Command,
    _add_set,
    _backend_arguments,
    _executor_arguments,
    _json_argument,
    _overwrite_argument,
    _print_json,
    _run_options,
    _seed_argument,
    _set_name,
    _steps_argument,
    _table,
    _verify_argument,
    _workers_argument,
    at_least,
)


def cmd_hand(args) -> int:
    """`darkdrawer hand`: the hand's joints, actuators, couplings and sensors; exit status."""
    from darkdrawer.sim.hand import hand_facts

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


def _hand_arguments(p: argparse.ArgumentParser) -> None:
    _json_argument(p)


def cmd_objects(args) -> int:
    """`darkdrawer objects`: list an object set; exit status."""
    from darkdrawer.objects import load_object_set

    objects = load_object_set(_set_name(args), on_error=args.on_error,
                              decompose=args.decompose)
    rows = objects.describe()
    if args.out:
        from darkdrawer.sim.show import draw_parts

        out = artefacts.claim(args.out, artefacts.FIGURES)
        out.mkdir(parents=True, exist_ok=True)
        for obj, row in zip(objects.objects, rows, strict=True):
            row["parts_png"] = str(draw_parts(obj, out / f"{obj.name}_parts.png"))
    if args.json:
        _print_json({"set": objects.name, "content_hash": objects.content_hash(),
                     "objects": rows})
        return 0
    print(f"object set {objects.name!r}: {len(rows)} objects, hash {objects.content_hash()}")
    print(_table([[r["name"], r["split"], f"{100 * r['size_m']:.1f}", r["parts"]] for r in rows],
                 ["name", "split", "size (cm)", "parts"]))
    return 0


def _objects_arguments(p: argparse.ArgumentParser) -> None:
    _add_set(p)
    p.add_argument("--on-error", choices=("raise", "skip"), default="raise",
                   help="a bad mesh in a folder: fail, or report and skip it")
    p.add_argument("--out", default=None,
                   help="draw each object's convex collision parts into DIR/<name>_parts.png")
    _json_argument(p)


def cmd_show(args) -> int:
    """`darkdrawer show`: pictures and a video of one episode; exit status."""
    from darkdrawer.objects import load_object_set
    from darkdrawer.sim.show import show

    out = artefacts.claim(args.out, artefacts.FIGURES)
    obj = load_object_set(_set_name(args), decompose=args.decompose)[args.object]
    paths = show(obj, out, pose_deg=args.pose, steps=args.steps)
    for kind, path in paths.items():
        print(f"{kind:10s} {path}")
    return 0


def _show_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--object", required=True, help="the object's name (see `objects`)")
    _add_set(p)
    p.add_argument("--pose", type=float, default=30.0, help="z-rotation of the object (deg)")
    _steps_argument(p)
    p.add_argument("--out", required=True, help="folder for the pictures and the video")


def cmd_probe(args) -> int:
    """`darkdrawer probe`: accuracy of an MLP on averaged touch; exit status."""
    from darkdrawer.objects import load_object_set
    from darkdrawer.sim.probe import probe

    objects = load_object_set(_set_name(args), decompose=args.decompose)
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


def _probe_arguments(p: argparse.ArgumentParser) -> None:
    from darkdrawer.dataset.config import GenerateConfig

    _add_set(p)
    p.add_argument("--episodes", type=at_least(2), default=50, help="episodes per object")
    _steps_argument(p)
    p.add_argument("--rotation", choices=("z", "full"), default=GenerateConfig.rotation,
                   help="random z-rotations as the paper, or full 3-D rotations")
    _seed_argument(p, "the poses")
    _workers_argument(p)
    _json_argument(p)


def cmd_generate(args) -> int:
    """`darkdrawer generate`: generate (or resume) a dataset store; exit status."""
    from darkdrawer.dataset.config import GenerateConfig
    from darkdrawer.dataset.generation import generate

    cfg = GenerateConfig(object_set=_set_name(args), episodes_per_object=args.episodes_per_object,
                         steps=args.steps, seed=args.seed, rotation=args.rotation,
                         unit_size=args.unit_size, decompose=args.decompose, scene=args.scene,
                         backend=args.backend, routine=args.routine, aim=args.aim)
    out = generate(cfg, args.out, _run_options(args), overwrite=args.overwrite,
                   repair=args.repair)
    print(f"wrote {out}")
    return 0


def _generate_arguments(p: argparse.ArgumentParser) -> None:
    from darkdrawer.dataset.config import GenerateConfig
    from darkdrawer.dataset.generation import SCENES
    from darkdrawer.sim import routine

    _add_set(p)
    p.add_argument("--episodes-per-object", type=at_least(1),
                   default=GenerateConfig.episodes_per_object,
                   help=f"episodes per object (default {GenerateConfig.episodes_per_object})")
    _steps_argument(p)
    _seed_argument(p, "the poses")
    p.add_argument("--rotation", choices=("z", "full"), default=GenerateConfig.rotation,
                   help="random z-rotations as the paper, or full 3-D rotations")
    p.add_argument("--scene", choices=SCENES, default=GenerateConfig.scene,
                   help="fixed: the paper's (the object on a ball joint, the hand at home); "
                        "drawer-free: the free drawer's (the object resting free in a "
                        "compartment, found and explored as in `retrieve --mode free`)")
    p.add_argument("--routine", choices=routine.ROUTINES, default=GenerateConfig.routine,
                   help="the exploration routine: the paper's (the default), or "
                        "palpate-grasp-turns (six grasp rotations for its three; a model trained "
                        "on it explores the drawer with it; the fixed scene only)")
    p.add_argument("--aim", default=GenerateConfig.aim,
                   help="the drawer-free scene: run the routine about the compartment's centre "
                        "(centre, the default) or about the object as the claw felt it (felt), "
                        "or the routine in hand once it is grasped there (hand); a model "
                        "trained on the store explores the drawer so")
    p.add_argument("--out", required=True,
                   help="the store: a folder (data/default.zarr) or a URL (s3://bucket/x.zarr, "
                        "gs://..., file://...)")
    _workers_argument(p)
    _overwrite_argument(p, "a store")
    p.add_argument("--repair", action="store_true",
                   help="regenerate the units of a complete store whose chunks fail their "
                        "checksums (see `inspect`)")
    _executor_arguments(p)
    _backend_arguments(p)
    p.add_argument("--unit-size", type=at_least(1), default=GenerateConfig.unit_size,
                   help="episodes per chunk and per unit of resumable work "
                        f"(default {GenerateConfig.unit_size})")


def cmd_inspect(args) -> int:
    """`darkdrawer inspect`: validate a store; exit status 1 when it has problems."""
    from darkdrawer.dataset.validate import image_grid, inspect_store

    report = inspect_store(args.store)
    if report["ok"] and args.grid:
        report["image_grid"] = str(image_grid(args.store, Path(args.grid)))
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


def _inspect_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", help="the store, e.g. data/default.zarr or s3://bucket/x.zarr")
    p.add_argument("--grid", default=None, help="write a PNG grid of example images here")
    _json_argument(p)


def cmd_export(args) -> int:
    """`darkdrawer export`: a store's episodes in another format; exit status."""
    from darkdrawer.dataset.export import export_store

    out = export_store(args.store, args.out, overwrite=args.overwrite,
                       verify=not args.skip_verify, progress=not args.json)
    if args.json:
        _print_json({"store": args.store, "format": args.format, "out": str(out)})
    else:
        print(f"{args.store} as a LeRobot dataset (v3.0): {out}")
    return 0


def _export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", help="the store, e.g. data/default.zarr")
    p.add_argument("--format", choices=("lerobot",), default="lerobot",
                   help="lerobot: a LeRobotDataset v3.0 folder, one episode per stored episode")
    p.add_argument("--out", required=True, help="the new dataset folder")
    _overwrite_argument(p, "a LeRobot dataset")
    _verify_argument(p)
    _json_argument(p)


COMMANDS = (
    Command("hand", "the hand's joints, actuators, couplings and sensors", _hand_arguments,
            cmd_hand),
    Command("objects", "list an object set", _objects_arguments, cmd_objects, ("out",)),
    Command("show", "pictures and a video of one exploration episode", _show_arguments,
            cmd_show, ("out",)),
    Command("probe", "how informative is touch: classify from averaged touch", _probe_arguments,
            cmd_probe),
    Command("generate", "generate an episode dataset into a Zarr store", _generate_arguments,
            cmd_generate, ("out",)),
    Command("inspect", "validate and summarise a dataset store", _inspect_arguments,
            cmd_inspect, ("grid",)),
    Command("export", "a dataset store as a LeRobot dataset", _export_arguments, cmd_export,
            ("out",)),
)
