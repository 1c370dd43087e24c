"""The ``darkdrawer`` command line: each command parses its arguments and calls the library."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

import darkdrawer  # noqa: F401  (chooses the GL backend before mujoco is imported)
from darkdrawer.cluster import EXECUTORS
from darkdrawer.dataset.generation import SCENES, GenerateConfig
from darkdrawer.devices import DEVICES
from darkdrawer.drawer.mode import MODES
from darkdrawer.jsonio import dumps_json
from darkdrawer.methods.protocol import RunSettings
from darkdrawer.sim import routine
from darkdrawer.sim.simulate import default_threads
from darkdrawer.sim.warp_backend import BACKENDS


def _set_name(args) -> str:
    """The object set a command names: ``--set``, with ``--count N`` for procedural sets."""
    if getattr(args, "count", None) is None:
        return args.set
    if not (args.set or "").startswith("procedural"):
        raise ValueError("--count applies to the procedural set only (--set procedural)")
    return f"procedural:{args.count}" + (":all" if args.set.endswith(":all") else "")


def _add_set(p, default: str | None = "default") -> None:
    """The --set and --count options."""
    p.add_argument("--set", default=default,
                   help="'default', 'default:same-size', 'procedural[:N][:all]' or 'folder:PATH'"
                        + (" (default: default)" if default is None else ""))
    p.add_argument("--count", type=int, default=None,
                   help="number of procedural train objects (with --set procedural)")
    p.add_argument("--decompose", choices=("auto", "coacd", "none"), default="auto",
                   help="a folder set's meshes into convex parts: coacd where concave (auto, "
                        "the default), always, or never (convex hulls)")


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=2))


def _table(rows: list[list], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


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


def cmd_objects(args) -> int:
    """`darkdrawer objects`: list an object set; exit status."""
    from darkdrawer.objects import load_object_set

    objects = load_object_set(_set_name(args), on_error=args.on_error,
                              decompose=args.decompose)
    rows = objects.describe()
    if args.out:
        from darkdrawer.sim.show import draw_parts

        out = Path(args.out)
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


def cmd_show(args) -> int:
    """`darkdrawer show`: pictures and a video of one episode; exit status."""
    from darkdrawer.objects import load_object_set
    from darkdrawer.sim.show import show

    obj = load_object_set(_set_name(args), decompose=args.decompose)[args.object]
    paths = show(obj, Path(args.out), pose_deg=args.pose, steps=args.steps)
    for kind, path in paths.items():
        print(f"{kind:10s} {path}")
    return 0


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


def cmd_generate(args) -> int:
    """`darkdrawer generate`: generate (or resume) a dataset store; exit status."""
    from darkdrawer.dataset.generation import generate

    cfg = GenerateConfig(object_set=_set_name(args), episodes_per_object=args.episodes_per_object,
                         steps=args.steps, seed=args.seed, rotation=args.rotation,
                         unit_size=args.unit_size, decompose=args.decompose, scene=args.scene,
                         backend=args.backend)
    out = generate(cfg, args.out, workers=args.workers, overwrite=args.overwrite,
                   executor=args.executor, address=args.address, repair=args.repair,
                   device=args.device)
    print(f"wrote {out}")
    return 0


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
        for key in ("complete", "episodes", "objects", "resimulated_episodes", "image_grid",
                    "checksum_note"):
            if key in report:
                print(f"  {key}: {report[key]}")
        for name, profile in report.get("mean_touch_profile", {}).items():
            print(f"  {name:16s} " + " ".join(f"{v:5.2f}" for v in profile))
        for problem in report["problems"]:
            print(f"  problem: {problem}")
    return 0 if report["ok"] else 1


def cmd_bench(args) -> int:
    """`darkdrawer bench`: generation and env speed against MuJoCo's limits; exit status."""
    from darkdrawer.bench import bench

    result = bench(_set_name(args), episodes=args.episodes, steps=args.steps, workers=args.workers,
                   decompose=args.decompose, env_steps=args.env_steps, executor=args.executor,
                   address=args.address, backend=args.backend, device=args.device,
                   rounds=args.rounds)
    if args.json:
        _print_json(result)
    else:
        for key, value in result.items():
            print(f"{key:26s} {value}")
    return 0


def _settings(args) -> RunSettings:
    return RunSettings(seed=args.seed, threads=args.threads, quick=args.quick,
                       device=args.device)


def cmd_methods(args) -> int:
    """`darkdrawer methods`: the registered methods; exit status."""
    from darkdrawer.methods.registry import DEFAULT_METHOD, METHODS

    rows = [{"name": name, "default": name == DEFAULT_METHOD, "kind": m.description.kind,
             "label_free": m.description.label_free, "summary": m.description.summary}
            for name, m in METHODS.items()]
    if args.json:
        _print_json(rows)
        return 0
    print(_table([[r["name"] + (" (default)" if r["default"] else ""), r["kind"],
                   "yes" if r["label_free"] else "no", r["summary"]] for r in rows],
                 ["method", "kind", "label-free", "summary"]))
    return 0


def cmd_reproduce(args) -> int:
    """`darkdrawer reproduce`: dataset, training, tables and report; exit status."""
    from darkdrawer.evaluation.report import format_tables
    from darkdrawer.methods.registry import DEFAULT_METHOD
    from darkdrawer.pipeline import reproduce

    results = reproduce(Path(args.out), object_set=_set_name(args), settings=_settings(args),
                        method=args.method or DEFAULT_METHOD, data_path=args.data,
                        workers=args.workers, novel_set=args.novel_set,
                        novel_data=args.novel_data, select_on=args.select_on,
                        decompose=args.decompose, verify=not args.skip_verify,
                        executor=args.executor, address=args.address, grid=args.grid)
    print(format_tables(results))
    print(f"\nreport: {Path(args.out) / 'report.md'}")
    return 0


def cmd_train(args) -> int:
    """`darkdrawer train`: train a method and save its checkpoint; exit status."""
    from darkdrawer.methods.registry import DEFAULT_METHOD
    from darkdrawer.pipeline import train

    path = train(args.data, Path(args.out), method=args.method or DEFAULT_METHOD,
                 settings=_settings(args), verify=not args.skip_verify)
    print(f"checkpoint: {path}")
    return 0


def cmd_evaluate(args) -> int:
    """`darkdrawer evaluate`: Tables 1 and 3 of a checkpoint; exit status."""
    from darkdrawer.pipeline import evaluate

    results = evaluate(args.data, Path(args.checkpoint), quick=args.quick,
                       method=args.method, novel_set=args.novel_set, novel_data=args.novel_data,
                       seed=args.seed, threads=args.threads, verify=not args.skip_verify,
                       device=args.device)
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
    """`darkdrawer retrieve`: drawer trials with the oracle or a checkpoint; exit status."""
    from darkdrawer.drawer import DrawerConfig, load_grasp, retrieve
    from darkdrawer.methods.protocol import check_drawer_objects
    from darkdrawer.methods.registry import load_model
    from darkdrawer.objects import load_object_set

    objects = load_object_set(_set_name(args), decompose=args.decompose)
    identifier = load_model(args.checkpoint) if args.checkpoint else None
    if identifier is not None:
        check_drawer_objects(identifier.checkpoint, objects, args.split)
    grasps = dict(load_grasp(path) for path in args.grasp or ())
    cfg = DrawerConfig(mode=args.mode)
    mismatch = cfg.mode.mismatch(identifier.checkpoint) if identifier else None
    if mismatch:
        print(f"darkdrawer retrieve: warning: {mismatch}", file=sys.stderr)
    query = None
    if args.query:
        from PIL import Image

        query = np.asarray(Image.open(args.query).convert("L"))
    result = retrieve(objects, identifier, p=args.p, split=args.split, target=args.target,
                      query=query, trials=args.trials, seed=args.seed, video=args.video,
                      progress=not args.json, cfg=cfg,
                      workers=_pool_workers(args), grasps=grasps, executor=args.executor,
                      address=args.address, device=args.device)
    if args.json:
        _print_json(result)
        return 0
    rows = [[k, " ".join(d["objects"]), d["target"] or "?", d["chosen"], d["identified"],
             d["grasped"]] for k, d in enumerate(result["decisions"][:args.show])]
    print(_table(rows, ["trial", "drawer", "target", "chosen", "identified", "grasped"]))
    who = (f"method {identifier.method.name}, checkpoint {identifier.checkpoint['directory']}"
           if identifier else "oracle identifier")
    print(f"\n{args.trials} trials, p={args.p}, {args.mode} mode, {args.split} objects of "
          f"{objects.name!r} ({who}; chance {1 / args.p:.3f}):")
    for key, label in (("identification_accuracy", "identification accuracy"),
                       ("grasp_success_given_identified",
                        "grasp success given correct identification"),
                       ("overall_success", "overall success"),
                       ("empty_recognised", "empty compartments recognised (all, per trial)")):
        value = result[key]
        print(f"  {label:44s} {'n/a' if value is None else f'{value:.3f}'}")
    print(f"  {result['seconds_per_trial']:.2f} s per trial")
    if result["video"]:
        print(f"video: {result['video']}")
    return 0


def cmd_tune_grasp(args) -> int:
    """`darkdrawer tune-grasp`: choose a grasp on training objects; exit status."""
    from darkdrawer.drawer.tune import tune_grasp
    from darkdrawer.objects import load_object_set

    objects = load_object_set(_set_name(args), decompose=args.decompose)
    result = tune_grasp(objects, args.mode, args.candidates, args.trials, args.confirm,
                        args.seed, _pool_workers(args), args.rounds, progress=not args.json,
                        executor=args.executor, address=args.address)
    if args.out:
        Path(args.out).write_text(dumps_json(result))
    if args.json:
        _print_json(result)
        return 0
    ranked = sorted(result["candidates"], key=lambda c: -c["success"])[:args.show]
    rows = [[f"{c['success']:.3f}", "-" if c["confirm_success"] is None
             else f"{c['confirm_success']:.3f}", " ".join(f"{v:g}" for v in c["grasp"].values())]
            for c in ranked]
    print(_table(rows, ["search", "confirm", " ".join(result["grasp"])]))
    print(f"\nchosen as the {args.mode} grasp on {len(result['objects'])} training objects of "
          f"{objects.name!r}: success {result['confirm_success']:.3f} over {args.confirm} fresh "
          f"placements\n{json.dumps(result['grasp'])}" + (f"\nwrote {args.out}" if args.out
                                                           else ""))
    return 0


def cmd_grasp_score(args) -> int:
    """`darkdrawer grasp-score`: a grasp's success on drawers of a set's objects; exit status."""
    from darkdrawer.drawer.mode import get_mode, load_grasp
    from darkdrawer.drawer.tune import score_grasp
    from darkdrawer.objects import load_object_set

    mode = get_mode(args.mode)
    mode, grasp = load_grasp(args.grasp) if args.grasp else (mode, mode.grasp)
    objects = load_object_set(_set_name(args), decompose=args.decompose)
    result = score_grasp(objects, grasp, mode, args.trials, args.seed, _pool_workers(args),
                         progress=not args.json, executor=args.executor, address=args.address,
                         attempts=args.attempts)
    if args.json:
        _print_json(result)
        return 0
    print(f"the {mode} grasp{' of ' + args.grasp if args.grasp else ''} on {args.trials} drawers "
          f"of {len(result['objects'])} objects of {objects.name!r}: success "
          f"{result['success_first_attempt']:.3f} at the first attempt, "
          f"{result['success_within_attempts']:.3f} within {result['attempts']}")
    return 0


def _threads_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threads", type=int, default=RunSettings.threads,
                   help=f"torch threads (default {RunSettings.threads}; 1 is faster on a busy "
                        "machine; weights are deterministic for a given seed and thread count)")


def _json_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def _steps_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=int, default=routine.DEFAULT_STEPS,
                   help=f"control steps per episode (default {routine.DEFAULT_STEPS})")


def _seed_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--seed", type=int, default=0, help=f"seed of {what} (default 0)")


def _workers_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="parallel workers: physics threads or processes (default: all cores)")


def _executor_arguments(p: argparse.ArgumentParser) -> None:
    """--executor and --address: this machine, or a Ray cluster."""
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local: this machine's cores (default); ray: tasks on a Ray cluster "
                        '(pip install "darkdrawer[ray]")')
    p.add_argument("--address", default=None,
                   help="the Ray cluster (e.g. auto or HOST:6379; default: start a local Ray)")


def _backend_arguments(p: argparse.ArgumentParser) -> None:
    """--backend and --device: the physics engine of generation."""
    p.add_argument("--backend", choices=BACKENDS, default="c",
                   help="c: MuJoCo's C engine through mujoco.rollout (default); warp: MuJoCo "
                        'Warp, one world per episode (pip install "darkdrawer[gpu]")')
    _device_argument(p, "where the warp backend runs")


def _device_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--device", choices=DEVICES, default="auto",
                   help=f"{what}: auto (CUDA when there is one, the default), cpu or cuda")


def _pool_workers(args) -> int | None:
    """--workers, defaulting to all cores here (all the cluster's CPUs with Ray)."""
    return args.workers or (None if args.executor == "ray" else default_threads())


def _verify_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--skip-verify", action="store_true",
                   help="do not check the stores' chunk checksums before reading (a warning "
                        "says so)")


def _quick_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true",
                   help="the small profile (a few epochs, fewer Table 3 trials): minutes")


METHOD_HELP = "a registered method (`darkdrawer methods` lists them; default: the paper's)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = argparse.ArgumentParser(prog="darkdrawer", description=darkdrawer.__doc__)
    parser.add_argument("--version", action="version", version=darkdrawer.__version__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("hand", help="the hand's joints, actuators, couplings and sensors")
    _json_argument(p)
    p.set_defaults(func=cmd_hand)

    p = sub.add_parser("objects", help="list an object set")
    _add_set(p)
    p.add_argument("--on-error", choices=("raise", "skip"), default="raise",
                   help="a bad mesh in a folder: fail, or report and skip it")
    p.add_argument("--out", default=None,
                   help="draw each object's convex collision parts into DIR/<name>_parts.png")
    _json_argument(p)
    p.set_defaults(func=cmd_objects)

    p = sub.add_parser("show", help="pictures and a video of one exploration episode")
    p.add_argument("--object", required=True, help="the object's name (see `objects`)")
    _add_set(p)
    p.add_argument("--pose", type=float, default=30.0, help="z-rotation of the object (deg)")
    _steps_argument(p)
    p.add_argument("--out", required=True, help="folder for the pictures and the video")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("probe", help="how informative is touch: classify from averaged touch")
    _add_set(p)
    p.add_argument("--episodes", type=int, default=50, help="episodes per object")
    _steps_argument(p)
    p.add_argument("--rotation", choices=("z", "full"), default=GenerateConfig.rotation,
                   help="random z-rotations as the paper, or full 3-D rotations")
    _seed_argument(p, "the poses")
    _workers_argument(p)
    _json_argument(p)
    p.set_defaults(func=cmd_probe)

    p = sub.add_parser("generate", help="generate an episode dataset into a Zarr store")
    _add_set(p)
    p.add_argument("--episodes-per-object", type=int, default=GenerateConfig.episodes_per_object,
                   help=f"episodes per object (default {GenerateConfig.episodes_per_object})")
    _steps_argument(p)
    _seed_argument(p, "the poses")
    p.add_argument("--rotation", choices=("z", "full"), default=GenerateConfig.rotation,
                   help="random z-rotations as the paper, or full 3-D rotations")
    p.add_argument("--scene", choices=SCENES, default=GenerateConfig.scene,
                   help="fixed: the paper's (the object on a ball joint, the hand at home); "
                        "drawer-free: the free drawer's (the object resting free in a "
                        "compartment, found and explored as in `retrieve --mode free`)")
    p.add_argument("--out", required=True,
                   help="the store: a folder (data/default.zarr) or a URL (s3://bucket/x.zarr, "
                        "gs://..., file://...)")
    _workers_argument(p)
    p.add_argument("--overwrite", action="store_true", help="replace an existing store")
    p.add_argument("--repair", action="store_true",
                   help="regenerate the units of a complete store whose chunks fail their "
                        "checksums (see `inspect`)")
    _executor_arguments(p)
    _backend_arguments(p)
    p.add_argument("--unit-size", type=int, default=GenerateConfig.unit_size,
                   help="episodes per chunk and per unit of resumable work "
                        f"(default {GenerateConfig.unit_size})")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("inspect", help="validate and summarise a dataset store")
    p.add_argument("store", help="the store, e.g. data/default.zarr or s3://bucket/x.zarr")
    p.add_argument("--grid", default=None, help="write a PNG grid of example images here")
    _json_argument(p)
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("bench", help="generation and env speed against MuJoCo's own limits, "
                                     "in one run")
    _add_set(p)
    p.add_argument("--episodes", type=int, default=20, help="episodes per object")
    p.add_argument("--env-steps", type=int, default=5000,
                   help="random-action steps per Gymnasium env (0: skip the envs; default 5000)")
    p.add_argument("--rounds", type=int, default=3,
                   help="rounds in which the compared runs take turns (default 3)")
    _steps_argument(p)
    _workers_argument(p)
    _executor_arguments(p)
    _backend_arguments(p)
    _json_argument(p)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("methods", help="the registered methods")
    _json_argument(p)
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("reproduce", help="the paper's three experiments, end to end")
    p.add_argument("--out", required=True, help="run folder: checkpoint, results.json, report")
    _add_set(p, default=None)
    _quick_argument(p)
    p.add_argument("--method", default=None,
                   help=f"{METHOD_HELP}; a comma-separated list or 'all' compares them (one "
                        "folder each)")
    p.add_argument("--data", default=None,
                   help="dataset store (default data/<set>.zarr); generated when missing only "
                        "if --set says what to generate")
    p.add_argument("--select-on", default=None,
                   help="a store of validation objects (e.g. generated from procedural-val): "
                        "each method's declared settings are chosen there first, never on "
                        "the test objects")
    p.add_argument("--grid", action="append", default=None, metavar="NAME=V1,V2",
                   help="with --select-on: search these values of a setting (e.g. "
                        "steps=420,840) instead of the method's declared ones (repeatable)")
    _novel_arguments(p)
    _threads_argument(p)
    _workers_argument(p)
    _executor_arguments(p)
    _verify_argument(p)
    _device_argument(p, "where the networks train")
    _seed_argument(p, "the dataset, the splits and the training")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("train", help="train a method's networks on a dataset store")
    p.add_argument("--data", required=True, help="the store, e.g. data/default.zarr")
    p.add_argument("--out", required=True, help="checkpoint directory")
    p.add_argument("--method", default=None, help=METHOD_HELP)
    _threads_argument(p)
    _quick_argument(p)
    _verify_argument(p)
    _device_argument(p, "where the networks train")
    _seed_argument(p, "the splits and the training")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="Tables 1 and 3 of a checkpoint on a dataset store")
    p.add_argument("--data", required=True,
                   help="the store the checkpoint was trained on (its test poses: Table 1)")
    p.add_argument("--checkpoint", required=True,
                   help="a checkpoint directory or the run folder holding one")
    p.add_argument("--out", default=None, help="write the results JSON here")
    p.add_argument("--method", default=None, help="refuse a checkpoint of another method")
    _novel_arguments(p)
    p.add_argument("--quick", action="store_true", help="fewer Table 3 trials and queries")
    _seed_argument(p, "a --novel-set store generated when missing; the splits are the "
                      "checkpoint's own")
    _threads_argument(p)
    _verify_argument(p)
    _device_argument(p, "where the networks run")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("retrieve", help="retrieve an object from the dark drawer by touch")
    p.add_argument("--checkpoint", default=None,
                   help="a checkpoint directory or the run folder holding one, of any method "
                        "(default: the oracle identifier, an upper bound)")
    _add_set(p)
    p.add_argument("--split", choices=("train", "novel", "all"), default="novel",
                   help="which objects of the set fill the drawer (default novel)")
    p.add_argument("--p", type=int, default=3, help="objects in the drawer (2 to 6)")
    p.add_argument("--target", default=None, help="the wanted object in every trial")
    p.add_argument("--query", default=None, help="a 64x64 grayscale query image file")
    p.add_argument("--trials", type=int, default=10, help="drawers to retrieve from")
    _seed_argument(p, "the drawers")
    p.add_argument("--video", default=None, help="MP4 of the first trial")
    p.add_argument("--show", type=int, default=10, help="trials listed in the table")
    _mode_argument(p)
    p.add_argument("--grasp", action="append", default=None,
                   help="a grasp JSON of `tune-grasp --out`, for its mode (repeatable; "
                        "default: the modes' chosen grasps)")
    _workers_argument(p)
    _executor_arguments(p)
    _device_argument(p, "where a checkpoint's networks run")
    _json_argument(p)
    p.set_defaults(func=cmd_retrieve)

    p = sub.add_parser("tune-grasp", help="choose a grasp on training objects")
    _add_set(p)
    _mode_argument(p, "clamped", "which grasp: the clamped mode's or the free mode's", True)
    p.add_argument("--candidates", type=int, default=48, help="random grasps tried (default 48)")
    p.add_argument("--trials", type=int, default=16,
                   help="placements each candidate is scored on (default 16)")
    p.add_argument("--rounds", type=int, default=0,
                   help="refinement rounds: perturbations of the best four (default 0)")
    p.add_argument("--confirm", type=int, default=48,
                   help="fresh placements the best five are scored on again (default 48)")
    _seed_argument(p, "the candidates and placements")
    p.add_argument("--out", default=None, help="write the result (and the grasp) as JSON here")
    p.add_argument("--show", type=int, default=10, help="candidates listed in the table")
    _workers_argument(p)
    _executor_arguments(p)
    _json_argument(p)
    p.set_defaults(func=cmd_tune_grasp)

    p = sub.add_parser("grasp-score", help="a grasp's success on drawers of any set's objects")
    _add_set(p)
    _mode_argument(p, "free", "the mode whose grasp is scored when no --grasp is given", True)
    p.add_argument("--grasp", default=None,
                   help="a grasp JSON of `tune-grasp --out` (default: the mode's chosen grasp)")
    p.add_argument("--trials", type=int, default=96, help="drawers scored (default 96)")
    p.add_argument("--attempts", type=int, default=None,
                   help="grasps tried while the hand comes up empty (default: the agent's, "
                        "5 in the free mode)")
    _seed_argument(p, "the drawers")
    _workers_argument(p)
    _executor_arguments(p)
    _json_argument(p)
    p.set_defaults(func=cmd_grasp_score)
    return parser


def _mode_argument(p: argparse.ArgumentParser, default: str = "clamped",
                   what: str = "clamped: each object is held at its compartment's clamp point "
                               "while explored (the paper's conditions); free: objects lie where "
                               "they fell", old_name: bool = False) -> None:
    p.add_argument("--mode", choices=MODES, default=default, help=f"{what} (default {default})")
    if old_name:  # --kind, the older name of --mode, still accepted
        p.add_argument("--kind", choices=MODES, dest="mode", default=argparse.SUPPRESS,
                       help=argparse.SUPPRESS)


def _one_line_warning(message, category, *_args, **_kwargs) -> str:
    return f"darkdrawer: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``darkdrawer`` console script."""
    args = build_parser().parse_args(argv)
    warnings.formatwarning = _one_line_warning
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
